"""What runs on the robot besides the controller: the lidar and motor-board drivers, the drive loop.

Importing this package needs numpy alone; ``rplidar`` and ``pyserial`` (the ``fuzzynav[hardware]``
extra) are imported when a device is opened. The emulated devices for hardware-in-the-loop tests
live in :mod:`fuzzynav.hardware.emulators`, which also imports the simulator.
"""

from fuzzynav.hardware.drive import (
    DriveConfig,
    DriveError,
    DriveFault,
    DriveLog,
    DriveResult,
    WatchdogTimeout,
    drive,
    read_drive_log,
    scan_summary,
    stop_signals,
)
from fuzzynav.hardware.lidar import LidarError, RPLidarA2, Scan, measurements_to_scan
from fuzzynav.hardware.motors import (
    EncoderReading,
    MotorBoard,
    MotorBoardError,
    MotorLinkError,
    MotorReplyError,
    MotorTimeout,
)

__all__ = [
    "DriveConfig",
    "DriveError",
    "DriveFault",
    "DriveLog",
    "DriveResult",
    "EncoderReading",
    "LidarError",
    "MotorBoard",
    "MotorBoardError",
    "MotorLinkError",
    "MotorReplyError",
    "MotorTimeout",
    "RPLidarA2",
    "Scan",
    "WatchdogTimeout",
    "drive",
    "measurements_to_scan",
    "read_drive_log",
    "scan_summary",
    "stop_signals",
]
