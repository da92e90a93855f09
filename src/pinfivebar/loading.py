"""Compatibility path: the names of :mod:`pinfivebar.io.loading`.

``pinfivebar.loading`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .io.loading import (
    default_robot_path,
    load_robot,
)

__all__ = [
    "default_robot_path",
    "load_robot",
]
