"""Joint-space controllers: small objects with one method, ``torque(t, q, v)``.

Each controller owns its reference (a :class:`~pinfivebar.MinimumJerkPath` in task or
joint space) and is bound to a robot when a simulation starts. Binding turns a
task-space reference into motor references through the robot's inverse kinematics and
Jacobians — ``q_d = IK(x_d)``, ``v_d = J^-1 x_dot_d``,
``a_d = J^-1 (x_ddot_d - J_dot v_d)`` — precomputed on the simulation's time grid.

Gains are scalars or per-joint vectors: ``kp`` in [N m/rad], ``kd`` in [N m s/rad].
"""

from __future__ import annotations

import threading
import weakref
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._validation import as_gain
from ..exceptions import InvalidInputError
from ..model.kinematics import PATH_SINGULARITY_TOLERANCE
from ..robot.paths import task_to_joint
from .planner import MinimumJerkPath

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "CONTROLLERS",
    "ComputedTorqueController",
    "Controller",
    "FeedforwardPDController",
    "GravityCompensatedPDController",
    "ModelLaw",
    "PDController",
    "ReferenceSamples",
    "VELOCITY_ESTIMATES",
    "controller_class",
]

#: The speed estimates a controller may use (see :class:`Controller`).
VELOCITY_ESTIMATES = ("measured", "backward_difference")


class ModelLaw(NamedTuple):
    """A model-based law as data, for a simulator to evaluate without calling ``torque``.

    In motor coordinates at grid sample i, with H, b, J, J_dot the motor terms at the
    state and ``pd = pd_offset[i] - kp q - kd v`` (see
    :data:`pinfivebar.backends.protocol.LAWS` for the formula of each kind).

    Attributes:
        kind: ``"pd"``, ``"gravity-pd"``, ``"feedforward-task"``, ``"feedforward-joint"``
            or ``"computed-torque"``.
        pd_offset: ``kp q_d + kd v_d`` on the grid [N m], shape (N, n).
        reference: The law's reference on the grid, shape (N, 2) [m/s^2] (endpoint
            accelerations) or (N, n); shape (0, n) for ``"pd"``, which has none.
        kp: Proportional gains, shape (n,).
        kd: Derivative gains, shape (n,).
    """

    kind: str
    pd_offset: np.ndarray
    reference: np.ndarray
    kp: np.ndarray
    kd: np.ndarray


