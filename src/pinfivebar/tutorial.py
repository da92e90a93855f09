"""Compatibility path: the names of :mod:`pinfivebar.apps.tutorial`.

``pinfivebar.tutorial`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .apps.tutorial import (
    TutorialResult,
    run_tutorial,
    tutorial_reference,
)

__all__ = [
    "TutorialResult",
    "run_tutorial",
    "tutorial_reference",
]
