"""Compatibility path: the names of :mod:`pinfivebar.model.geometry`.

``pinfivebar.geometry`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .model.geometry import (
    FiveBarGeometry,
    Link,
)

__all__ = [
    "FiveBarGeometry",
    "Link",
]
