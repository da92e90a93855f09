"""Compatibility path: the names of :mod:`pinfivebar.oracles.analytic`.

``pinfivebar.analytic`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .oracles.analytic import (
    TutorialModel,
)

__all__ = [
    "TutorialModel",
]
