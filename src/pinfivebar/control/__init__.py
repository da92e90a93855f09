"""Control: the reference protocol, the minimum-jerk planner, the controllers, the sampled loop.

A controller is a small object with one method, ``torque(t, q, v)``, fed by a planned
reference (:class:`LQRController` feeds back the tree state instead, through type 2
singularities); :mod:`~pinfivebar.control.stability` predicts from the linearised sampled
loop where a PD controller goes unstable (the same threshold found by simulation is in
:mod:`pinfivebar.simulation.thresholds`; it imports SciPy, so it is not imported here).
Control may import the layers below it -- model, backends, robot, io -- but never
simulation, viz, tutorial or apps, which use it (layers import downward only: model ->
backends -> robot -> io -> control -> planning -> simulation -> viz -> tutorial -> apps).
"""

from .controllers import (
    ComputedTorqueController,
    Controller,
    FeedforwardPDController,
    GravityCompensatedPDController,
    PDController,
)
from .lqr import LQRController
from .planner import MinimumJerkPath, minimum_jerk, minimum_jerk_path
from .reference import Reference, TrajectorySample, check_reference

__all__ = [
    "ComputedTorqueController",
    "Controller",
    "FeedforwardPDController",
    "GravityCompensatedPDController",
    "LQRController",
    "MinimumJerkPath",
    "PDController",
    "Reference",
    "TrajectorySample",
    "check_reference",
    "minimum_jerk",
    "minimum_jerk_path",
]
