"""Compatibility path: the names of the sampled loop's stability analysis.

``pinfivebar.stability`` keeps working for code written before the package had
subpackages; new code imports the eigenvalue analysis from
:mod:`pinfivebar.control.stability` and the thresholds found by simulation from
:mod:`pinfivebar.simulation.thresholds`.
"""

from .control.stability import (
    SampledLoopStability,
    critical_gain,
    sampled_loop_stability,
)
from .simulation.thresholds import (
    is_sampled_loop_unstable,
    simulated_critical_gain,
)

__all__ = [
    "SampledLoopStability",
    "critical_gain",
    "is_sampled_loop_unstable",
    "sampled_loop_stability",
    "simulated_critical_gain",
]
