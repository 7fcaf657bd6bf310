"""The elastic mount identified from a measured log: ``flexbase identify``.

Three steps, one module each:

- :mod:`.log`: the measured log (a CSV with the ``timeseries.csv`` names) read and checked for a robot;
- :mod:`.fit`: K_b and D_b (and with ``platform`` the platform's inertia) fitted to the base rows of eq. (1),
  with standard errors; :mod:`.decay`: frequency and damping ratio per axis from a free-decay log;
- :mod:`.write`: the text report and the robot TOML with the identified mount.
"""

from .decay import FreeDecay, free_decay
from .fit import Identification, identify
from .log import MeasuredLog, log_from_columns, read_log
from .write import check_out, report, write_identified

__all__ = ["FreeDecay", "Identification", "MeasuredLog", "check_out", "free_decay", "identify", "log_from_columns",
           "read_log", "report", "write_identified"]
