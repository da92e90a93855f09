"""What a backend is: the motor-term and stepping operations, outcomes and their errors.

A backend holds one robot's Pinocchio tree and its loop closure (a :class:`Topology`)
and implements, at a *current configuration*:

- ``close(guess)``: solve the passive angles by Newton from a guess of the tree
  configuration (the closed-form assembly of :mod:`pinfivebar.model.legs`);
  ``set_configuration(q_full)`` takes a closed configuration as it is;
- ``configuration()``, ``null_space()``, ``mass_matrix()``, ``bias_forces(v)``,
  ``forward_dynamics(v, tau)``, ``inverse_dynamics(v, a)``, ``motor_dynamics(v)``;
- ``hold(...)`` and ``run_law(...)``: a fixed-step integrator (:data:`INTEGRATORS`) in
  tree coordinates on the loop's constrained dynamics, with a held torque or an affine
  state-feedback law, checking the closure drift and the speed at every step (see
  :data:`Status`); ``run_model_law(..., run)``: the same under a built-in model-based law
  (a :class:`~.laws.LawRun`, evaluated by :func:`~.laws.law_torque`).

:mod:`pinfivebar.backends.python` is the reference; :mod:`pinfivebar.backends.compiled`
runs the same steps in C++. A serial tree is the same code with no passive joints.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..exceptions import ClosureError, InvalidInputError, RobotFileError, SingularityError
from ..model.loop import LoopModel

__all__ = ["ENGINE_STATUSES", "INTEGRATORS", "LAWS", "Backend", "LawRun", "ModelLaw",
           "MotorTerms", "Status", "Topology", "closure_failure", "mass_matrix_error",
           "type2_singularity"]

#: The fixed-step integrators, by name, with the code the backends take. Each steps
#: y = (q, v) from the constrained acceleration a(q, v) of the step's start (RK4: of its
#: four stages): "rk4" classical fourth order; "euler" explicit, q += h v, v += h a (both
#: from the start); "semi-implicit-euler" v += h a, then q += h v with the new speed
#: (symplectic Euler: bounded energy error on a free swing).
INTEGRATORS = {"rk4": 0, "euler": 1, "semi-implicit-euler": 2}

#: Model-based control laws a backend evaluates at each control tick in one call
#: (``run_model_law``), by name, with their codes. In motor coordinates, with H, b, J,
#: J_dot the motor terms at the tick's state, ``pd = pd_off[i] - kp q - kd v`` and
#: ``ref[i]`` one row of a reference array:
#: "gravity-pd" ``pd + b(q, 0)``; "feedforward-task" ``H J^-1 (ref[i] - J_dot v) + b + pd``
#: (ref: endpoint accelerations [m/s^2]); "feedforward-joint" ``H ref[i] + b + pd`` (ref:
#: motor accelerations); "computed-torque" ``H (ref[i] + pd) + b`` (ref: motor
#: accelerations); "pd" ``pd`` (no model term; ref unused, may be empty). Evaluated by
#: :func:`~.laws.law_torque` (and the engine's ``Engine::model_law``). The engine exports
#: the same table (``_engine.LAWS``; a test checks it).
LAWS = {"gravity-pd": 1, "feedforward-task": 2, "feedforward-joint": 3, "computed-torque": 4,
        "pd": 5}


class Status(enum.IntEnum):
    """Why a simulation stopped (OK: it ran to the end).

    The values of :data:`ENGINE_STATUSES` are the compiled engine's codes (it exports
    them, ``_engine.STATUS``; a test checks them); the others are found after a run.
    """

    OK = 0
    SPEED = 1
    NON_FINITE = 2
    PROJECTION = 3
    CONTROLLER = 4
    TRACKING = 6  # (5 was a fold through a type 2 singularity: now a recorded crossing)

    def reason(self, **values: object) -> str:
        """The sentence that explains this outcome, with its numbers filled in."""
        return _REASONS[self].format(**values)


#: The outcomes a backend's stepper reports (the engine's codes); the rest are Python's.
ENGINE_STATUSES = (Status.OK, Status.SPEED, Status.NON_FINITE, Status.PROJECTION,
                   Status.CONTROLLER)

#: One table of reasons, filled with the run's numbers by :meth:`Status.reason`.
_REASONS = {
    Status.OK: "",
    Status.SPEED: "the joint speed |v| exceeded {max_speed:.6g} rad/s",
    Status.NON_FINITE: "the state became non-finite",
    Status.PROJECTION: "the loop could not be closed: projection onto the loop did not "
                       "converge",
    Status.CONTROLLER: "the controller failed: {error}",
    Status.TRACKING: "the motor tracking error exceeded {max_error:.6g} rad",
}


@dataclass(frozen=True)
class Topology:
    """Where the motors, the passive joints and the loop closure sit in the tree.

    Attributes:
        motor_idx: Velocity indices of the motors, in motor-coordinate order.
        passive_idx: Velocity indices of the passive joints, in leg order (empty for a
            serial tree).
        frame_ids: The two closure frames (None for a serial tree).
        endpoint_id: The frame whose position is the endpoint.
        det_tolerance: |det J_p| below which the loop is at a type 2 singularity [m^2]
            (the robot's ``settings.singular_tolerance`` times the distal lengths; for a
            general loop: the dimensionless ratio of J_p's extreme singular values).
        loop: The general single loop (:mod:`pinfivebar.model.loop`), or None for a
            planar five-bar (the closed-form special case) or a serial tree.
    """

    motor_idx: tuple[int, ...]
    passive_idx: tuple[int, ...]
    frame_ids: tuple[int, int] | None
    endpoint_id: int
    det_tolerance: float
    loop: LoopModel | None = None

    @property
    def closed(self) -> bool:
        """True if the tree has a loop closure."""
        return self.frame_ids is not None

    @property
    def free_idx(self) -> tuple[int, ...]:
        """Velocity indices of a general loop's free joints (its unactuated free spins).

        Passive joints (they are in ``passive_idx`` too) that complete the motors into
        coordinates of the loop (:attr:`~pinfivebar.model.loop.LoopModel.free_idx`);
        empty for a five-bar, a serial tree and a loop whose motors are coordinates.
        """
        return () if self.loop is None else self.loop.free_idx


def _float_array(value: object, ndim: int, name: str) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``ndim`` dimensions (no copy if it is)."""
    try:
        array = np.ascontiguousarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {value!r}") from exc
    if array.ndim != ndim:
        raise InvalidInputError(f"{name} must be {ndim}-D, got shape {array.shape}")
    return array


@dataclass(frozen=True)
class ModelLaw:
    """A model-based law as data, on a time grid (see :mod:`~.laws`).

    Attributes:
        kind: One of :data:`LAWS` (``"pd"``, ``"gravity-pd"``,
            ``"feedforward-task"``, ``"feedforward-joint"``, ``"computed-torque"``).
        pd_offset: ``kp q_d + kd v_d`` on the grid [N m], shape (N, n).
        reference: The law's reference on the grid: (N, 2) endpoint accelerations
            [m/s^2] for ``"feedforward-task"``, (N, n) motor accelerations [rad/s^2]
            otherwise (zeros for ``"gravity-pd"``; shape (0, n) for ``"pd"``, unused).
        kp: Proportional gains, shape (n,).
        kd: Derivative gains, shape (n,).
        jacobian_tolerance: |det J| [m^2] below which a task-space feedforward is at a
            type 1 singularity (0: only an exactly singular J).
        friction: A feedforward or computed-torque law adds the joints' friction at the
            measured speeds, ``S^T (b_f * S v + c_f * sign(S v))`` (viscous ``b_f`` =
            ``model.damping``, Coulomb ``c_f`` = ``model.friction``; 0 at rest), as
            :meth:`~pinfivebar.Robot.friction_torque` does.
        code: The kind's code in :data:`~.protocol.LAWS` (set from ``kind``).

    Raises:
        InvalidInputError: On an unknown kind (the valid ones listed), non-numeric arrays
            or a negative or non-finite tolerance.
    """

    kind: str
    pd_offset: np.ndarray
    reference: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    jacobian_tolerance: float = 0.0
    friction: bool = False
    code: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in LAWS:
            raise InvalidInputError(
                f"unknown law kind {self.kind!r}; valid: {', '.join(map(repr, LAWS))}")
        for name, ndim in (("pd_offset", 2), ("reference", 2), ("kp", 1), ("kd", 1)):
            object.__setattr__(self, name, _float_array(getattr(self, name), ndim, name))
        tolerance = self.jacobian_tolerance
        if not (isinstance(tolerance, (int, float)) and 0.0 <= tolerance < math.inf):
            raise InvalidInputError(
                f"jacobian_tolerance must be finite and >= 0 [m^2], got {tolerance!r}")
        object.__setattr__(self, "jacobian_tolerance", float(tolerance))
        if not isinstance(self.friction, (bool, np.bool_)):
            raise InvalidInputError(f"friction must be True or False, got {self.friction!r}")
        object.__setattr__(self, "friction", bool(self.friction))
        object.__setattr__(self, "code", LAWS[self.kind])


@dataclass(frozen=True)
class LawRun:
    """One run of a model-based law: what :meth:`Backend.run_model_law` takes.

    Attributes:
        law: The law and its data on the run's grid.
        lim: Bound of each tree joint's torque [N m], shape (nv,), tree order (inf: none).
        every: Steps per control period (the law is sampled every ``every`` steps and its
            torque held in between).
        h: Integration step [s].
        max_speed2: Bound on the squared joint speed norm |v_tree|^2 [rad^2/s^2].
        integrator: One of :data:`INTEGRATORS`.
        delay: Control periods between sampling the state and applying its torque
            (zero torque until the first delayed command arrives).
        method: The integrator's code (set from ``integrator``).

    Raises:
        InvalidInputError: On a value the engine would refuse (the messages are the
            engine's).
    """

    law: ModelLaw
    lim: np.ndarray
    every: int
    h: float
    max_speed2: float
    integrator: str = "rk4"
    delay: int = 0
    method: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.law, ModelLaw):
            raise InvalidInputError(f"law must be a ModelLaw, got {type(self.law).__name__}")
        if not isinstance(self.integrator, str) or self.integrator not in INTEGRATORS:
            raise InvalidInputError(f"unknown integrator {self.integrator!r}; valid: "
                                    f"{', '.join(map(repr, INTEGRATORS))}")
        lim = _float_array(self.lim, 1, "lim")
        if not np.all(lim >= 0.0):
            raise InvalidInputError("lim must be >= 0 (inf: no limit)")
        if not (self.h > 0.0 and math.isfinite(self.h)):
            raise InvalidInputError("h must be positive and finite")
        if not self.max_speed2 > 0.0:
            raise InvalidInputError("max_speed2 must be positive")
        for name in ("every", "delay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise InvalidInputError(f"{name} must be an integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.every < 1:
            raise InvalidInputError("every must be >= 1")
        if self.delay < 0:
            raise InvalidInputError("delay must be >= 0")
        object.__setattr__(self, "lim", lim)
        object.__setattr__(self, "h", float(self.h))
        object.__setattr__(self, "max_speed2", float(self.max_speed2))
        object.__setattr__(self, "method", INTEGRATORS[self.integrator])


class MotorTerms(Protocol):
    """The motor terms at one state: a backend at its current configuration."""

    def mass_matrix(self) -> np.ndarray:
        """The mass matrix in motor coordinates H = S^T M S.

        Returns:
            H at the current configuration, shape (n, n) [kg m^2].
        """
        ...

    def bias_forces(self, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques in motor coordinates.

        Args:
            v: Motor speeds [rad/s], shape (n,).

        Returns:
            The bias b(q, v) with tau = H a + b, shape (n,) [N m].
        """
        ...

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """The joints' friction in motor coordinates at a sliding state.

        Args:
            v: Motor speeds [rad/s], shape (n,).

        Returns:
            ``S^T (b_f * S v + c_f * sign(S v))`` [N m], shape (n,) (``model.damping``,
            ``model.friction``).
        """
        ...

    def motor_dynamics(self, v: np.ndarray) -> tuple:
        """Every motor term at once: (H, bias, J, J_dot).

        Args:
            v: Motor speeds [rad/s], shape (n,).

        Returns:
            H [kg m^2], the bias [N m], the endpoint Jacobian J [m/rad] and its time
            derivative J_dot [m/(rad s)] (both None for a serial tree).
        """
        ...


class Backend(MotorTerms, Protocol):
    """The operations both backends implement (see the module docstring).

    Attributes:
        name: The registry's name of the backend (``"python"``, ``"compiled"``).
        key: The motor angles [rad] of the current configuration (None: none, or stale).
    """

    name: str
    key: tuple[float, ...] | None

    def close(self, guess: np.ndarray) -> None:
        """Close the loop by Newton on the passive angles and make it current.

        Args:
            guess: A tree configuration [rad], shape (nq,); its motor angles are kept.

        Raises:
            SingularityError: If the passive block J_p is singular on the way (type 2).
            ClosureError: If the iterations do not converge.
        """
        ...

    def set_configuration(self, q_full: np.ndarray) -> None:
        """Make a closed tree configuration current, as it is.

        Args:
            q_full: Tree configuration [rad], shape (nq,).
        """
        ...

    def set_velocity(self, v_tree: np.ndarray) -> None:
        """Take the speeds of a loop's free joints (its unactuated spins) from the tree's.

        The motor terms at motor speeds v then use the tree speed ``S v + S_f v_f``
        (:mod:`~.general`); a robot without free joints ignores the call.

        Args:
            v_tree: Tree speeds [rad/s], shape (nv,).
        """
        ...

    def configuration(self) -> np.ndarray:
        """The current tree configuration.

        Returns:
            A copy of it [rad], shape (nq,).
        """
        ...

    def null_space(self) -> np.ndarray:
        """The map S = d q_tree / d q_motor of the closure's null space.

        Returns:
            S at the current configuration, shape (nv, n) [-].
        """
        ...

    def forward_dynamics(self, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The motor accelerations under motor torques.

        Args:
            v: Motor speeds [rad/s], shape (n,).
            tau: Motor torques [N m], shape (n,).

        Returns:
            a = H^-1 (tau - b), shape (n,) [rad/s^2].
        """
        ...

    def inverse_dynamics(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The motor torques that give motor accelerations.

        Args:
            v: Motor speeds [rad/s], shape (n,).
            a: Motor accelerations [rad/s^2], shape (n,).

        Returns:
            tau = H a + b, shape (n,) [N m].
        """
        ...

    def path_terms(self, guess: np.ndarray, q: np.ndarray, dq: np.ndarray,
                   ddq: np.ndarray) -> tuple:
        """The motor-space inverse dynamics along a path q(s), in toppra's form.

        Along the path, tau = a(s) s_ddot + b(s) s_dot^2 + c(s), with a = H q',
        b = H q'' + C(q, q') q' and c = g(q) (friction left out). Each row's loop is
        closed from the previous row's configuration (the first from ``guess``); the last
        row's stays current.

        Args:
            guess: Tree configuration [rad], shape (nq,), near the path's first row (its
                assembly mode is kept).
            q: Motor angles q(s) [rad], shape (N, n).
            dq: Their derivatives q'(s) [rad per unit of s], shape (N, n).
            ddq: Second derivatives q''(s) [rad per unit of s squared], shape (N, n).

        Returns:
            (q_tree (N, nq) [rad], a (N, n), b (N, n), c (N, n) [N m per unit],
            S (N, nv, n) [-]).

        Raises:
            SingularityError: If the path meets a type 2 singularity.
            ClosureError: If a row's loop does not close.
        """
        ...

    def hold(self, states: np.ndarray, tips: np.ndarray, start: int, n_steps: int,
             tau: np.ndarray, h: float, max_speed2: float, method: int = 0
             ) -> tuple[Status, int]:
        """Integrate ``n_steps`` steps from ``states[start]`` with tree torques held.

        Args:
            states: Tree states (q, v, a) per sample, written in place [rad, rad/s, rad/s^2].
            tips: Closure-frame positions per sample, written in place [m].
            start: Index of the first sample.
            n_steps: Number of steps.
            tau: Tree torques held over the steps [N m], shape (nv,).
            h: Step [s].
            max_speed2: Largest |v|^2 allowed [rad^2/s^2].
            method: Integrator code (:data:`INTEGRATORS`).

        Returns:
            The outcome and the number of valid samples from ``start``.
        """
        ...

    def run_law(self, states: np.ndarray, tips: np.ndarray, start: int, stop: int,
                offsets: np.ndarray, gain: np.ndarray, lim: np.ndarray, every: int, h: float,
                max_speed2: float, method: int = 0) -> tuple[Status, int]:
        """Integrate steps start..stop-1 under an affine law of the tree state.

        Args:
            states: Tree states per sample, written in place [rad, rad/s, rad/s^2].
            tips: Closure-frame positions per sample, written in place [m].
            start: First sample.
            stop: Last sample, excluded.
            offsets: Tree-torque offsets per sample [N m], shape (N, nv).
            gain: State-feedback gain on y = (q, v) [N m/rad, N m s/rad].
            lim: Torque limits of the tree joints [N m], shape (nv,).
            every: Steps per control tick (the law is sampled and held).
            h: Step [s].
            max_speed2: Largest |v|^2 allowed [rad^2/s^2].
            method: Integrator code (:data:`INTEGRATORS`).

        Returns:
            The outcome and the number of valid samples.
        """
        ...

    def run_model_law(self, states: np.ndarray, tips: np.ndarray,
                      commands: np.ndarray, start: int, stop: int, run: LawRun
                      ) -> tuple[Status, int]:
        """Integrate steps start..stop-1 under a model-based law.

        Args:
            states: Tree states per sample, written in place [rad, rad/s, rad/s^2].
            tips: Closure-frame positions per sample, written in place [m].
            commands: Each tick's commanded motor torques, written in place [N m].
            start: First sample.
            stop: Last sample, excluded.
            run: The law and its run settings (:class:`LawRun`).

        Returns:
            The outcome and the number of valid samples.
        """
        ...


def type2_singularity(q: np.ndarray, det: float) -> SingularityError:
    """The error for a singular passive closure Jacobian (``det`` [m^2]) at motor angles q."""
    q = np.asarray(q, dtype=float)
    return SingularityError(
        f"parallel (type 2) singularity at q = {q.tolist()} rad: det J_p = {det:.3e} m^2 "
        "(the distal links are aligned and the loop gains an uncontrolled motion)",
        q=q, kind="type 2", measure=float(det))


def closure_failure(q: np.ndarray, residual: float) -> ClosureError:
    """The error for a closure solve that did not converge (``residual`` [m])."""
    q = np.asarray(q, dtype=float)
    return ClosureError(
        f"Newton iterations on the closure did not converge at q = {q.tolist()} rad "
        f"(residual {residual:.3g} m)", q=q, residual=float(residual))


def mass_matrix_error(q: np.ndarray) -> RobotFileError:
    """The error for a motor-space mass matrix that is not positive definite at q."""
    q = np.asarray(q, dtype=float)
    return RobotFileError(
        f"the mass matrix at q = {q.tolist()} rad is not positive definite: the robot's "
        "inertial parameters are not physical (valid: every body a joint moves has a mass "
        "> 0 and a positive definite rotational inertia)")
