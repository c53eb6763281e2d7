"""fuzzynav: tune fuzzy navigation controllers in a batched simulator and ship them as JSON.

Shape letters used in every docstring of the package:

- ``B``: episodes (or inputs) in a batch; a population of P candidates over S scenarios is
  flattened to ``B = P * S`` with the candidate index outer.
- ``R``: lidar beams of one scan.
- ``K``: obstacle slots (true obstacles in the simulator, perceived tracks in perception).
- ``W``: waypoints of a route (intermediate targets, the last one is the goal).
- ``M``: membership functions (labels) of one fuzzy variable.
- ``N``: rules of one fuzzy system (the product of its inputs' label counts).
- ``D``: coordinates of the flat parameter vector.

Frames and units: world frame x, y [m], heading theta [rad] counter-clockwise from +x; the body
frame has x forward and y to the left; lidar beam angles are counter-clockwise in the body frame.

Importing this package imports numpy alone; the simulator, tuner, plots and hardware drivers
live in subpackages that are imported explicitly.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
