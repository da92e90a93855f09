"""Compatibility path: the names of :mod:`pinfivebar.model.kinematics`.

``pinfivebar.kinematics`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .model.kinematics import (
    JointPath,
    inverse_kinematics,
    solve_jacobian,
    task_to_joint,
)

__all__ = [
    "JointPath",
    "inverse_kinematics",
    "solve_jacobian",
    "task_to_joint",
]
