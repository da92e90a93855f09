"""A robot on Pinocchio: the facade over its state, kinematics, closure and dynamics.

:class:`Robot` holds a Pinocchio model of the robot's *tree* (two open chains for a
five-bar), the loop closure ``p_a(q) = p_b(q)`` between two frames, the closed-form
planar legs (:attr:`Robot.legs`), one :class:`~.state.State` (the configuration and
speeds of every tree joint) and one backend (:mod:`pinfivebar.backends`: the Python
reference or the compiled engine). It is composed of parts, each in its module:

- :mod:`.state`: the explicit state, of which motor coordinates ``q = (q_L, q_R)``
  [rad] are one chart (valid away from type 2 singularities);
- :mod:`.kinematics`: the chart (the loop closed at motor angles ``q`` by Newton on the
  passive angles, from the closed-form assembly of the legs in the robot's assembly
  mode), the endpoint, its Jacobian and the inverse kinematics;
- :mod:`.closure`: the closure frames, residual and constraint Jacobian;
- :mod:`.dynamics`: ``H = S^T M S``, the bias ``S^T rnea(q, S v, S_dot v)`` (so that
  ``tau = H a + bias``) and the friction, computed by the backend at the state.

A motor-coordinate call (``robot.mass_matrix(q)``) evaluates at :attr:`Robot.state`
when ``q`` is its motor angles, and otherwise moves the state to the loop closed at
``q`` first. A robot without a loop (a serial URDF with no sidecar) is the plain tree:
every joint is a motor and ``S = I``, through the same code.

``robot.model`` may be changed after loading (``robot.model.armature[:] = ...``): the
next motor-term call sees that the model differs from the one the backend was built
from and rebuilds the robot's legs, backend and state from it, whichever backend is in
use. The limits (:attr:`Robot.effort_limit`, :attr:`Robot.velocity_limit`) read the
model's arrays at every access.

Each thread that uses a robot has its own backend, state and Pinocchio data, made on its
first call (see :class:`Robot`, "Threads"): a robot may be shared between threads.
"""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..backends import Backend, Topology, make_backend
from ..backends.general import GeneralBackend
from ..backends.topology import read_topology
from ..exceptions import InvalidInputError, PinFiveBarError, RobotFileError
from ..model.kinematics import solve_jacobian
from ..model.legs import Legs
from ..model.loop import LoopModel
from ..model.modes import ASSEMBLY_MODES, WORKING_MODES, check_assembly_mode, check_working_mode
from ..model.motors import (
    MotorModel,
    apply_motors,
    check_motors,
    coulomb_sign,
    friction_torque,
    motors_match,
)
from ..model.physical import check_joint_limits, check_moving_bodies
from ..model.settings import Settings
from . import closure
from .dynamics import MotorDynamics, PathDynamics
from .kinematics import Kinematics
from .state import State

__all__ = ["Robot"]

_FLOAT64 = np.dtype(np.float64)


class _Parts:
    """One thread's working parts of a robot (see :class:`Robot`, "Threads").

    Attributes:
        revision: The robot's revision they were made from.
        impl: The backend (its scratch Pinocchio data and cached terms).
        state: The state the motor-coordinate calls evaluate at.
        data: Pinocchio data of the kinematics calls.
        kinematics: The motor chart onto ``state``.
    """

    __slots__ = ("data", "impl", "kinematics", "revision", "state")

    def __init__(self, revision: int, impl: Backend, state: State, data: pin.Data,
                 kinematics: Kinematics) -> None:
        self.revision, self.impl, self.state = revision, impl, state
        self.data, self.kinematics = data, kinematics


