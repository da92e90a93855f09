"""pinfivebar: planar five-bar and parallelogram robots on Pinocchio.

Load a robot (:func:`load_robot`: a URDF of the tree plus its loop-closure sidecar),
plan a reach (:func:`minimum_jerk`), pick a controller (:class:`PDController`,
:class:`FeedforwardPDController`, :class:`ComputedTorqueController`,
:class:`GravityCompensatedPDController`) and :func:`simulate` it. The layers, each a
subpackage importing only those below it:

- ``model``: geometry, working/assembly modes, the planar legs, settings, kinematics,
  singularities, workspace;
- ``backends``: the Python reference and the compiled engine behind one protocol
  (:func:`available_backends`);
- ``robot``: the :class:`Robot` facade;
- ``io``: URDF/sidecar and MJCF loading;
- ``control``: planner, controllers, stability of the sampled loop;
- ``simulation``: the simulation loop, its result, gain sweeps;
- ``viz``: figures and the MeshCat scene;
- ``apps``: the tutorial and the command line.
"""

from .backends import available_backends
from .control.controllers import (
    ComputedTorqueController,
    Controller,
    FeedforwardPDController,
    GravityCompensatedPDController,
    PDController,
)
from .control.planner import MinimumJerkPath, minimum_jerk, minimum_jerk_path
from .exceptions import (
    BackendError,
    ClosureError,
    GeometryError,
    InvalidInputError,
    MemoryLimitError,
    OutputPathError,
    PinFiveBarError,
    RobotFileError,
    SingularityError,
    WorkspaceError,
)
from .io.loading import default_robot_path, load_robot
from .io.mjcf import load_mjcf, write_mjcf
from .model.geometry import FiveBarGeometry, Link
from .model.legs import Legs, PlanarLeg
from .model.motors import MotorModel
from .model.settings import Settings
from .model.singularities import SingularityMeasures, check_path, singularity_measures
from .model.workspace import Workspace, compute_workspace
from .robot import MotorDynamics, Robot
from .simulation import SimulationResult, TrackingError, simulate, simulate_batch
from .viz.scene import export_scene

__version__ = "0.1.0"

__all__ = [
    "BackendError",
    "ClosureError",
    "ComputedTorqueController",
    "Controller",
    "FeedforwardPDController",
    "FiveBarGeometry",
    "GeometryError",
    "GravityCompensatedPDController",
    "InvalidInputError",
    "Legs",
    "Link",
    "MemoryLimitError",
    "MinimumJerkPath",
    "MotorDynamics",
    "MotorModel",
    "OutputPathError",
    "PDController",
    "PinFiveBarError",
    "PlanarLeg",
    "Robot",
    "RobotFileError",
    "Settings",
    "SimulationResult",
    "SingularityError",
    "SingularityMeasures",
    "TrackingError",
    "Workspace",
    "WorkspaceError",
    "available_backends",
    "check_path",
    "compute_workspace",
    "default_robot_path",
    "export_scene",
    "load_mjcf",
    "load_robot",
    "minimum_jerk",
    "minimum_jerk_path",
    "simulate",
    "simulate_batch",
    "singularity_measures",
    "write_mjcf",
]
