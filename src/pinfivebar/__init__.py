"""pinfivebar: planar five-bar and parallelogram robots on Pinocchio."""

from .exceptions import (
    ClosureError,
    GeometryError,
    InvalidInputError,
    PinFiveBarError,
    RobotFileError,
    SingularityError,
    WorkspaceError,
)
from .geometry import FiveBarGeometry, Link
from .loading import default_robot_path, load_robot
from .robot import MotorDynamics, Robot

__version__ = "0.1.0"

__all__ = [
    "ClosureError",
    "FiveBarGeometry",
    "GeometryError",
    "InvalidInputError",
    "Link",
    "MotorDynamics",
    "PinFiveBarError",
    "Robot",
    "RobotFileError",
    "SingularityError",
    "WorkspaceError",
    "default_robot_path",
    "load_robot",
]
