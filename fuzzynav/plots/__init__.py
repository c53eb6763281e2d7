"""Pictures, drawn with matplotlib. Each module is imported by name where a picture is made
(``fuzzynav.plots.trajectory``, ``.membership``, ``.history``, ``.drive_log``), so that importing
this package loads nothing heavy and the core never loads matplotlib."""
