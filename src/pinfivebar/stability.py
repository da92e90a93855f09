"""Compatibility path: the names of :mod:`pinfivebar.control.stability`.

``pinfivebar.stability`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .control.stability import (
    SampledLoopStability,
    critical_gain,
    is_sampled_loop_unstable,
    sampled_loop_stability,
    simulated_critical_gain,
)

__all__ = [
    "SampledLoopStability",
    "critical_gain",
    "is_sampled_loop_unstable",
    "sampled_loop_stability",
    "simulated_critical_gain",
]
