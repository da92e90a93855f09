"""Compatibility path: the names of :mod:`pinfivebar.oracles.symbolic`.

``pinfivebar.symbolic`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .oracles.symbolic import (
    LagrangeDerivation,
    coriolis_forces,
    lagrange_derivation,
    mass_matrix,
)

__all__ = [
    "LagrangeDerivation",
    "coriolis_forces",
    "lagrange_derivation",
    "mass_matrix",
]
