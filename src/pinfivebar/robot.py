"""A robot on Pinocchio: the kinematic tree, its loop closure and motor coordinates.

:class:`Robot` is a facade. It holds a Pinocchio model of the robot's *tree* (two open
chains for a five-bar), the loop closure ``p_a(q) = p_b(q)`` between two frames, the
closed-form planar legs (:attr:`Robot.legs`) and one backend
(:mod:`pinfivebar.backends`: the Python reference or the compiled engine) that computes
every term in *motor coordinates* ``q = (q_L, q_R)`` [rad]:

- the full tree configuration: passive angles by Newton iterations on the constraint
  Jacobian, from the closed-form assembly of the legs in the robot's assembly mode;
- the null-space map ``S = d q_tree / d q_motor`` of the constraint Jacobian;
- ``H = S^T M S`` (``crba``) and the bias ``S^T rnea(q, S v, S_dot v)``, so that
  ``tau = H a + bias``.

A robot without a loop (a serial URDF with no sidecar) is the plain tree: every joint is
a motor and ``S = I``, through the same code.

``robot.model`` may be changed after loading (``robot.model.armature[:] = ...``): the
next call sees that the model differs from the one the backend was built from and
rebuilds the robot's legs, limits and backend from it, whichever backend is in use.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ._validation import as_vector
from .backends import make_backend
from .backends.topology import read_topology
from .exceptions import (
    InvalidInputError,
)
from .model.kinematics import inverse_kinematics, solve_jacobian
from .model.legs import Legs
from .model.loop_kinematics import loop_inverse_kinematics
from .model.modes import ASSEMBLY_MODES, WORKING_MODES, check_assembly_mode, check_working_mode
from .model.motors import MotorModel, apply_motors, check_motors, motors_match
from .model.settings import Settings
from .robot_closure import ClosureMethods
from .robot_motors import MotorMethods

__all__ = ["MotorDynamics", "Robot"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_FLOAT64 = np.dtype(np.float64)


class MotorDynamics(NamedTuple):
    """Dynamics and kinematics terms at one state, in motor coordinates.

    Attributes:
        mass_matrix: H(q), shape (n, n) [kg m^2].
        bias_forces: Coriolis, centrifugal and gravity torques, shape (n,) [N m].
        jacobian: Endpoint Jacobian dx/dq, shape (2, n) [m/rad] (closed robots).
        jacobian_derivative: Its time derivative, shape (2, n) [m/(rad s)].
    """

    mass_matrix: np.ndarray
    bias_forces: np.ndarray
    jacobian: np.ndarray | None
    jacobian_derivative: np.ndarray | None


class Robot(ClosureMethods, MotorMethods):
    """A robot tree in Pinocchio, with an optional loop closure, in motor coordinates.

    Use :func:`pinfivebar.load_robot` to build one from a URDF and its sidecar.

    Args:
        model: Pinocchio model of the tree.
        motor_joints: Names of the actuated joints, in motor-coordinate order.
        closure_frames: Names of the two frames that coincide, or None for a tree.
        source: File the robot was loaded from, if any.
        working_mode: Elbow signs for :meth:`inverse_kinematics` (:mod:`pinfivebar.modes`).
        assembly_mode: Side on which the distal links meet, for :meth:`full_configuration`.
        backend: ``"auto"``, ``"compiled"`` or ``"python"`` (:mod:`pinfivebar.backends`).
        settings: Tolerances and iteration counts; default :class:`Settings()`.
        motors: One :class:`~pinfivebar.MotorModel` per motor (or one for all), written
            into a copy of ``model`` (armature, damping, friction, effort limit of the
            motor joints); None keeps the model's values.
        closure_type: ``"3d"`` (the frames' origins coincide) or ``"6d"`` (a weld).
        effector: Frame of the endpoint of a general loop (None: a frame named
            ``effector``, ``end_effector`` or ``tool``, else the first closure frame).

    A loop other than the planar five-bar (:mod:`pinfivebar.backends.topology`) is a
    *general loop* (:attr:`loop`; :attr:`legs` is None): its closure is solved
    numerically from the previous configuration, its endpoint lives in the mechanism's
    plane and :meth:`inverse_kinematics` starts from the current configuration (the
    working and assembly modes do not apply).

    Attributes:
        model: Pinocchio model of the tree.
        data: Pinocchio data used by this robot's kinematics methods.
        source: File the robot was loaded from, if any.
        motor_joints: Names of the actuated joints.
        closure_frames: Names of the two closure frames, or None.
        working_mode: Working mode (see :mod:`pinfivebar.modes`).
        assembly_mode: Assembly mode.
        effort_limit: Motor torque limits from the URDF [N m], shape (n,).
        velocity_limit: Motor speed limits from the URDF [rad/s], shape (n,).
    """

    def __init__(self, model: pin.Model, motor_joints: list[str] | tuple[str, ...],
                 closure_frames: tuple[str, str] | None = None, *,
                 source: str | Path | None = None, working_mode: str = "+-",
                 assembly_mode: str = "+", backend: str = "auto",
                 settings: Settings | None = None,
                 motors: MotorModel | tuple[MotorModel, ...] | list[MotorModel] | None = None,
                 closure_type: str = "3d", effector: str | None = None) -> None:
        if settings is not None and not isinstance(settings, Settings):
            raise InvalidInputError(
                f"settings must be a pinfivebar Settings, got {type(settings).__name__}")
        self.source = Path(source) if source is not None else None
        self.motor_joints = tuple(motor_joints)
        self.closure_frames = None if closure_frames is None else tuple(closure_frames)
        self.closure_type = str(closure_type).lower()
        self._effector = effector
        self.working_mode = working_mode
        self.assembly_mode = assembly_mode
        self._signs = check_working_mode(working_mode)
        self._sigma = check_assembly_mode(assembly_mode)
        self._settings = settings or Settings()
        self._backend_request = backend
        self._motors = None
        if motors is not None:
            self._motors = check_motors(motors, len(self.motor_joints))
            model = apply_motors(model, self.motor_joints, self._motors)
        self.model = model
        self._build()

    def _build(self) -> None:
        """Read the topology, legs and limits off ``self.model`` and make the backend."""
        model = self.model
        self._snapshot = pin.Model(model)
        self._revision = getattr(self, "_revision", -1) + 1
        self.data = model.createData()
        self._topology, self._legs = read_topology(model, self.motor_joints,
                                                   self.closure_frames, self._settings,
                                                   self.source, self.closure_type,
                                                   self._effector)
        self.motor_v_idx = np.array(self._topology.motor_idx, dtype=int)
        self.passive_v_idx = np.array(self._topology.passive_idx, dtype=int)
        self.n_motors = len(self.motor_joints)
        self.effort_limit = np.array(model.effortLimit)[self.motor_v_idx].copy()
        self.velocity_limit = np.array(model.velocityLimit)[self.motor_v_idx].copy()
        self.endpoint_frame = model.frames[self._topology.endpoint_id].name
        self._shape = (self.n_motors,)
        self._coincidence = self._settings.coincidence_tolerance * self.length_scale
        self._impl = make_backend(self._backend_request, model, self._topology, self._settings)
        if self._motors is not None and not motors_match(model, self.motor_v_idx, self._motors):
            self._motors = None  # robot.model was changed since: its arrays are the truth

    def _sync(self) -> None:
        """Rebuild from ``self.model`` if it changed since the backend was built."""
        if self.model != self._snapshot:
            self._build()

    # ----------------------------------------------------------------- properties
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
        return self._impl.name

    @property
    def implementation(self):
        """The backend object (see :class:`pinfivebar.backends.Backend`), up to date."""
        self._sync()
        return self._impl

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
    def is_closed(self) -> bool:
        """True if the robot has a loop closure."""
        return self.closure_frames is not None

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

    def _copy(self, **changes) -> Robot:
        """A new robot of this one's constructor arguments (backend: the one in use)."""
        args = dict(source=self.source, working_mode=self.working_mode,
                    assembly_mode=self.assembly_mode, backend=self.backend,
                    settings=self._settings, motors=self._motors,
                    closure_type=self.closure_type, effector=self._effector)
        args.update(changes)
        return type(self)(self.model, self.motor_joints, self.closure_frames, **args)

    def __reduce__(self) -> tuple:
        """Pickle as the constructor's arguments (the Pinocchio model pickles itself).

        The backend is the one in use (not a request such as "auto"), so that a copy in
        another process computes what this robot computes, or refuses to load there
        (:class:`~pinfivebar.exceptions.BackendError`) when that backend is missing.
        """
        return (_rebuild_robot, (self.model, self.motor_joints, self.closure_frames,
                                 self.source, self.working_mode, self.assembly_mode,
                                 self.backend, self._settings, self._motors,
                                 self.closure_type, self._effector))

    def __repr__(self) -> str:
        kind = ("tree" if not self.is_closed else "five-bar" if self._legs is not None
                else f"{self.closure_type} loop")
        return (f"Robot({self.model.name!r}, {kind}, motors={list(self.motor_joints)}, "
                f"working_mode={self.working_mode!r}, assembly_mode={self.assembly_mode!r}, "
                f"backend={self.backend!r})")

    # ----------------------------------------------------------------- state
    def _at(self, q, name: str = "q") -> np.ndarray:
        """Checked motor angles q; the backend's current configuration closed at q."""
        self._sync()
        q = self._vector(q, name)
        items = q.tolist()
        impl = self._impl
        if impl.key != tuple(items):
            impl.close(self._guess(items))
        return q

    def _vector(self, value, name: str) -> np.ndarray:
        """``as_vector(value, n, name)``, with a cheap path for a finite float64 (n,) array."""
        if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == self._shape \
                and math.isfinite(sum(value.tolist())):
            return value
        return as_vector(value, self.n_motors, name)

    def _guess(self, items: list[float]) -> np.ndarray:
        """Tree configuration at motor angles ``items`` from the closed-form assembly."""
        guess = [0.0] * self.model.nq
        for i, value in zip(self._topology.motor_idx, items, strict=True):
            guess[i] = value
        if self._legs is not None:
            p_left, p_right = self._topology.passive_idx
            guess[p_left], guess[p_right] = self._legs.passive_angles(
                *items, self._sigma, self._coincidence)
        return np.array(guess)

    def use_configuration(self, q_full: np.ndarray) -> None:
        """Take a closed tree configuration [rad] as the state at its motor angles.

        The next motor-term calls at those motor angles use ``q_full`` as it is, without
        solving the closure (the simulator hands its states to model-based controllers
        this way; the simulator has brought the robot up to date with its model before
        the run, so this hook does not check for model changes).
        """
        if not (type(q_full) is np.ndarray and q_full.dtype is _FLOAT64
                and q_full.shape == (self.model.nq,)):
            q_full = as_vector(q_full, self.model.nq, "q_full")
        self._impl.set_configuration(q_full)

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Tree configuration [rad], shape (nq,), for motor angles q [rad] with the loop closed.

        Raises:
            ClosureError: If the loop cannot close at these motor angles.
            SingularityError: If the passive closure Jacobian is singular (type 2).
        """
        self._at(q)
        return self._impl.configuration()

    def null_space(self, q: np.ndarray) -> np.ndarray:
        """Map S from motor to tree velocities, shape (nv, n): ``J_c S = 0``."""
        self._at(q)
        return self._impl.null_space().copy()

    def full_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Tree velocity S(q) v [rad/s] for motor angles q [rad] and speeds v [rad/s]."""
        v = self._vector(v, "v")
        return self.null_space(q) @ v

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix H(q) = S^T M S in motor coordinates, shape (n, n) [kg m^2]."""
        self._at(q)
        return self._impl.mass_matrix()

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques [N m]: ``tau = H a + bias``."""
        v = self._vector(v, "v")
        self._at(q)
        return self._impl.bias_forces(v)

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
        self._at(q)
        return self._impl.forward_dynamics(v, tau)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Motor torques tau = H a + bias [N m] at q [rad], v [rad/s], a [rad/s^2]."""
        a = self._vector(a, "a")
        v = self._vector(v, "v")
        self._at(q)
        return self._impl.inverse_dynamics(v, a)

    def motor_dynamics(self, q: np.ndarray, v: np.ndarray) -> MotorDynamics:
        """Mass matrix, bias forces, endpoint Jacobian and its derivative in one pass."""
        v = self._vector(v, "v")
        self._at(q)
        return MotorDynamics._make(self._impl.motor_dynamics(v))

    # ----------------------------------------------------------------- kinematics
    def endpoint(self, q: np.ndarray) -> np.ndarray:
        """Endpoint position (x, y) [m] for motor angles q [rad] (the first closure frame)."""
        q_full = self.full_configuration(q)
        pin.forwardKinematics(self.model, self.data, q_full)
        point = pin.updateFramePlacement(self.model, self.data,
                                         self._topology.endpoint_id).translation
        loop = self._topology.loop
        return point[:2].copy() if loop is None else loop.to_plane(point)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Endpoint Jacobian dx/dq in motor coordinates, shape (2, n) [m/rad]."""
        q_full = self.full_configuration(q)
        s = self._impl.null_space()
        pin.computeJointJacobians(self.model, self.data, q_full)
        j = pin.getFrameJacobian(self.model, self.data, self._topology.endpoint_id, _LWA)
        loop = self._topology.loop
        return (j[:2] if loop is None else loop.plane.T @ j[:3]) @ s

    def jacobian_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Time derivative of the endpoint Jacobian, shape (2, n) [m/(rad s)]."""
        self._require_closed("jacobian_derivative")
        return self.motor_dynamics(q, v).jacobian_derivative

    def solve_jacobian(self, q: np.ndarray, rhs: np.ndarray, jacobian: np.ndarray | None = None
                       ) -> np.ndarray:
        """Solve J(q) z = rhs (see :func:`pinfivebar.model.kinematics.solve_jacobian`)."""
        return solve_jacobian(self, q, rhs, jacobian)

    def inverse_kinematics(self, x: np.ndarray) -> np.ndarray:
        """Motor angles [rad] that put the endpoint at x [m], in this robot's working mode.

        See :func:`pinfivebar.model.kinematics.inverse_kinematics`.

        Raises:
            WorkspaceError: If x is outside the workspace of this working and assembly mode.
        """
        self._require_closed("inverse_kinematics")
        if self._topology.loop is not None:
            return loop_inverse_kinematics(self, as_vector(x, 2, "x"))
        return inverse_kinematics(self, as_vector(x, 2, "x"))



def _rebuild_robot(model: pin.Model, motor_joints: tuple[str, ...],
                   closure_frames: tuple[str, str] | None, source: Path | None,
                   working_mode: str, assembly_mode: str, backend: str = "auto",
                   settings: Settings | None = None, motors: tuple | None = None,
                   closure_type: str = "3d", effector: str | None = None) -> Robot:
    """Unpickle a :class:`Robot` (see :meth:`Robot.__reduce__`)."""
    return Robot(model, motor_joints, closure_frames, source=source, working_mode=working_mode,
                 assembly_mode=assembly_mode, backend=backend, settings=settings, motors=motors,
                 closure_type=closure_type, effector=effector)
