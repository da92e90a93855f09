"""Compatibility path: the names of :mod:`pinfivebar.model.singularities`.

``pinfivebar.singularities`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .model.singularities import (
    PathMeasures,
    SingularityMeasures,
    check_path,
    is_singular,
    singularity_measures,
)

__all__ = [
    "PathMeasures",
    "SingularityMeasures",
    "check_path",
    "is_singular",
    "singularity_measures",
]
