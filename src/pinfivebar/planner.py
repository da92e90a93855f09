"""Compatibility path: the names of :mod:`pinfivebar.control.planner`.

``pinfivebar.planner`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .control.planner import (
    MinimumJerkPath,
    TrajectorySample,
    minimum_jerk,
    minimum_jerk_path,
)

__all__ = [
    "MinimumJerkPath",
    "TrajectorySample",
    "minimum_jerk",
    "minimum_jerk_path",
]
