"""pinfivebar: model, simulate and control planar five-bar and parallelogram robots.

A five-bar is a closed chain: two motors on a base each drive a proximal link, a distal
link hinges at each proximal tip, and the two distal tips meet at the endpoint. pinfivebar
describes it as a URDF of the *tree* (the loop cut at the endpoint) plus a small YAML
sidecar that names the loop closure and the motors (the Extended-URDF convention of
Gepetto's example-parallel-robots), builds it in Pinocchio, and computes everything from
Pinocchio's rigid-body algorithms -- no hand-written dynamics -- in *motor coordinates*
``q = (q_L, q_R)`` [rad]. SI units and radians throughout; degrees only in printouts and
plots.

The workflow, load -> plan -> control -> simulate -> look::

    import pinfivebar as pf

    robot = pf.load_robot()                                  # the tutorial's robot
    reach = pf.minimum_jerk([0.273, 0.273], [0.073, 0.173], duration=2.0)  # [m], [s]
    controller = pf.FeedforwardPDController.from_tutorial_gains(reach, K=0.02, k=100)
    result = pf.simulate(robot, controller)                  # RK4, dt = 1 ms
    print(result.summary())                                  # errors [m], status
    pf.export_scene(robot, "reach.html", results=[result])   # MeshCat, one HTML file

Main entry points:

- :class:`FiveBarGeometry`, :class:`Link`: a five-bar's dimensions and inertias
  (families ``tutorial()``, ``dextar()``, ``pantograph()``, ``vertical()``);
  ``write_urdf(path)`` writes the URDF and its sidecar. :class:`MotorModel`: a motor
  behind its gearbox (rotor inertia, friction, torque limit).
- :func:`load_robot`: a URDF and its sidecar (or an MJCF file, :func:`load_mjcf`) ->
  :class:`Robot`, with working and assembly modes, gravity, a backend and
  :class:`Settings` (every tolerance).
- :class:`Robot`: the motor-coordinate model -- ``mass_matrix``, ``bias_forces``,
  ``gravity_forces``, ``forward_dynamics``, ``inverse_dynamics``, ``endpoint``,
  ``jacobian``, ``inverse_kinematics``, ``full_configuration`` (the passive joints),
  ``null_space`` (S, with ``H = S^T M S``), ``closure_residual``.
- :func:`minimum_jerk`, :func:`minimum_jerk_path`: rest-to-rest references in task space
  (the endpoint [m]) or joint space [rad] (:class:`MinimumJerkPath`).
- Controllers, small objects with one method ``torque(t, q, v)``: :class:`PDController`,
  :class:`FeedforwardPDController`, :class:`ComputedTorqueController`,
  :class:`GravityCompensatedPDController`; subclass :class:`Controller` for your own.
- :func:`simulate`: the constrained dynamics of the loop, a sampled (zero-order hold)
  controller with optional delay, torque saturation -> :class:`SimulationResult` (arrays,
  ``status`` ``"ok"``, ``"unstable"`` or ``"diverged"`` with its reason,
  ``tracking_error()``, ``summary()``, ``save``/``load`` as ``.npz``).
  :func:`simulate_batch` runs many on threads; ``pinfivebar.simulation.sweep.gain_sweep``
  runs a gain sweep on any ``concurrent.futures.Executor`` (a process pool, a Dask
  cluster). ``simulate(..., endpoint_force=f)`` applies a force from outside (a user's
  hand) at the endpoint. :class:`ControlLoop` runs a controller as a device's loop does
  (``step(t, q_measured) -> tau``), the hardware entry point.
- ``pinfivebar.haptics``: virtual environments (walls, springs, viscous and curl
  fields) rendered through the Jacobian, a hand model, and the largest wall stiffness
  the sampled loop renders stably.
- :func:`export_scene`: a self-contained MeshCat HTML page of a robot or of runs;
  ``pinfivebar.viz`` draws figures (``plot_joint_angles``, ``plot_workspace``, ...);
  :func:`compute_workspace`, :func:`singularity_measures` and :func:`check_path` map
  the workspace and its type 1 / type 2 singularities.
- ``pinfivebar.control.stability``: the eigenvalues of the linearised sampled loop and
  the gain at which it turns unstable (``pinfivebar.simulation.thresholds`` finds it by
  simulation). :func:`available_backends`: which engines this install has.
- ``pinfivebar.tutorial``: the course tutorial -- its reach (``tutorial_reference``),
  ``run_tutorial`` (Question 2 end to end), the worked solution replayed (``replay``,
  ``Quirks``, ``onset_table``) and the handwritten alpha/beta/gamma model
  (``TutorialModel``).
- Errors are :class:`PinFiveBarError` subclasses (:class:`GeometryError`,
  :class:`RobotFileError`, :class:`WorkspaceError`, :class:`SingularityError`, ...) that
  carry their numbers.

The layers, each a subpackage importing only those below it; each subpackage's
``__all__`` lists its public names, and every name has one home (its module, re-exported
by its subpackage and, for the names above, here):

- ``model``: geometry and URDF text, motors, modes, the planar legs, settings,
  kinematics, singularities, workspace;
- ``backends``: the motor terms and the stepper behind one protocol -- ``"python"`` (the
  reference, on Pinocchio's Python bindings) and ``"compiled"`` (the same in C++); both
  give the same numbers;
- ``robot``: the :class:`Robot` facade;
- ``io``: URDF/sidecar and MJCF loading, the robot stored with a result;
- ``control``: planner, controllers, stability of the sampled loop;
- ``simulation``: the simulation loop, its result, batches, sweeps, thresholds;
- ``identification``: the robot's dynamic parameters estimated from measured runs;
- ``viz``: figures and the MeshCat scene;
- ``tutorial``: everything specific to the course tutorial -- its reach, the app that
  reproduces it, the worked solution's replay and onset table, and the tutorial's
  handwritten model with its sympy derivation (the tests' oracles);
- ``apps``: the ``pinfivebar`` command line.

Documentation: the README (install, a short example, what is inside), the notebook
``notebooks/walkthrough.ipynb`` (the course tutorial worked through), and the site built
from ``docs/`` and these docstrings (``pip install ".[docs]" && mkdocs serve``):
getting started, the walkthrough, how-to guides, explanations and the API reference.
On the command line: ``pinfivebar --help``.
"""

