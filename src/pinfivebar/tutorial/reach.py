"""The tutorial's Question 2 as data: its reach, its gains and its sampling period.

The reach is a minimum-jerk motion of the endpoint from (0.273, 0.273) m by
(-0.2, -0.1) m in 2 s; the gains are the tutorial's ``tau = K (e + k e_dot)`` with
K = 0.02 and k = 100 (Kp = K [N m/rad], Kd = k K [N m s/rad]); the worked solution ran
its controller and its plant every 0.01 s. The tutorial application
(:mod:`pinfivebar.tutorial.app`) and the replay of the worked solution
(:mod:`pinfivebar.tutorial.worked_solution`) both start from here.
"""

from __future__ import annotations

import numpy as np

from ..control.planner import MinimumJerkPath, minimum_jerk

__all__ = ["SAMPLED_PERIOD", "TUTORIAL_DISPLACEMENT", "TUTORIAL_DURATION", "TUTORIAL_K",
           "TUTORIAL_START", "TUTORIAL_k", "tutorial_reference"]

#: Start of the reach, the endpoint [m].
TUTORIAL_START = (0.273, 0.273)
#: Displacement of the endpoint [m].
TUTORIAL_DISPLACEMENT = (-0.2, -0.1)
#: Duration of the reach [s].
TUTORIAL_DURATION = 2.0
#: The tutorial's overall gain K [N m/rad].
TUTORIAL_K = 0.02
#: The tutorial's derivative time constant k [s] (Kd = k K).
TUTORIAL_k = 100.0
#: The worked solution's step: controller and plant updated every 0.01 s (100 Hz) [s].
SAMPLED_PERIOD = 0.01


def tutorial_reference() -> MinimumJerkPath:
    """The tutorial's reach: minimum jerk from (0.273, 0.273) m by (-0.2, -0.1) m in 2 s."""
    start = np.array(TUTORIAL_START)
    return minimum_jerk(start, start + np.array(TUTORIAL_DISPLACEMENT), TUTORIAL_DURATION)
