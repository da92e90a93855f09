"""pinfivebar: planar five-bar and parallelogram robots on Pinocchio."""

from .controllers import (
    ComputedTorqueController,
    Controller,
    FeedforwardPDController,
    GravityCompensatedPDController,
    PDController,
)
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
from .mjcf import load_mjcf, write_mjcf
from .planner import MinimumJerkPath, minimum_jerk, minimum_jerk_path
from .robot import MotorDynamics, Robot
from .simulation import SimulationResult, TrackingError, simulate
from .singularities import SingularityMeasures, check_path, singularity_measures
from .visualization import export_scene
from .workspace import Workspace, compute_workspace

__version__ = "0.1.0"

__all__ = [
    "ClosureError",
    "ComputedTorqueController",
    "Controller",
    "FeedforwardPDController",
    "FiveBarGeometry",
    "GeometryError",
    "GravityCompensatedPDController",
    "InvalidInputError",
    "Link",
    "MinimumJerkPath",
    "MotorDynamics",
    "PDController",
    "PinFiveBarError",
    "Robot",
    "RobotFileError",
    "SimulationResult",
    "SingularityError",
    "SingularityMeasures",
    "TrackingError",
    "Workspace",
    "WorkspaceError",
    "check_path",
    "compute_workspace",
    "default_robot_path",
    "export_scene",
    "load_mjcf",
    "load_robot",
    "minimum_jerk",
    "minimum_jerk_path",
    "simulate",
    "singularity_measures",
    "write_mjcf",
]
