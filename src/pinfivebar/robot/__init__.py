"""The robot: a small facade (:class:`Robot`) composed of parts, one module each.

- :mod:`.state`: :class:`State`, the configuration and speeds of every tree joint;
- :mod:`.kinematics`: the motor chart onto the state, the endpoint, inverse kinematics;
- :mod:`.closure`: the loop closure's frames, residual and constraint Jacobian;
- :mod:`.dynamics`: :class:`MotorDynamics` and the joints' friction in motor coordinates;
- :mod:`.paths`: motor references along an endpoint path (:func:`task_to_joint`);
- :mod:`.singularities`: a robot's singularity measures and path checks;
- :mod:`.facade`: :class:`Robot`.
"""

from .dynamics import MotorDynamics
from .facade import Robot
from .state import State

__all__ = ["MotorDynamics", "Robot", "State"]