class Robot:
    """A robot tree in Pinocchio, with an optional loop closure, in motor coordinates.

    Use :func:`pinfivebar.load_robot` to build one from a URDF and its sidecar.

    Args:
        model: Pinocchio model of the tree.
        motor_joints: Names of the actuated joints, in motor-coordinate order.
        closure_frames: Names of the two frames that coincide, or None for a tree.
        source: File the robot was loaded from, if any.
        working_mode: Elbow signs for :meth:`inverse_kinematics` (:mod:`pinfivebar.model.modes`).
        assembly_mode: Side on which the distal links meet, for :meth:`full_configuration`.
        backend: ``"auto"``, ``"compiled"`` or ``"python"`` (:mod:`pinfivebar.backends`).
        settings: Tolerances and iteration counts; default :class:`Settings()`.
        motors: One :class:`~pinfivebar.MotorModel` per motor (or one for all), written
            into a copy of ``model`` (armature, damping, friction, effort limit of the
            motor joints); None keeps the model's values.
        closure_type: ``"3d"`` (the frames' origins coincide) or ``"6d"`` (a weld).
        effector: Frame of the endpoint of a general loop (None: a frame named
            ``effector``, ``end_effector`` or ``tool``, else the first closure frame).
        payload: Mass [kg] of a point payload at the endpoint, added to a copy of
            ``model`` (see :meth:`with_payload`).

    A loop other than the planar five-bar (:mod:`pinfivebar.backends.topology`) is a
    *general loop* (:attr:`loop`; :attr:`legs` is None): its closure is solved
    numerically from the state's configuration, its endpoint lives in the mechanism's
    plane and :meth:`inverse_kinematics` starts from the state (the working and
    assembly modes do not apply).

    Threads: one robot may be used from several threads at once. Each thread that calls
    it gets its own backend, :attr:`state` and Pinocchio :attr:`data`, made on its first
    call as they were at load (the load-time state; for a general loop its assembly), so
    threads never share scratch data or cached terms, and each thread's results are
    exactly those of the same calls, in the same order, on a freshly loaded robot. The
    state is per thread: ``robot.state.q_tree = q`` in one thread is not seen by the
    others. The model, topology, legs and settings are shared and read-only; changing
    ``robot.model`` while other threads use the robot is not safe (the next call of each
    thread rebuilds its parts from the changed model). A :class:`~pinfivebar.Controller`
    is bound to a robot by :func:`~pinfivebar.simulate`: runs of one controller object on
    several threads take turns, and :func:`~pinfivebar.simulate_batch` gives each run its
    own copy.

    Attributes:
        model: Pinocchio model of the tree.
        data: Pinocchio data of this thread's kinematics methods (one per thread).
        source: File the robot was loaded from, if any.
        motor_joints: Names of the actuated joints.
        closure_frames: Names of the two closure frames, or None.
        working_mode: Working mode (see :mod:`pinfivebar.model.modes`).
        assembly_mode: Assembly mode.
    """

    def __init__(self, model: pin.Model, motor_joints: list[str] | tuple[str, ...],
                 closure_frames: tuple[str, str] | None = None, *,
                 source: str | Path | None = None, working_mode: str = "+-",
                 assembly_mode: str = "+", backend: str = "auto",
                 settings: Settings | None = None,
                 motors: MotorModel | tuple[MotorModel, ...] | list[MotorModel] | None = None,
                 closure_type: str = "3d", effector: str | None = None,
                 payload: float = 0.0) -> None:
        if settings is not None and not isinstance(settings, Settings):
            raise InvalidInputError(
                f"settings must be a pinfivebar Settings, got {type(settings).__name__}")
        self.source = Path(source) if source is not None else None
        self.motor_joints = tuple(motor_joints)
        self.closure_frames: tuple[str, str] | None = None
        if closure_frames is not None:
            frames = tuple(closure_frames)
            if len(frames) != 2:
                raise InvalidInputError(
                    f"closure_frames must name two frames, got {list(frames)}")
            self.closure_frames = (frames[0], frames[1])
        self.closure_type = str(closure_type).lower()
        self._effector = effector
        self._payload = 0.0
        try:
            mass = float(payload)
        except (TypeError, ValueError):
            mass = math.nan
        if not (math.isfinite(mass) and mass >= 0.0):
            raise InvalidInputError(
                f"payload mass [kg] must be a finite number >= 0, got {payload!r}")
        self.working_mode = working_mode
        self.assembly_mode = assembly_mode
        check_working_mode(working_mode)
        check_assembly_mode(assembly_mode)
        self._settings = settings or Settings()
        self._backend_request = backend
        self._motors = None
        if motors is not None:
            self._motors = check_motors(motors, len(self.motor_joints))
            model = apply_motors(model, self.motor_joints, self._motors)
        self.model = model
        self._local = threading.local()
        self._build_lock = threading.Lock()
        self._build()
        if mass > 0.0:
            self.model = _with_point_mass(model, self._topology.endpoint_id, mass)
            self._payload = mass
            self._build()

    def _build(self, changed: bool = False) -> None:
        """Read the topology, legs and limits off ``self.model``; make the backend and parts.

        Args:
            changed: The model was changed after the robot was built (its bodies are
                checked then).

        Raises:
            RobotFileError: (InvalidInputError for a model built in code or changed) On a
                joint whose lower limit is above its upper one, or a changed model with a
                body that is not physical.
        """
        model = self.model
        # Impossible models are refused where they are built or changed: joint limits
        # always; the bodies' inertias after a change of robot.model (a file's loader
        # checks them, naming the file; a model built in code may still be massless).
        where = ("robot.model (changed after loading)" if changed
                 else self.source if self.source is not None else "model")
        error = RobotFileError if self.source is not None and not changed else InvalidInputError
        check_joint_limits(model, where, error)
        if changed:
            check_moving_bodies(model, where, self._settings.inertia_tolerance, error)
        self._snapshot = pin.Model(model)
        topology, legs = read_topology(model, self.motor_joints, self.closure_frames,
                                       self._settings, self.source, self.closure_type,
                                       self._effector)
        self._topology, self._legs = topology, legs
        self.motor_v_idx = np.array(topology.motor_idx, dtype=int)
        self.passive_v_idx = np.array(topology.passive_idx, dtype=int)
        self.n_motors = len(self.motor_joints)
        self.endpoint_frame = model.frames[topology.endpoint_id].name
        self._shape = (self.n_motors,)
        impl = make_backend(self._backend_request, model, topology, self._settings)
        self._backend_name = impl.name  # other threads make this one, without a warning
        if self._motors is not None and not motors_match(model, self.motor_v_idx, self._motors):
            self._motors = None  # robot.model was changed since: its arrays are the truth
        revision = getattr(self, "_revision", -1) + 1
        self._local.parts = self._make_parts(revision, impl)
        self._revision = revision  # last: other threads' parts are made from the new model

    def _make_parts(self, revision: int, impl: Backend | None = None) -> _Parts:
        """A thread's backend, state, data and chart, as at load (see :class:`_Parts`)."""
        model, topology = self.model, self._topology
        if impl is None:
            impl = make_backend(self._backend_name, model, topology, self._settings)
        data = model.createData()
        # A general loop starts at its assembly found at load; a tree at q = 0.
        q_tree = (np.asarray(topology.loop.assembly, dtype=float) if topology.loop is not None
                  else np.zeros(model.nq))
        state = State(topology.motor_idx, topology.passive_idx, q_tree, legs=self._legs)
        kinematics = Kinematics(model, data, topology, self._legs, impl, state,
                                self._settings, self.working_mode, self.assembly_mode)
        if topology.loop is None:  # a five-bar: the loop closed at q = 0 if it closes there
            try:
                kinematics.at(np.zeros(self.n_motors))
            except PinFiveBarError:
                pass
        return _Parts(revision, impl, state, data, kinematics)

    def _parts(self) -> _Parts:
        """This thread's parts (made on the thread's first call, and after a rebuild)."""
        parts = getattr(self._local, "parts", None)
        if parts is None or parts.revision != self._revision:
            parts = self._local.parts = self._make_parts(self._revision)
        return parts

    def _sync(self) -> _Parts:
        """Rebuild from ``self.model`` if it changed since the backend was built.

        Returns:
            This thread's parts, up to date.
        """
        if self.model != self._snapshot:
            with self._build_lock:  # one thread rebuilds; the others then see it done
                if self.model != self._snapshot:
                    self._build(changed=True)
        parts = getattr(self._local, "parts", None)  # _parts(), inlined: the hot path
        if parts is None or parts.revision != self._revision:
            parts = self._local.parts = self._make_parts(self._revision)
        return parts

    @property
    def data(self) -> pin.Data:
        """Pinocchio data of this thread's kinematics calls (each thread has its own)."""
        return self._sync().data

    # ----------------------------------------------------------------- properties
    @property
    def state(self) -> State:
        """The robot's state: configuration and speeds of every tree joint (:mod:`.state`).

        Read ``state.q_tree``, ``state.v_tree``, ``state.motor_angles``,
        ``state.assembly_mode``; write by assigning ``state.q_tree = q`` (a closed tree
        configuration [rad]): the next motor-term calls at its motor angles evaluate
        there, as it is (the simulator hands its states to model-based controllers so).
        """
        return self._parts().state

    @property
    def topology(self) -> Topology:
        """Where the motors, passive joints and closure frames sit in the tree."""
        self._sync()
        return self._topology

    @property
    def effort_limit(self) -> np.ndarray:
        """Motor torque limits [N m], shape (n,): ``model.effortLimit`` at the motors."""
        return np.asarray(self.model.effortLimit)[self.motor_v_idx]

    @property
    def velocity_limit(self) -> np.ndarray:
        """Motor speed limits [rad/s], shape (n,): ``model.velocityLimit`` at the motors."""
        return np.asarray(self.model.velocityLimit)[self.motor_v_idx]

    @property
    def revision(self) -> int:
        """How many times the robot was rebuilt from ``model`` (0 at load).

        A change of ``robot.model`` shows here, so caches of derived data can key on it.
        """
        self._sync()
        return self._revision

    @property
    def backend(self) -> str:
        """Name of the backend in use: ``"compiled"`` or ``"python"``."""
        return self._backend_name

    @property
    def implementation(self) -> Backend:
        """This thread's backend object (see :class:`pinfivebar.backends.Backend`), up to date."""
        return self._sync().impl

    @property
    def settings(self) -> Settings:
        """Tolerances and iteration counts of this robot."""
        return self._settings

    @property
    def legs(self) -> Legs | None:
        """The planar legs (left, right) of a five-bar, read off the model; None for a tree."""
        self._sync()
        return self._legs

    @property
    def loop(self) -> LoopModel | None:
        """The general loop (:mod:`pinfivebar.model.loop`), or None (five-bar or tree)."""
        self._sync()
        return self._topology.loop

    @property
    def is_closed(self) -> bool:
        """True if the robot has a loop closure."""
        return self.closure_frames is not None

    @property
    def mobility(self) -> int:
        """Degree of mobility: the tree's joints minus the rank of the constraint Jacobian.

        The number of motors plus that of the :attr:`free_joints` (checked at load); for
        a tree, every joint. The loop's chart is then ``(q_motor, q_free)``: the motor
        angles with the free joints' angles, ``S_c = d q_tree / d(q_motor, q_free)`` of
        shape (nv, mobility). The motor-coordinate methods keep the n motors as their
        coordinates and carry the free joints in :attr:`state`: they close the loop at
        motor angles q with the free joints held at the state's angles, take the free
        speeds from ``state.v_tree``, and give the motors' exact dynamics with the free
        joints unactuated, the free accelerations eliminated (:meth:`mass_matrix` is the
        Schur complement ``H_mm - H_mf H_ff^-1 H_fm`` of ``S_c^T M S_c``;
        :mod:`pinfivebar.backends.general`). A simulation integrates every joint in tree
        coordinates, the free joints unactuated.
        """
        loop = self._topology.loop
        return self.n_motors if loop is None else loop.mobility

    @property
    def free_joints(self) -> tuple[str, ...]:
        """Names of the loop's free joints: passive joints that carry its unactuated spins.

        When a general loop has more free motions than motors (a tip body that turns on
        its own axis between two revolute tip joints, as in Gepetto's ``5bar_linkage``),
        the passive joints, picked in tree order, that complete the motors into
        coordinates of the loop (:func:`pinfivebar.model.loop.free_motions`); their
        angles and speeds are the state's (``state.q_tree``, ``state.v_tree``). Empty
        otherwise.
        """
        loop = self._topology.loop
        return () if loop is None else loop.free_joints

    @property
    def length_scale(self) -> float:
        """The robot's size [m]: the legs' or the loop's longest span (1 for a tree)."""
        loop = self._topology.loop
        return (self._legs.length_scale if self._legs is not None
                else loop.length_scale if loop is not None else 1.0)

    @property
    def working_modes(self) -> tuple[str, ...]:
        """The valid working modes (inverse kinematics branches) of a five-bar.

        Empty for a tree and for a general loop, which stays on the branch of its current
        assembly (its closure and inverse kinematics start from the last solution).
        """
        return WORKING_MODES if self.is_closed and self.legs is not None else ()

    @property
    def assembly_modes(self) -> tuple[str, ...]:
        """The valid assembly modes (forward kinematics branches) of a five-bar.

        Empty for a tree and for a general loop (see :attr:`working_modes`).
        """
        return ASSEMBLY_MODES if self.is_closed and self.legs is not None else ()

    @property
    def motors(self) -> tuple[MotorModel, ...] | None:
        """The motors declared (sidecar ``motors:`` or :meth:`with_motors`), or None.

        Their reflected inertia, friction and torque limit are in ``model.armature``,
        ``model.damping``, ``model.friction`` and ``model.effortLimit``; a later change of
        those arrays in ``robot.model`` drops the declaration (None).
        """
        self._sync()
        return self._motors

    def with_modes(self, working_mode: str | None = None,
                   assembly_mode: str | None = None) -> Robot:
        """A copy of this robot in other working and/or assembly modes (same backend).

        Args:
            working_mode: One of :attr:`working_modes`; None keeps the current one.
            assembly_mode: One of :attr:`assembly_modes`; None keeps the current one.

        Raises:
            InvalidInputError: On a mode that is not valid (``""`` included).
        """
        return self._copy(
            working_mode=self.working_mode if working_mode is None else working_mode,
            assembly_mode=self.assembly_mode if assembly_mode is None else assembly_mode)

    def with_motors(self, motors: MotorModel | tuple[MotorModel, ...] | list[MotorModel]
                    ) -> Robot:
        """A copy of this robot with motor models (same modes, backend and settings).

        Args:
            motors: One :class:`~pinfivebar.MotorModel` per motor, in motor order, or one
                for every motor.

        Returns:
            The new robot; its mass matrix includes each motor's reflected inertia
            ``gear_ratio^2 rotor_inertia`` and its simulations the motors' friction.

        Raises:
            InvalidInputError: If ``motors`` is not MotorModel(s), one per motor.
        """
        return self._copy(motors=motors)

    @property
    def payload(self) -> float:
        """Mass of the point payload at the endpoint [kg] (0: none; see :meth:`with_payload`)."""
        return self._payload

    def with_payload(self, mass: float) -> Robot:
        """A copy of this robot carrying a point mass at its endpoint (same modes, backend).

        The mass sits at the endpoint frame's origin, on the body that frame is attached
        to; its inertia about its own centre is zero. ``with_payload(0.0)`` removes it.
        The payload is kept by the robot's copies, pickles and saved results
        (:class:`~pinfivebar.io.record.RobotRecord`).

        Args:
            mass: Payload mass [kg] (>= 0): it replaces this robot's payload, if any.

        Returns:
            The new robot.

        Raises:
            InvalidInputError: If ``mass`` is not a finite number >= 0.
        """
        return self._copy(payload=mass)

    def _unloaded_model(self) -> pin.Model:
        """A copy of ``self.model`` without the payload (the constructor adds it back)."""
        self._sync()
        if self._payload == 0.0:
            return self.model
        return _with_point_mass(self.model, self._topology.endpoint_id, -self._payload)

    def _copy(self, **changes: object) -> Robot:
        """A new robot of this one's constructor arguments (backend: the one in use)."""
        args: dict[str, object] = dict(
            source=self.source, working_mode=self.working_mode,
            assembly_mode=self.assembly_mode, backend=self.backend, settings=self._settings,
            motors=self._motors, closure_type=self.closure_type, effector=self._effector,
            payload=self._payload)
        args.update(changes)
        return type(self)(self._unloaded_model(), self.motor_joints, self.closure_frames,
                          **args)  # type: ignore[arg-type]

    def __reduce__(self) -> tuple:
        """Pickle as the constructor's arguments (the Pinocchio model pickles itself).

        The backend is the one in use (not a request such as "auto"), so that a copy in
        another process computes what this robot computes, or refuses to load there
        (:class:`~pinfivebar.exceptions.BackendError`) when that backend is missing.
        """
        return (_rebuild_robot, (self._unloaded_model(), self.motor_joints,
                                 self.closure_frames, self.source, self.working_mode,
                                 self.assembly_mode, self.backend, self._settings,
                                 self._motors, self.closure_type, self._effector,
                                 self._payload))

    def __repr__(self) -> str:
        kind = ("tree" if not self.is_closed else "five-bar" if self._legs is not None
                else f"{self.closure_type} loop")
        return (f"Robot({self.model.name!r}, {kind}, motors={list(self.motor_joints)}, "
                f"working_mode={self.working_mode!r}, assembly_mode={self.assembly_mode!r}, "
                f"backend={self.backend!r})")

    # ----------------------------------------------------------------- the motor chart
    def _at(self, q: object, name: str = "q") -> _Parts:
        """This thread's parts, their state (and backend) at the loop closed at q [rad]."""
        parts = self._sync()
        parts.kinematics.at(self._vector(q, name))
        return parts

    def _vector(self, value: object, name: str) -> np.ndarray:
        """``as_vector(value, n, name)``, with a cheap path for a finite float64 (n,) array."""
        if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == self._shape \
                and math.isfinite(sum(value.tolist())):
            return value
        return as_vector(value, self.n_motors, name)

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Tree configuration [rad], shape (nq,), for motor angles q [rad] with the loop closed.

        Raises:
            ClosureError: If the loop cannot close at these motor angles.
            SingularityError: If the passive closure Jacobian is singular (type 2).
        """
        return self._at(q).state.q_tree.copy()

    def null_space(self, q: np.ndarray) -> np.ndarray:
        """Map S from motor to tree velocities, shape (nv, n): ``J_c S = 0``."""
        return self._at(q).impl.null_space().copy()

    def full_velocity(self, q: np.ndarray, v: np.ndarray,
                      free_speed: np.ndarray | None = None) -> np.ndarray:
        """Tree velocity S(q) v [rad/s] for motor angles q [rad] and speeds v [rad/s].

        With :attr:`free_joints`, ``S v + S_f v_f``, where ``v_f`` is ``free_speed``
        [rad/s], one per free joint, or by default the free joints' speeds in
        ``state.v_tree``.

        Raises:
            InvalidInputError: If ``free_speed`` is not one finite speed per free joint
                (or is given for a robot without free joints).
        """
        v = self._vector(v, "v")
        free = list(self._topology.free_idx)
        if free_speed is not None:
            if not free:
                raise InvalidInputError(
                    f"free_speed = {free_speed!r} is for a loop's free joints; "
                    f"{self.model.name!r} has none (Robot.free_joints is empty)")
            free_speed = as_vector(free_speed, len(free),
                                   f"free_speed (speeds of {list(self.free_joints)}) [rad/s]")
        parts = self._at(q)
        v_tree = parts.impl.null_space() @ v
        if free:
            impl = parts.impl
            assert isinstance(impl, GeneralBackend)  # only a general loop has free joints
            spin = parts.state.v_tree[free] if free_speed is None else free_speed
            v_tree = v_tree + impl.free_speed_map() @ spin
        return v_tree

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix H(q) = S^T M S in motor coordinates, shape (n, n) [kg m^2]."""
        return self._at(q).impl.mass_matrix()

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques [N m]: ``tau = H a + bias``."""
        v = self._vector(v, "v")
        return self._at(q).impl.bias_forces(v)

    def coriolis_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Velocity-dependent part of :meth:`bias_forces` (no gravity), shape (n,) [N m]."""
        return self.bias_forces(q, v) - self.gravity_forces(q)

    def gravity_forces(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques in motor coordinates [N m]: the bias at zero speed."""
        return self.bias_forces(q, np.zeros(self.n_motors))

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Motor accelerations a = H^-1 (tau - bias) [rad/s^2] at q [rad], v [rad/s], tau [N m]."""
        tau = self._vector(tau, "tau")
        v = self._vector(v, "v")
        return self._at(q).impl.forward_dynamics(v, tau)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Motor torques tau = H a + bias [N m] at q [rad], v [rad/s], a [rad/s^2]."""
        a = self._vector(a, "a")
        v = self._vector(v, "v")
        return self._at(q).impl.inverse_dynamics(v, a)

    def motor_dynamics(self, q: np.ndarray, v: np.ndarray) -> MotorDynamics:
        """Mass matrix, bias forces, endpoint Jacobian and its derivative in one pass."""
        v = self._vector(v, "v")
        return MotorDynamics._make(self._at(q).impl.motor_dynamics(v))

    def friction_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The joints' friction in motor coordinates at a sliding state [N m], shape (n,).

        ``S^T (b * v_tree + c * sign(v_tree))`` with ``v_tree = S v`` and the joints'
        viscous ``b`` (``model.damping``) and Coulomb ``c`` (``model.friction``)
        coefficients: the torque the motors must add to keep moving at ``v``. (A joint at
        rest gets 0 here; in a simulation it sticks, see :mod:`pinfivebar.model.motors`.)

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
        """
        v = self._vector(v, "v")
        if self._topology.free_idx:  # the free joints' friction too (backends.general)
            return self._at(q).impl.friction_torque(v)
        return friction_torque(self.model, self.null_space(q), v)

    def motor_torque(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Torques the motors apply for accelerations ``a`` at a sliding state [N m].

        :meth:`inverse_dynamics` plus :meth:`friction_torque`: what a model-based
        controller that knows the friction commands.

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
            a: Motor accelerations [rad/s^2], shape (n,).
        """
        return self.inverse_dynamics(q, v, a) + self.friction_torque(q, v)

    def path_dynamics(self, s: np.ndarray, q: np.ndarray, dq: np.ndarray,
                      ddq: np.ndarray) -> PathDynamics:
        """The motor torques along a path, tau = a s_ddot + b s_dot^2 + c + f s_dot.

        One backend call for the whole path (the compiled engine closes the loop and
        evaluates every row in C++). Friction is the joints' (``model.damping``,
        ``model.friction``), for a motion with ``s_dot > 0``.

        Args:
            s: Path parameter values [m] (task) or [rad] (joint), shape (N,), carried
                into the result.
            q: Motor angles q(s) [rad], shape (N, n), in small steps (each row's loop is
                closed from the previous row's, starting from this robot's modes).
            dq: q'(s) [rad per unit of s], shape (N, n).
            ddq: q''(s) [rad per unit of s squared], shape (N, n).

        Returns:
            A :class:`~pinfivebar.robot.dynamics.PathDynamics`.

        Raises:
            InvalidInputError: On arrays of the wrong shape or not finite.
            SingularityError: If the path meets a type 2 singularity.
            ClosureError: If the loop does not close on the way.
        """
        rows = np.shape(q)[0] if np.ndim(q) == 2 else -1
        arrays = []
        for name, value in (("q", q), ("dq", dq), ("ddq", ddq)):
            try:
                array = np.ascontiguousarray(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"{name} must be numeric, got {value!r}") from exc
            if array.shape != (rows, self.n_motors) or rows < 1:
                raise InvalidInputError(
                    f"{name} must have shape (N, {self.n_motors}) like q, got {array.shape}")
            if not np.all(np.isfinite(array)):
                raise InvalidInputError(f"{name} must be finite")
            arrays.append(array)
        params = np.asarray(s, dtype=float)
        if params.shape != (rows,):
            raise InvalidInputError(f"s must have shape ({rows},) like q, got {params.shape}")
        guess = self.full_configuration(arrays[0][0])
        parts = self._sync()
        trees, a, b, c, maps = parts.impl.path_terms(guess, *arrays)
        parts.state.q_tree = trees[-1]
        v_tree = np.einsum("ijk,ik->ij", maps, arrays[1])
        damping, coulomb = np.asarray(self.model.damping), np.asarray(self.model.friction)
        c = c + np.einsum("ijk,ij->ik", maps, coulomb * coulomb_sign(v_tree))
        f = np.einsum("ijk,ij->ik", maps, damping * v_tree)
        return PathDynamics(params.copy(), arrays[0], trees, a, b, c, f)

    # ----------------------------------------------------------------- kinematics
    def endpoint(self, q: np.ndarray) -> np.ndarray:
        """Endpoint position (x, y) [m] for motor angles q [rad] (the first closure frame)."""
        return self._sync().kinematics.endpoint(self._vector(q, "q"))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Endpoint Jacobian dx/dq in motor coordinates, shape (2, n) [m/rad]."""
        return self._sync().kinematics.jacobian(self._vector(q, "q"))

    def jacobian_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Time derivative of the endpoint Jacobian, shape (2, n) [m/(rad s)]."""
        self._require_closed("jacobian_derivative")
        derivative = self.motor_dynamics(q, v).jacobian_derivative
        assert derivative is not None  # a closed robot's
        return derivative

    def solve_jacobian(self, q: np.ndarray, rhs: np.ndarray, jacobian: np.ndarray | None = None
                       ) -> np.ndarray:
        """Solve J(q) z = rhs, raising a clear error at a serial (type 1) singularity.

        Args:
            q: Motor angles [rad], shape (n,).
            rhs: Right-hand side [m] (or [m/s], [m/s^2]: z then in [rad], [rad/s],
                [rad/s^2]), shape (2,) or (2, k).
            jacobian: J(q) [m/rad] if already known.

        Raises:
            SingularityError: If ``|det J| / (l1_L l1_R)`` is below
                ``settings.singular_tolerance`` (a leg stretched or folded); see
                :func:`pinfivebar.model.kinematics.solve_jacobian`.
        """
        q = as_vector(q, self.n_motors, "q")
        if np.ndim(rhs) != 2:
            rhs = as_vector(rhs, 2, "rhs")
        kinematics = self._sync().kinematics
        j = kinematics.jacobian(q) if jacobian is None else jacobian
        return solve_jacobian(j, rhs, q, kinematics.type1_tolerance())

    def inverse_kinematics(self, x: np.ndarray) -> np.ndarray:
        """Motor angles [rad] that put the endpoint at x [m], in this robot's working mode.

        A five-bar: the closed-form legs give the start, Newton iterations on Pinocchio's
        endpoint and Jacobian refine it to ``settings.ik_tolerance``. A general loop:
        Newton iterations from the state's motor angles (its current assembly).

        Raises:
            WorkspaceError: If x is outside the workspace of this working and assembly mode.
        """
        self._require_closed("inverse_kinematics")
        return self._sync().kinematics.inverse_kinematics(as_vector(x, 2, "x"))

    # ----------------------------------------------------------------- closure
    def closure_jacobian(self, q_full: np.ndarray) -> np.ndarray:
        """Closure constraint Jacobian d(p_a - p_b)/dq_tree at a tree configuration [m/rad].

        Shape (2, nv) for a five-bar (the plane's rows); (3, nv) or (6, nv) for a general
        loop's 3d or 6d closure.
        """
        self._require_closed("closure_jacobian")
        return closure.closure_jacobian(self.model, self.data, self.topology,
                                        as_vector(q_full, self.model.nq, "q_full"))

    def closure_frame_positions(self, q_full: np.ndarray) -> np.ndarray:
        """Positions [m] of the two closure frames at a tree configuration, shape (2, 3)."""
        self._require_closed("closure_frame_positions")
        return closure.closure_frame_positions(self.model, self.data, self.topology,
                                               as_vector(q_full, self.model.nq, "q_full"))

    def closure_residual(self, q_full: np.ndarray) -> float:
        """Distance between the two closure frames at a tree configuration [m]."""
        if not self.is_closed:
            return 0.0
        return closure.closure_residual(self.model, self.data, self.topology,
                                        as_vector(q_full, self.model.nq, "q_full"))

    def _require_closed(self, what: str) -> None:
        if not self.is_closed:
            raise InvalidInputError(
                f"{what} needs a robot with a loop closure; {self.model.name!r} is a serial tree")


def _rebuild_robot(model: pin.Model, motor_joints: tuple[str, ...],
                   closure_frames: tuple[str, str] | None, source: Path | None,
                   working_mode: str, assembly_mode: str, backend: str = "auto",
                   settings: Settings | None = None, motors: tuple | None = None,
                   closure_type: str = "3d", effector: str | None = None,
                   payload: float = 0.0) -> Robot:
    """Unpickle a :class:`Robot` (see :meth:`Robot.__reduce__`; the model is unloaded)."""
    return Robot(model, motor_joints, closure_frames, source=source,
                 working_mode=working_mode, assembly_mode=assembly_mode, backend=backend,
                 settings=settings, motors=motors, closure_type=closure_type,
                 effector=effector, payload=payload)


def _with_point_mass(model: pin.Model, frame_id: int, mass: float) -> pin.Model:
    """A copy of ``model`` with a point mass [kg] (negative: removed) at a frame's origin."""
    model = pin.Model(model)
    frame = model.frames[frame_id]
    joint = frame.parentJoint
    # Spatial inertias add linearly (a negative mass takes a point mass back out).
    model.inertias[joint] = model.inertias[joint] + pin.Inertia(
        mass, np.array(frame.placement.translation), np.zeros((3, 3)))
    return model
