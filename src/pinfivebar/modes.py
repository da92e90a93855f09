"""Compatibility path: the names of :mod:`pinfivebar.model.modes`.

``pinfivebar.modes`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .model.modes import (
    ASSEMBLY_MODES,
    WORKING_MODES,
    check_assembly_mode,
    check_working_mode,
)

__all__ = [
    "ASSEMBLY_MODES",
    "WORKING_MODES",
    "check_assembly_mode",
    "check_working_mode",
]