class ReferenceSamples(NamedTuple):
    """A controller's reference on a time grid.

    Attributes:
        t: Times [s], shape (N,).
        q: Desired motor angles [rad], shape (N, n).
        v: Desired motor speeds [rad/s], shape (N, n).
        a: Desired motor accelerations [rad/s^2], shape (N, n).
        x: Desired endpoint [m], shape (N, 2) (NaN for a serial robot).
        xd: Desired endpoint velocity [m/s], shape (N, 2).
        xdd: Desired endpoint acceleration [m/s^2], shape (N, 2).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray


#: The last samples of each robot's references, by (path, grid, tolerance, the robot's
#: revision): a sweep binds the same reach to the same robot many times. Read-only arrays.
_SAMPLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_SAMPLES_LOCK = threading.Lock()
_SAMPLES_PER_ROBOT = 8


def reference_samples(robot: Robot, reference: MinimumJerkPath, times: np.ndarray,
                      tolerance: float = PATH_SINGULARITY_TOLERANCE) -> ReferenceSamples:
    """Sample a reference on a time grid, in joint and task space (cached, read-only).

    The samples of the last few (reference, times, tolerance) of a robot are kept, keyed
    also by :attr:`Robot.revision`, so a change of ``robot.model`` samples anew; the
    arrays returned are read-only (they may be shared by several controllers).

    Args:
        robot: The robot the reference is for.
        reference: Task-space (endpoint [m]) or joint-space (motor angles [rad]) path.
        times: Times [s], shape (N,).
        tolerance: Singularity tolerance for task-space references.

    Raises:
        WorkspaceError: If a task-space reference leaves the workspace.
        SingularityError: If it comes within ``tolerance`` of a singularity.
    """
    times = np.asarray(times, dtype=float)
    key = (id(reference), robot.revision, float(tolerance), times.shape, times.tobytes())
    with _SAMPLES_LOCK:
        kept = _SAMPLES.get(robot, {}).get(key)
    if kept is not None and kept[0] is reference:
        return kept[1]
    samples = _sample(robot, reference, times, tolerance)
    for array in samples:
        array.setflags(write=False)
    with _SAMPLES_LOCK:
        per_robot = _SAMPLES.setdefault(robot, {})
        if len(per_robot) >= _SAMPLES_PER_ROBOT:
            per_robot.pop(next(iter(per_robot)))
        per_robot[key] = (reference, samples)
    return samples


def _sample(robot: Robot, reference: MinimumJerkPath, times: np.ndarray,
            tolerance: float) -> ReferenceSamples:
    """The samples of :func:`reference_samples`, computed."""
    times = times.copy()
    s = reference.sample(times)
    if reference.space == "task":
        if not robot.is_closed:
            raise InvalidInputError(
                "a task-space reference needs a five-bar; use space='joint' for a serial robot")
        if reference.dim != 2:
            raise InvalidInputError(f"a task-space reference must be 2-D, got {reference.dim}-D")
        path = task_to_joint(robot, s.position, s.velocity, s.acceleration, times=times,
                             tolerance=tolerance)
        return ReferenceSamples(times, path.q, path.v, path.a, s.position, s.velocity,
                                s.acceleration)
    if reference.dim != robot.n_motors:
        raise InvalidInputError(
            f"a joint-space reference for this robot must have {robot.n_motors} coordinates, "
            f"got {reference.dim}")
    nan = np.full((len(times), 2), np.nan)
    x = nan.copy()
    if robot.is_closed:
        x = np.array([robot.endpoint(q) for q in s.position])
    return ReferenceSamples(times, s.position, s.velocity, s.acceleration, x, nan, nan.copy())


class Controller:
    """Base class: a reference, PD gains and a velocity estimate; subclasses add the law.

    Args:
        reference: The path to follow, in task space (endpoint [m]) or joint space [rad].
        kp: Proportional gain, scalar or per joint [N m/rad].
        kd: Derivative gain, scalar or per joint [N m s/rad].
        velocity_estimate: ``"measured"`` uses the measured motor speeds;
            ``"backward_difference"`` differentiates the sampled angles, (q_k - q_{k-1}) / T,
            as a digital controller reading encoders does (a one-sample lag).
    """

    #: Short name used in results and figures.
    name = "controller"
    #: Whether :meth:`torque` evaluates the robot model (then the simulator caches the
    #: sample's tree configuration for it).
    uses_model = True

    def __init__(self, reference: MinimumJerkPath, kp: float | np.ndarray,
                 kd: float | np.ndarray, *, velocity_estimate: str = "measured") -> None:
        if not isinstance(reference, MinimumJerkPath):
            raise InvalidInputError(
                f"reference must be a pinfivebar.MinimumJerkPath (see minimum_jerk), got "
                f"{type(reference).__name__}")
        if velocity_estimate not in VELOCITY_ESTIMATES:
            raise InvalidInputError(
                f"unknown velocity_estimate {velocity_estimate!r}; valid: "
                f"{list(VELOCITY_ESTIMATES)}")
        for name, gain in (("kp", kp), ("kd", kd)):
            try:
                arr = np.atleast_1d(np.asarray(gain, dtype=float))
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"{name} must be numeric, got {gain!r}") from exc
            if arr.ndim != 1:
                raise InvalidInputError(
                    f"{name} must be a scalar or a vector, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"{name} must be finite, got {arr.tolist()}")
            if np.any(arr < 0.0):
                raise InvalidInputError(f"{name} must be >= 0, got {arr.tolist()}")
        self.reference = reference
        self._kp_input, self._kd_input = kp, kd
        self.velocity_estimate = velocity_estimate
        self.robot: Robot | None = None
        self.samples: ReferenceSamples | None = None

    @classmethod
    def from_tutorial_gains(cls, reference: MinimumJerkPath, K: float = 0.02, k: float = 100.0,
                            **kwargs) -> Controller:
        """Build from the tutorial's gains: tau = K (e + k e_dot), i.e. kp = K, kd = K k.

        Args:
            reference: The path to follow.
            K: Overall gain [N m/rad] (the tutorial's K = 0.02).
            k: Derivative time constant [s] (the tutorial's k = 100).
            **kwargs: Other arguments of the controller's constructor.
        """
        return cls(reference, K, K * k, **kwargs)

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) as bound, per joint."""
        if self.robot is None:
            raise InvalidInputError("the controller is not bound to a robot yet")
        return self.kp, self.kd

    def bind(self, robot: Robot, times: np.ndarray | None = None,
             tolerance: float = PATH_SINGULARITY_TOLERANCE) -> None:
        """Attach the robot and precompute the reference on the simulation grid.

        Args:
            robot: The robot to control.
            times: Times [s] at which :meth:`torque` will be called (increasing).
            tolerance: Singularity tolerance [-] for the reference path: the smallest
                dimensionless singularity measure it may come to (see
                :mod:`pinfivebar.singularities`).

        Raises:
            WorkspaceError: If the reference leaves the workspace.
            SingularityError: If the reference comes near a singularity.
        """
        n = robot.n_motors
        self.kp = as_gain(self._kp_input, n, "kp")
        self.kd = as_gain(self._kd_input, n, "kd")
        self.robot = robot
        if times is None:
            times = np.array([self.reference.start_time])
        self.samples = reference_samples(robot, self.reference, times, tolerance)
        self._times: list[float] | None = None  # the grid as floats, made when first read
        self._cursor = 0
        self._last: tuple[float, np.ndarray] | None = None
        # kp q_d + kd v_d on the grid: a PD law is then kp, kd and one row lookup.
        self._pd_offset = self.kp * self.samples.q + self.kd * self.samples.v

    def reset(self) -> None:
        """Forget the controller's memory (previous sample) before a new run."""
        self._cursor = 0
        self._last = None

    def _grid_index(self, t: float) -> int:
        """Index of t [s] in the precomputed grid (times are visited in order), or -1."""
        try:
            times = self._times
        except AttributeError:  # set by bind
            raise InvalidInputError(
                f"controller {self.name!r} is not bound to a robot: call "
                "bind(robot, times) before torque() (simulate binds it)") from None
        if times is None:
            times = self._times = self.samples.t.tolist()
        c = self._cursor
        n = len(times)
        while c < n and times[c] < t:
            c += 1
        if c < n and times[c] == t:
            self._cursor = c
            return c
        return -1

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired motor angles [rad], speeds [rad/s] and accelerations [rad/s^2] at t [s]."""
        c = self._grid_index(t)
        if c >= 0:
            s = self.samples
            return s.q[c], s.v[c], s.a[c]
        one = reference_samples(self.robot, self.reference, np.array([t]))
        return one.q[0], one.v[0], one.a[0]

    def _desired_task_acceleration(self, t: float) -> np.ndarray:
        c = self._grid_index(t)
        if c >= 0:
            return self.samples.xdd[c]
        return self.reference.sample(t).acceleration

    def _pd(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Kp (q_d - q) + Kd (v_d - v_est) [N m]."""
        c = self._grid_index(t)
        if c >= 0:
            return self._pd_offset[c] - self.kp * q - self.kd * self._speed(t, q, v)
        qd, vd, _ = self.desired(t)
        return self.kp * (qd - q) + self.kd * (vd - self._speed(t, q, v))

    def _speed(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self.velocity_estimate == "measured":
            return v
        last = self._last
        self._last = (t, q.copy())
        if last is None or t <= last[0]:
            return np.zeros_like(q)
        return (q - last[1]) / (t - last[0])

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Motor torques [N m] at time t [s] and motor state (q [rad], v [rad/s])."""
        raise NotImplementedError

    def affine_law(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(offsets, gain)`` if the law is ``tau_k = offsets[k] - gain @ (q, v)``, else None.

        A simulator may then evaluate it without calling :meth:`torque`; see
        :meth:`PDController.affine_law`.
        """
        return None

    def model_law(self) -> ModelLaw | None:
        """The law as a :class:`ModelLaw` on the bound grid, or None.

        Built-in model-based controllers return their law when it depends on the current
        state alone (measured speeds) and :meth:`torque` is theirs (a subclass that
        overrides it is called at each tick instead).
        """
        return None

    def _law_is_own(self, cls: type) -> bool:
        """Measured speeds, bound, and ``torque`` not overridden below ``cls``."""
        return (self.velocity_estimate == "measured" and self.samples is not None
                and type(self).torque is cls.torque)


class PDController(Controller):
    """Feedback only: tau = Kp (q_d - q) + Kd (v_d - v).

    The tutorial's feedback controller is ``PDController.from_tutorial_gains(ref, 0.02, 100)``
    (Kp = 0.02 N m/rad, Kd = 2.0 N m s/rad).
    """

    name = "feedback"
    uses_model = False

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._pd(t, q, v)

    def affine_law(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The law as ``tau_k = offsets[k] - gain @ (q, v)`` on the bound grid, if it is one.

        With measured speeds a PD law is affine in the state, so a simulator may evaluate
        it as one row lookup and one matrix product instead of calling :meth:`torque`.

        Returns:
            ``(offsets (N, n) [N m], gain (n, 2 n))``, or None when backward-difference
            speeds keep a memory (the law is then not a function of the current state
            alone) or a subclass overrides :meth:`torque`.
        """
        if not self._law_is_own(PDController):  # memory, unbound, or a subclass's law
            return None
        return self._pd_offset, np.hstack([np.diag(self.kp), np.diag(self.kd)])

    def model_law(self) -> ModelLaw | None:  # noqa: D102
        if not self._law_is_own(PDController):
            return None
        return ModelLaw("pd", self._pd_offset, np.empty((0, len(self.kp))), self.kp, self.kd)


class GravityCompensatedPDController(Controller):
    """PD plus gravity compensation: tau = Kp e + Kd e_dot + g(q)."""

    name = "pd+gravity"

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._pd(t, q, v) + self.robot.gravity_forces(q)

    def model_law(self) -> ModelLaw | None:  # noqa: D102
        if not self._law_is_own(GravityCompensatedPDController):
            return None
        return ModelLaw("gravity-pd", self._pd_offset, np.zeros_like(self._pd_offset),
                        self.kp, self.kd)


class FeedforwardPDController(Controller):
    r"""The tutorial's feedforward controller plus the same PD terms.

    .. math::

        \tau = H(q) a_{ff} + b(q, \dot q) + K_p e + K_d \dot e,\quad
        a_{ff} = J^{-1} (\ddot x_d - \dot J \dot q)

    with H, the bias b (Coriolis, centrifugal and gravity), J and J_dot from the
    Pinocchio model at the actual state. For a serial robot a_ff is the joint reference's
    acceleration.
    """

    name = "feedforward"

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        qd, vd, ad = self.desired(t)
        robot = self.robot
        terms = robot.motor_dynamics(q, v)
        if robot.is_closed and self.reference.space == "task":
            xdd = self._desired_task_acceleration(t)
            a_ff = robot.solve_jacobian(q, xdd - terms.jacobian_derivative @ v,
                                        jacobian=terms.jacobian)
        else:
            a_ff = ad
        pd = self._pd(t, q, v)
        return terms.mass_matrix @ a_ff + terms.bias_forces + pd

    def model_law(self) -> ModelLaw | None:  # noqa: D102
        if not self._law_is_own(FeedforwardPDController):
            return None
        if self.robot.is_closed and self.reference.space == "task":
            return ModelLaw("feedforward-task", self._pd_offset, self.samples.xdd, self.kp,
                            self.kd)
        return ModelLaw("feedforward-joint", self._pd_offset, self.samples.a, self.kp, self.kd)


class ComputedTorqueController(Controller):
    """Computed torque: tau = H(q) (a_d + Kd e_dot + Kp e) + b(q, q_dot).

    Here the gains shape the error dynamics: Kp in [1/s^2], Kd in [1/s].

    Args:
        reference: The path to follow.
        kp: Error stiffness, scalar or per joint [1/s^2].
        kd: Error damping, scalar or per joint [1/s].
        model: The model the law inverts instead of the robot's own rigid-body model: any
            object with ``motor_torque(q, v, a)`` [N m] (motor angles [rad], speeds
            [rad/s], accelerations [rad/s^2]), such as an identified model
            (:class:`pinfivebar.identification.IdentifiedModel`) or a :class:`Robot`
            (:meth:`Robot.motor_torque` adds its friction). None: ``H a + b`` of the
            simulated robot.
        **kwargs: Other arguments of :class:`Controller` (``velocity_estimate``).
    """

    name = "computed-torque"

    def __init__(self, reference: MinimumJerkPath, kp: float | np.ndarray,
                 kd: float | np.ndarray, *, model: object | None = None, **kwargs) -> None:
        super().__init__(reference, kp, kd, **kwargs)
        if model is not None and not callable(getattr(model, "motor_torque", None)):
            raise InvalidInputError(
                f"model must have a motor_torque(q, v, a) method (an IdentifiedModel or a "
                f"Robot), got {type(model).__name__}")
        self.model = model
        if model is not None:
            self.uses_model = False  # the simulated robot's terms are not needed

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        qd, vd, ad = self.desired(t)
        a = ad + self.kd * (vd - self._speed(t, q, v)) + self.kp * (qd - q)
        if self.model is not None:
            return np.asarray(self.model.motor_torque(q, v, a), dtype=float)
        terms = self.robot.motor_dynamics(q, v)
        return terms.mass_matrix @ a + terms.bias_forces

    def model_law(self) -> ModelLaw | None:  # noqa: D102
        if self.model is not None or not self._law_is_own(ComputedTorqueController):
            return None
        s = self.samples
        return ModelLaw("computed-torque", np.zeros_like(s.a), s.a + self.kd * s.v + self.kp * s.q,
                        self.kp, self.kd)


#: Every built-in controller by its name: the one registry (the command line, sweeps and
#: the tutorial look controllers up here).
CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls for cls in (PDController, FeedforwardPDController, ComputedTorqueController,
                              GravityCompensatedPDController)}


def controller_class(name: str) -> type[Controller]:
    """The built-in controller class called ``name`` (see :data:`CONTROLLERS`).

    Raises:
        InvalidInputError: If no built-in controller has that name (the valid ones listed).
    """
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise InvalidInputError(
            f"unknown controller {name!r}; valid: {sorted(CONTROLLERS)}") from None
