"""Compatibility path: the names of :mod:`pinfivebar.apps.cli`.

``pinfivebar.cli`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .apps.cli import (
    main,
)

__all__ = [
    "main",
]
