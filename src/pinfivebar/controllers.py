"""Compatibility path: the names of :mod:`pinfivebar.control.controllers`.

``pinfivebar.controllers`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .control.controllers import (
    ComputedTorqueController,
    Controller,
    FeedforwardPDController,
    GravityCompensatedPDController,
    PDController,
    ReferenceSamples,
)

__all__ = [
    "ComputedTorqueController",
    "Controller",
    "FeedforwardPDController",
    "GravityCompensatedPDController",
    "PDController",
    "ReferenceSamples",
]
