"""Joint-space controllers: small objects with one method, ``torque(t, q, v)``.

Each controller owns its reference (any object of the reference protocol,
:class:`~pinfivebar.control.Reference`: a :class:`~pinfivebar.MinimumJerkPath`, a timed
path of :mod:`pinfivebar.planning`, in task or joint space) and is bound to a robot
when a simulation starts. Binding turns a task-space reference into motor references
through the robot's inverse kinematics and Jacobians — ``q_d = IK(x_d)``, ``v_d = J^-1 x_dot_d``,
``a_d = J^-1 (x_ddot_d - J_dot v_d)`` — precomputed on the simulation's time grid.

Gains are scalars or per-joint vectors: ``kp`` in [N m/rad], ``kd`` in [N m s/rad]. A
built-in controller holds its law as data (a :class:`~pinfivebar.backends.protocol.ModelLaw`),
evaluated by :func:`~pinfivebar.backends.laws.law_torque`, as the Python backend does.
"""

from __future__ import annotations

import threading
import weakref
from bisect import bisect_left
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from .._validation import as_gain
from ..backends.laws import law_torque
from ..backends.protocol import LAWS, ModelLaw
from ..exceptions import InvalidInputError
from ..model.kinematics import PATH_SINGULARITY_TOLERANCE, five_bar_point, type1_tolerance
from ..model.modes import check_working_mode
from ..robot.closure import endpoints
from ..robot.paths import task_to_joint
from .reference import Reference, check_reference

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "CONTROLLERS",
    "ComputedTorqueController",
    "Controller",
    "FeedforwardPDController",
    "GravityCompensatedPDController",
    "MODEL_CHOICES",
    "MotorModel",
    "PDController",
    "ReferenceSamples",
    "VELOCITY_ESTIMATES",
    "controller_class",
]

_PD_CODE, _GRAVITY_PD_CODE = LAWS["pd"], LAWS["gravity-pd"]
_NO_REFERENCE = np.zeros(0)  # the reference row of a law that reads none
#: The speed estimates a controller may use (see :class:`Controller`).
VELOCITY_ESTIMATES = ("measured", "backward_difference")
#: The models a model-based controller may name: the robot's whole model (friction
#: included) or its rigid-body ("nominal") model.
MODEL_CHOICES = ("robot", "nominal")