from . import identification as identification
from .backends import available_backends
from .control.controllers import (
    ComputedTorqueController,
    Controller,
    FeedforwardPDController,
    GravityCompensatedPDController,
    PDController,
)
from .control.lqr import LQRController
from .control.planner import MinimumJerkPath, minimum_jerk, minimum_jerk_path
from .exceptions import (
    BackendError,
    ClosureError,
    GeometryError,
    IdentificationError,
    InfeasibleError,
    InvalidInputError,
    MemoryLimitError,
    OutputPathError,
    PinFiveBarError,
    PlanningError,
    RobotFileError,
    SingularityError,
    WorkspaceError,
)
from .io.loading import default_robot_path, load_robot
from .io.mjcf import load_mjcf, write_mjcf
from .model.geometry import FiveBarGeometry, Link
from .model.motors import MotorModel
from .model.settings import Settings
from .model.workspace import compute_workspace
from .robot import Robot
from .robot.singularities import check_path, singularity_measures
from .simulation import ControlLoop, SimulationResult, simulate, simulate_batch
from .simulation.sensors import EncoderModel
from .viz.scene import export_scene

__version__ = "0.1.0"

__all__ = [
    "BackendError",
    "ClosureError",
    "ComputedTorqueController",
    "ControlLoop",
    "Controller",
    "EncoderModel",
    "FeedforwardPDController",
    "FiveBarGeometry",
    "GeometryError",
    "GravityCompensatedPDController",
    "IdentificationError",
    "InfeasibleError",
    "InvalidInputError",
    "LQRController",
    "Link",
    "MemoryLimitError",
    "MinimumJerkPath",
    "MotorModel",
    "OutputPathError",
    "PDController",
    "PinFiveBarError",
    "PlanningError",
    "Robot",
    "RobotFileError",
    "Settings",
    "SimulationResult",
    "SingularityError",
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