class MotorModel(Protocol):
    """A model a :class:`ComputedTorqueController` inverts (an ``IdentifiedModel``, a ``Robot``)."""

    def motor_torque(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Motor torques [N m] at angles q [rad], speeds v [rad/s], accelerations a [rad/s^2]."""
        ...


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
        q_tree: Desired tree configurations [rad], shape (N, nq), of a tree-space
            reference (shape (0, 0) otherwise).
        v_tree: Desired tree speeds [rad/s], shape (N, nv) (or (0, 0)).
        a_tree: Desired tree accelerations [rad/s^2], shape (N, nv) (or (0, 0)).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    q_tree: np.ndarray = np.zeros((0, 0))
    v_tree: np.ndarray = np.zeros((0, 0))
    a_tree: np.ndarray = np.zeros((0, 0))


#: The last samples of each robot's references, by (path, grid, tolerance, the robot's
#: revision): a sweep binds the same reach to the same robot many times. Read-only arrays.
_SAMPLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_SAMPLES_LOCK = threading.Lock()
_SAMPLES_PER_ROBOT = 8


def reference_samples(robot: Robot, reference: Reference, times: np.ndarray,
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


def _sample(robot: Robot, reference: Reference, times: np.ndarray,
            tolerance: float) -> ReferenceSamples:
    """The samples of :func:`reference_samples`, computed."""
    times = times.copy()
    s = reference.sample(times)
    dim = np.shape(s.position)[-1] if np.ndim(s.position) == 2 else -1
    if dim < 1 or any(np.shape(a) != (len(times), dim) for a in s):
        raise InvalidInputError(
            f"reference.sample(times) of {len(times)} times must return three arrays of shape "
            f"({len(times)}, n), got shapes {[np.shape(a) for a in s]}")
    s = type(s)(*(np.asarray(a, dtype=float) for a in s))
    if not all(np.all(np.isfinite(a)) for a in s):
        raise InvalidInputError("reference.sample(times) returned non-finite values")
    if reference.space == "tree":
        return _tree_samples(robot, times, s)
    if reference.space == "task":
        if not robot.is_closed:
            raise InvalidInputError(
                "a task-space reference needs a five-bar; use space='joint' for a serial robot")
        if dim != 2:
            raise InvalidInputError(f"a task-space reference must be 2-D, got {dim}-D")
        path = task_to_joint(robot, s.position, s.velocity, s.acceleration, times=times,
                             tolerance=tolerance)
        return ReferenceSamples(times, path.q, path.v, path.a, s.position, s.velocity,
                                s.acceleration)
    if dim != robot.n_motors:
        raise InvalidInputError(
            f"a joint-space reference for this robot must have {robot.n_motors} coordinates, "
            f"got {dim}")
    nan = np.full((len(times), 2), np.nan)
    x = nan.copy()
    if robot.is_closed:
        x = np.array([robot.endpoint(q) for q in s.position])
    return ReferenceSamples(times, s.position, s.velocity, s.acceleration, x, nan, nan.copy())


def _tree_samples(robot: Robot, times: np.ndarray, s) -> ReferenceSamples:
    """The samples of a tree-space reference: its motor columns, and its endpoint."""
    nq = robot.model.nq
    if s.position.shape[1] != nq or s.velocity.shape[1] != robot.model.nv:
        raise InvalidInputError(
            f"a tree-space reference for {robot.model.name!r} must give nq = {nq} angles and "
            f"nv = {robot.model.nv} speeds and accelerations per time, got "
            f"{s.position.shape[1]} and {s.velocity.shape[1]}")
    m = robot.motor_v_idx
    if robot.is_closed:
        x = endpoints(robot.model, robot.data, robot.topology, s.position)
    else:
        x = np.full((len(times), 2), np.nan)
    nan = np.full((len(times), 2), np.nan)
    return ReferenceSamples(times, s.position[:, m], s.velocity[:, m], s.acceleration[:, m],
                            np.array(x, dtype=float), nan, nan.copy(), s.position, s.velocity,
                            s.acceleration)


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
    #: The built-in law (a kind of :data:`~pinfivebar.backends.protocol.LAWS`) that
    #: :meth:`torque` evaluates, or None for a controller that writes its own.
    law_kind: str | None = None
    #: Whether the controller follows its reference: a simulation then ends "diverged"
    #: when the motors leave it by more than ``max_error`` and judges saturation by the
    #: tracking error. A virtual environment (:mod:`pinfivebar.haptics`) tracks nothing.
    tracks = True
    #: Whether the controller feeds back the whole tree state (every joint, passive ones
    #: included): the simulator then calls :meth:`tree_torque` instead of :meth:`torque`.
    #: Such a law stays defined through type 2 singularities, where motor coordinates
    #: (the arguments of :meth:`torque`) do not determine the state.
    reads_tree_state = False

    def __init__(self, reference: Reference, kp: float | np.ndarray,
                 kd: float | np.ndarray, *, velocity_estimate: str = "measured") -> None:
        check_reference(reference)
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
    def from_tutorial_gains(cls, reference: Reference, K: float = 0.02, k: float = 100.0,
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

    def describe(self) -> str:
        """The controller and its parameters in words (quoted when a run fails)."""
        return self.name

    def bind(self, robot: Robot, times: np.ndarray | None = None,
             tolerance: float = PATH_SINGULARITY_TOLERANCE) -> None:
        """Attach the robot and precompute the reference on the simulation grid.

        Args:
            robot: The robot to control.
            times: Times [s] at which :meth:`torque` will be called (increasing).
            tolerance: Singularity tolerance [-] for the reference path: the smallest
                dimensionless singularity measure it may come to (see
                :mod:`pinfivebar.robot.singularities`).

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
        self._near: list[float] | None = None  # the last desired angles off the grid
        self._legs = robot.legs
        self._gain_lists = (self.kp.tolist(), self.kd.tolist())
        self._signs = (check_working_mode(robot.working_mode) if self._legs is not None
                       else (1.0, 1.0))
        # A reference's closed form at one time (MinimumJerkPath.values_at), if it has one.
        self._values_at = getattr(self.reference, "values_at", None)
        self._last: tuple[float, np.ndarray] | None = None
        # kp q_d + kd v_d on the grid: a PD law is then kp, kd and one row lookup.
        self._pd_offset = self.kp * self.samples.q + self.kd * self.samples.v
        kind = self._law_kind(robot)
        self._law = None if kind is None else ModelLaw(
            kind, self._pd_offset, _law_reference(kind, self.samples.a, self.samples.xdd),
            self.kp, self.kd, type1_tolerance(robot.legs, robot.settings.singular_tolerance),
            # Only a robot with friction has any to compensate (no per-tick work otherwise).
            friction=self._law_friction and bool(np.any(robot.model.damping)
                                                 or np.any(robot.model.friction)))

    #: Whether a model-based law adds the joints' friction (see ModelLaw.friction).
    _law_friction = False

    def _law_kind(self, robot: Robot) -> str | None:
        """The kind of the built-in law for this robot (None: :meth:`torque` is the law)."""
        return self.law_kind

    def _evaluate(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The built-in law's torques [N m] at t [s] (off the grid: the reference at t)."""
        c = self._grid_index(t)  # raises if unbound
        law, robot = self._law, self.robot
        if law is None or robot is None:
            raise InvalidInputError(f"controller {self.name!r} has no built-in law to evaluate")
        if c >= 0:
            offset = law.pd_offset[c]
            reference = law.reference[c] if len(law.reference) else law.reference
            pd = offset - self.kp * q - self.kd * self._speed(t, q, v)
        else:  # the grid's arithmetic, element by element on floats (the same numbers)
            qd, vd, ad, xdd = self._desired_values(t)
            kp, kd = self._gain_lists
            qs, ss = q.tolist(), self._speed(t, q, v).tolist()
            pd = np.array([kp[i] * qd[i] + kd[i] * vd[i] - kp[i] * qs[i] - kd[i] * ss[i]
                           for i in range(len(qs))])
            if law.code == _PD_CODE:
                return pd
            reference = (_NO_REFERENCE if law.code == _GRAVITY_PD_CODE
                         else _law_reference(law.kind, np.array(ad), np.array(xdd)))
        return law_torque(law.code, _RobotTerms(robot, q), q, v, pd, reference,
                          law.jacobian_tolerance, law.friction)

    def reset(self) -> None:
        """Forget the controller's memory (previous sample) before a new run."""
        self._cursor = 0
        self._last = None
        self._near = None

    def _grid_index(self, t: float) -> int:
        """Index of t [s] in the precomputed grid (times are visited in order), or -1."""
        try:
            times = self._times
        except AttributeError:  # set by bind
            raise self._not_bound() from None
        if times is None:
            samples = self.samples
            if samples is None:  # bind sets both; reset by hand since
                raise self._not_bound()
            times = self._times = samples.t.tolist()
        c = self._cursor
        n = len(times)
        if c + 1 < n and times[c] < t:  # the usual case: the next tick
            c += 1
        if c < n and times[c] == t:
            self._cursor = c
            return c
        c = bisect_left(times, t)  # anywhere else (a hardware loop's times)
        if c < n and times[c] == t:
            self._cursor = c
            return c
        return -1

    def _not_bound(self) -> InvalidInputError:
        """The error of a controller used before :meth:`bind`."""
        return InvalidInputError(
            f"controller {self.name!r} is not bound to a robot: call "
            "bind(robot, times) before torque() (simulate binds it)")

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired motor angles [rad], speeds [rad/s] and accelerations [rad/s^2] at t [s]."""
        c = self._grid_index(t)  # raises if unbound
        samples, robot = self.samples, self.robot
        if samples is None or robot is None:
            raise self._not_bound()
        if c >= 0:
            return samples.q[c], samples.v[c], samples.a[c]
        return self._desired_at(t)[:3]

    def _desired_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, v_d, a_d, the reference's acceleration) at t [s] off the grid, in closed form.

        A joint-space reference is the reference itself; a five-bar's task-space one goes
        through the closed-form legs at one point (:func:`five_bar_point`), unwrapped next
        to the last desired angles: a few µs, no search over the grid. A general loop's
        solves its inverse kinematics (Newton, as :func:`reference_samples`).
        """
        q, v, a, xdd = self._desired_values(t)
        return np.array(q), np.array(v), np.array(a), np.array(xdd)

    def _desired_values(self, t: float) -> tuple[list, list, list, list]:
        """:meth:`_desired_at` as lists of floats."""
        robot, samples = self.robot, self.samples
        if robot is None or samples is None:
            raise self._not_bound()
        values = self._values_at
        if values is not None:  # a MinimumJerkPath: its closed form on floats
            x, xd, xdd = values(float(t))
        else:
            s = self.reference.sample(float(t))
            x, xd, xdd = (np.asarray(a, dtype=float).tolist() for a in s)
        if self.reference.space == "joint":
            return x, xd, xdd, xdd
        if self.reference.space == "tree":
            m = robot.motor_v_idx.tolist()
            return [x[i] for i in m], [xd[i] for i in m], [xdd[i] for i in m], \
                [xdd[i] for i in m]
        legs = self._legs
        if legs is None:
            one = reference_samples(robot, self.reference, np.array([t]))
            return one.q[0].tolist(), one.v[0].tolist(), one.a[0].tolist(), xdd
        near = self._near if self._near is not None else samples.q[0].tolist()
        q, v, a = five_bar_point(legs, self._signs, x, xd, xdd, near)
        self._near = q
        return q, v, a, xdd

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

    def tree_torque(self, t: float, q_tree: np.ndarray, v_tree: np.ndarray) -> np.ndarray:
        """Motor torques [N m] at t [s] from the tree state (q_tree [rad], v_tree [rad/s]).

        Called instead of :meth:`torque` when :attr:`reads_tree_state` is True.
        """
        raise NotImplementedError(
            f"controller {self.name!r} does not feed back the tree state "
            f"(reads_tree_state is False): call torque(t, q, v)")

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
        owner = next(k for k in type(self).__mro__  # torque's class
                     if issubclass(k, Controller) and "torque" in vars(k))
        if owner not in CONTROLLERS.values() or not self._law_is_own(owner):
            return None
        return self._law

    def _law_is_own(self, cls: type[Controller]) -> bool:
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
    law_kind = "pd"

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._evaluate(t, q, v)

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


class GravityCompensatedPDController(Controller):
    """PD plus gravity compensation: tau = Kp e + Kd e_dot + g(q)."""

    name = "pd+gravity"
    law_kind = "gravity-pd"

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._evaluate(t, q, v)


class FeedforwardPDController(Controller):
    r"""The tutorial's feedforward controller plus the same PD terms.

    .. math::

        \tau = H(q) a_{ff} + b(q, \dot q) + K_p e + K_d \dot e,\quad
        a_{ff} = J^{-1} (\ddot x_d - \dot J \dot q)

    with H, the bias b (Coriolis, centrifugal and gravity), J and J_dot from the
    Pinocchio model at the actual state, plus the joints' friction at the measured speeds
    (:meth:`Robot.friction_torque <pinfivebar.Robot.friction_torque>`) unless
    ``model="nominal"``. For a joint-space reference (and a serial robot) a_ff is the
    joint reference's acceleration. At a serial (type 1) singularity, where J cannot be
    inverted, :meth:`torque` raises :class:`~pinfivebar.exceptions.SingularityError` (a
    simulation then ends diverged).

    Args:
        reference: The path to follow.
        kp: Proportional gain, scalar or per joint [N m/rad].
        kd: Derivative gain, scalar or per joint [N m s/rad].
        model: ``"robot"`` (default): the robot's whole model, friction included;
            ``"nominal"``: its rigid-body model only (H, b).
        **kwargs: Other arguments of :class:`Controller` (``velocity_estimate``).
    """

    name = "feedforward"

    def __init__(self, reference: Reference, kp: float | np.ndarray,
                 kd: float | np.ndarray, *, model: str = "robot", **kwargs) -> None:
        super().__init__(reference, kp, kd, **kwargs)
        if model not in MODEL_CHOICES:
            raise InvalidInputError(
                f"model must be one of {list(MODEL_CHOICES)}, got {model!r}")
        self.model = model
        self._law_friction = model == "robot"

    def _law_kind(self, robot: Robot) -> str:
        return ("feedforward-task" if robot.is_closed and self.reference.space == "task"
                else "feedforward-joint")

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._evaluate(t, q, v)


class ComputedTorqueController(Controller):
    """Computed torque: tau = H(q) (a_d + Kd e_dot + Kp e) + b(q, q_dot).

    Here the gains shape the error dynamics: Kp in [1/s^2], Kd in [1/s].

    Args:
        reference: The path to follow.
        kp: Error stiffness, scalar or per joint [1/s^2].
        kd: Error damping, scalar or per joint [1/s].
        model: The model the law inverts. None or ``"robot"`` (default): the simulated
            robot's whole model, ``H a + b`` plus the joints' friction at the measured
            speeds (:meth:`Robot.friction_torque <pinfivebar.Robot.friction_torque>`);
            ``"nominal"``: its rigid-body model only, ``H a + b``; or any object with
            ``motor_torque(q, v, a)`` [N m] (motor angles [rad], speeds [rad/s],
            accelerations [rad/s^2]), such as an identified model
            (:class:`pinfivebar.identification.IdentifiedModel`) or another
            :class:`Robot`, evaluated at each tick.
        **kwargs: Other arguments of :class:`Controller` (``velocity_estimate``).
    """

    name = "computed-torque"
    law_kind = "computed-torque"

    def __init__(self, reference: Reference, kp: float | np.ndarray,
                 kd: float | np.ndarray, *, model: MotorModel | str | None = None,
                 **kwargs) -> None:
        super().__init__(reference, kp, kd, **kwargs)
        if model is None:
            model = "robot"
        if isinstance(model, str):
            if model not in MODEL_CHOICES:
                raise InvalidInputError(
                    f"model must be one of {list(MODEL_CHOICES)} or an object with a "
                    f"motor_torque(q, v, a) method, got {model!r}")
        elif not callable(getattr(model, "motor_torque", None)):
            raise InvalidInputError(
                f"model must be one of {list(MODEL_CHOICES)} or have a motor_torque(q, v, a) "
                f"method (an IdentifiedModel or a Robot), got {type(model).__name__}")
        self.model = model
        self._law_friction = model == "robot"
        if not isinstance(model, str):
            self.uses_model = False  # the simulated robot's terms are not needed

    @classmethod
    def from_tutorial_gains(cls, reference: Reference, K: float = 0.02, k: float = 100.0,
                            **kwargs) -> Controller:
        """Refused: the tutorial's K [N m/rad] and k [s] are PD gains, not computed torque's.

        Computed torque's kp [1/s^2] and kd [1/s] shape its error dynamics; reading K as
        kp would give a loop of natural frequency sqrt(K) rad/s (0.14 rad/s for K = 0.02).

        Raises:
            InvalidInputError: Always, with the gains to give instead.
        """
        raise InvalidInputError(
            f"{cls.__name__}.from_tutorial_gains(K={K!r}, k={k!r}): K [N m/rad] and k [s] are "
            f"the tutorial's PD gains; computed torque takes kp [1/s^2] and kd [1/s] of its "
            f"error dynamics: {cls.__name__}(reference, kp, kd), e.g. critically damped at "
            f"omega_n = 20 rad/s: kp = 400, kd = 40")

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # noqa: D102
        model = self.model
        if isinstance(model, str):
            return self._evaluate(t, q, v)
        qd, vd, ad = self.desired(t)
        a = ad + self.kd * (vd - self._speed(t, q, v)) + self.kp * (qd - q)
        return np.asarray(model.motor_torque(q, v, a), dtype=float)

    def _law_kind(self, robot: Robot) -> str | None:
        # A model of the user's: evaluated per tick.
        return self.law_kind if isinstance(self.model, str) else None


def _law_reference(kind: str, a: np.ndarray, xdd: np.ndarray) -> np.ndarray:
    """A law's reference (rows or one row) from the motor (a), endpoint (xdd) accelerations."""
    if kind == "feedforward-task":
        return xdd
    if kind == "pd":
        return a[:0]
    if kind == "gravity-pd":
        return np.zeros_like(a)
    return a


class _RobotTerms:
    """A robot's motor terms at motor angles q (the ``MotorTerms`` of ``law_torque``)."""

    __slots__ = ("q", "robot")

    def __init__(self, robot: Robot, q: np.ndarray) -> None:
        self.robot, self.q = robot, q

    def mass_matrix(self) -> np.ndarray:
        """H(q) [kg m^2]."""
        return self.robot.mass_matrix(self.q)

    def bias_forces(self, v: np.ndarray) -> np.ndarray:
        """b(q, v) [N m]."""
        return self.robot.bias_forces(self.q, v)

    def motor_dynamics(self, v: np.ndarray) -> tuple:
        """(H, b, J, J_dot) at (q, v)."""
        return self.robot.motor_dynamics(self.q, v)

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """The joints' friction at (q, v) [N m]."""
        return self.robot.friction_torque(self.q, v)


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
