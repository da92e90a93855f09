"""Closed-loop simulation: ``simulate(urdf, controller)``.

The plant is integrated in the robot's *tree* coordinates with a classical fixed-step
RK4. For a closed robot each stage calls Pinocchio's ``constraintDynamics`` (the loop
closure as a bilateral point constraint, solved by the proximal method), so the closed
loop is exact at the acceleration level; the closure residual is watched during the run
and the passive joints are projected back onto the loop (Newton on the closure
Jacobian) if it ever exceeds :data:`PROJECTION_THRESHOLD`. A serial robot goes through
the same call with no constraint (plain tree dynamics, equal to ``aba``).

The controller runs as a sampled loop with zero-order hold: it is called every
``control_period`` (a multiple of ``dt``; by default every step) and its torque, clipped
to the URDF's effort limits, is held until the next call.

The loop runs in the compiled engine (:mod:`pinfivebar._compiled`) when the robot has
one -- the whole run in one call for a PD law, one call per control period otherwise --
and in Python (:func:`_integrate_python`) when not; both take the same steps.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from . import _compiled
from ._io import atomic_write
from ._validation import as_positive_float, as_vector
from .controllers import Controller
from .exceptions import ClosureError, InvalidInputError, PinFiveBarError, RobotFileError
from .loading import load_robot
from .modes import check_assembly_mode
from .robot import Robot

__all__ = ["SimulationResult", "TrackingError", "simulate"]

#: Closure residual [m] above which the simulator projects back onto the loop.
PROJECTION_THRESHOLD = 1e-12
#: Steps between two checks of the closure residual.
_CLOSURE_CHECK_EVERY = 50
#: Steps between two checks of the speed bound (a failing check looks back over them).
_DIVERGENCE_CHECK_EVERY = 10


class TrackingError(NamedTuple):
    """Endpoint tracking error of a run.

    Attributes:
        rms: Root mean square of |x - x_desired| over the run [m].
        max: Maximum of |x - x_desired| [m].
    """

    rms: float
    max: float


@dataclass(frozen=True)
class SimulationResult:
    """Arrays of a simulated run, sampled every ``dt`` (N samples).

    Attributes:
        t: Times [s], shape (N,).
        q: Motor angles [rad], shape (N, n).
        v: Motor speeds [rad/s], shape (N, n).
        tau: Applied (held, saturated) motor torques [N m], shape (N, n); ``tau[i]`` acts
            on [t_i, t_{i+1}).
        tau_commanded: Controller torques in effect before saturation [N m] (delayed by
            ``control_delay`` periods when there is one).
        saturated: True where the effort limit clipped the torque, shape (N, n).
        x: Endpoint [m], shape (N, 2) (NaN for a serial robot).
        q_desired: Reference motor angles [rad], shape (N, n).
        v_desired: Reference motor speeds [rad/s], shape (N, n).
        x_desired: Reference endpoint [m], shape (N, 2).
        q_full: Tree configurations [rad], shape (N, nq).
        closure_residual: Distance between the closure frames [m], shape (N,).
        status: ``"ok"`` or ``"diverged"``.
        diverged_at: Time the run diverged [s] (NaN if it did not).
        reason: Why it diverged ("" if it did not).
        controller: Name of the controller.
        dt: Integration step [s].
        control_period: Controller period [s].
        robot_source: File the robot was loaded from ("" if none).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_commanded: np.ndarray
    saturated: np.ndarray
    x: np.ndarray
    q_desired: np.ndarray
    v_desired: np.ndarray
    x_desired: np.ndarray
    q_full: np.ndarray
    closure_residual: np.ndarray
    status: str
    diverged_at: float
    reason: str
    controller: str
    dt: float
    control_period: float
    robot_source: str

    @property
    def ok(self) -> bool:
        """True if the run did not diverge."""
        return self.status == "ok"

    def tracking_error(self) -> TrackingError:
        """RMS and maximum endpoint tracking error [m] (joint error for serial robots)."""
        if np.all(np.isnan(self.x_desired)):
            err = np.linalg.norm(self.q - self.q_desired, axis=1)
        else:
            err = np.linalg.norm(self.x - self.x_desired, axis=1)
        return TrackingError(float(np.sqrt(np.mean(err**2))), float(np.max(err)))

    def summary(self) -> dict:
        """Plain-number summary: status, errors [m], closure residual [m], saturation."""
        err = self.tracking_error()
        return {
            "controller": self.controller,
            "status": self.status,
            "diverged_at_s": None if math.isnan(self.diverged_at) else self.diverged_at,
            "reason": self.reason,
            "rms_endpoint_error_m": err.rms,
            "max_endpoint_error_m": err.max,
            "max_closure_residual_m": float(np.max(self.closure_residual)),
            "saturated_fraction": float(np.mean(np.any(self.saturated, axis=1))),
            "duration_s": float(self.t[-1] - self.t[0]),
            "dt_s": self.dt,
            "control_period_s": self.control_period,
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Save to a compressed ``.npz`` file, written atomically.

        Args:
            path: Destination, used as given (no ``.npz`` is appended).
        """
        arrays = {f.name: getattr(self, f.name) for f in fields(self)}

        def _write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)

        return atomic_write(path, _write)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Load a result saved by :meth:`save`.

        Raises:
            RobotFileError: If the file is missing or not a saved result.
        """
        path = Path(path)
        if not path.is_file():
            raise RobotFileError(f"result file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as npz:
                values = {}
                for f in fields(cls):
                    value = npz[f.name]
                    if f.type in ("str",):
                        value = str(value)
                    elif f.type in ("float",):
                        value = float(value)
                    values[f.name] = value
        except (KeyError, ValueError, OSError) as exc:
            raise RobotFileError(f"{path} is not a saved pinfivebar SimulationResult: {exc}") from exc
        return cls(**values)


def _projected_state(robot: Robot, q: np.ndarray, v: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Project a drifting tree state back onto the loop (positions, then velocities).

    Newton steps on the passive columns of the closure Jacobian start from the current
    passive angles, so the state stays on its own branch of the loop (a re-solve from
    the motor angles alone could jump to the robot's nominal assembly mode).
    """
    m_idx, p_idx = robot.motor_v_idx, robot.passive_v_idx
    q = q.copy()
    for _ in range(10):
        residual, jc, _ = robot._closure_terms(q)
        jp = jc[:, p_idx]
        if float(np.linalg.norm(residual)) <= 1e-14:
            break
        q[p_idx] -= np.linalg.solve(jp, residual[:2])
    else:
        raise ClosureError(f"projection onto the loop did not converge (residual "
                           f"{float(np.linalg.norm(residual)):.3g} m)", q=q[m_idx],
                           residual=float(np.linalg.norm(residual)))
    v = v.copy()
    v[p_idx] = -np.linalg.solve(jp, jc[:, m_idx] @ v[m_idx])
    robot._cache_q = None
    return q, v


def _motor_index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice equivalent to an index array when it is an arithmetic progression."""
    if len(idx) == 1:
        return slice(int(idx[0]), int(idx[0]) + 1)
    step = int(idx[1] - idx[0])
    if step > 0 and np.all(np.diff(idx) == step):
        return slice(int(idx[0]), int(idx[-1]) + 1, step)
    return idx


def simulate(
    urdf: str | os.PathLike | Robot,
    controller: Controller,
    *,
    duration: float | None = None,
    dt: float = 1e-3,
    control_period: float | None = None,
    control_delay: int = 0,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    saturate: bool = True,
    max_speed: float | None = None,
    max_error: float = 0.5 * math.pi,
) -> SimulationResult:
    """Simulate a robot under a controller.

    Args:
        urdf: URDF path (with its sidecar beside it) or a loaded :class:`Robot`.
        controller: The controller; it is bound to the robot here.
        duration: Length of the run [s]; default: until the reference ends.
        dt: Integration step [s].
        control_period: Controller period [s], a positive multiple of dt; default dt.
        control_delay: Control periods between sampling the state and applying the
            torque computed from it (0: applied at once; 1: a digital controller that
            outputs its command at the next tick). Before the first delayed command
            arrives the motors give zero torque.
        q0: Initial motor angles [rad]; default: the reference's first point.
        v0: Initial motor speeds [rad/s]; default: the reference's first speed (at rest
            for a minimum-jerk reference).
        saturate: Clip torques to the URDF effort limits (a limit of 0 means none).
        max_speed: Motor speed [rad/s] beyond which the run counts as diverged; default
            10 times the URDF velocity limit (1000 rad/s if it has none).
        max_error: Motor tracking error [rad] beyond which the run counts as diverged.

    Returns:
        The :class:`SimulationResult`; an unstable run stops early with status
        ``"diverged"`` and finite arrays up to that time.

    Raises:
        InvalidInputError: On bad dt, duration, control period, shapes or values.
        WorkspaceError: If the reference leaves the workspace (before simulating).
        SingularityError: If the reference passes near a singularity (before simulating).
    """
    robot = urdf if isinstance(urdf, Robot) else load_robot(urdf)
    if not isinstance(controller, Controller):
        raise InvalidInputError(
            f"controller must be a pinfivebar Controller (PDController, FeedforwardPDController, "
            f"ComputedTorqueController, ...), got {type(controller).__name__}")
    dt = as_positive_float(dt, "dt [s]")
    t0 = float(controller.reference.start_time)
    if duration is None:
        duration = controller.reference.end_time - t0
    duration = as_positive_float(duration, "duration [s]")
    if dt > duration:
        raise InvalidInputError(f"dt = {dt} s is longer than the run ({duration} s)")
    n_steps = int(math.ceil(duration / dt - 1e-9))
    period = dt if control_period is None else as_positive_float(control_period,
                                                                  "control_period [s]")
    ratio = period / dt
    every = int(round(ratio))
    if every < 1 or abs(ratio - every) > 1e-9 * max(1.0, ratio):
        raise InvalidInputError(
            f"control_period = {period} s must be a positive multiple of dt = {dt} s "
            f"(ratio {ratio:.6g})")
    max_error = as_positive_float(max_error, "max_error [rad]")
    if isinstance(control_delay, bool) or not isinstance(control_delay, (int, np.integer)) \
            or control_delay < 0:
        raise InvalidInputError(
            f"control_delay must be a whole number of control periods >= 0, got {control_delay!r}")
    delay = int(control_delay)
    try:
        times = t0 + dt * np.arange(n_steps + 1)
    except (ValueError, MemoryError) as exc:
        raise InvalidInputError(
            f"duration = {duration} s at dt = {dt} s needs {n_steps} steps, too many to "
            f"store") from exc
    controller.bind(robot, times)
    controller.reset()
    ref = controller.samples
    n = robot.n_motors
    q0 = ref.q[0] if q0 is None else as_vector(q0, n, "q0")
    v0 = ref.v[0] if v0 is None else as_vector(v0, n, "v0")
    if max_speed is None:
        vlim = robot.velocity_limit
        max_speed = 10.0 * float(np.max(vlim)) if np.all(vlim > 0) else 1000.0
    max_speed = as_positive_float(max_speed, "max_speed [rad/s]")
    q_full = robot.full_configuration(q0)
    v_full = robot.null_space(q0) @ v0

    lim = np.where(robot.effort_limit > 0.0, robot.effort_limit, np.inf)
    q_all, tips, tau_cmd, reason, stop = _integrate(robot, controller, q_full, v_full, times,
                                                    every, lim if saturate else None,
                                                    max_speed, delay)
    return _assemble(robot, controller, times, q_all, tips, tau_cmd,
                     lim if saturate else None, reason, stop, dt, period, max_error, delay)


def _integrate(robot: Robot, controller: Controller, q: np.ndarray, v: np.ndarray,
               times: np.ndarray, every: int, lim: np.ndarray | None, max_speed: float,
               delay: int = 0) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, str, int]:
    """The hot loop, compiled when the robot has a compiled engine, else in Python.

    Both run the same steps (:func:`_integrate_python` documents them) and give the same
    numbers to round-off.
    """
    if robot._engine is not None:
        return _integrate_compiled(robot, controller, q, v, times, every, lim, max_speed,
                                   delay)
    return _integrate_python(robot, controller, q, v, times, every, lim, max_speed, delay)


def _held_command(torque, t: float, q: np.ndarray, v: np.ndarray, log: list[np.ndarray],
                  delay: int, zero: np.ndarray) -> np.ndarray:
    """Call the controller at a control instant, log its command, return the one to apply.

    With a delay of ``delay`` periods the command applied is the one computed ``delay``
    instants earlier (zero torque before the first one arrives).
    """
    log.append(torque(t, q, v))
    if delay:
        k = len(log) - 1 - delay
        return log[k] if k >= 0 else zero
    return log[-1]


def _tree_law(robot: Robot, controller: Controller, delay: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """A controller's affine law on the tree torques, if it has one and can use it here.

    Returns ``(offsets, gain, offsets_tree, gain_tree)`` with the motor-level law
    ``tau_i = offsets[i] - gain (q_tree, v_tree)[motor entries]`` and the same law on all
    tree torques, ``tau_tree_i = offsets_tree[i] - gain_tree y_i``; None if the controller
    has no affine law or a delay asks for its commands to be stored first.
    """
    affine = controller.affine_law()
    if affine is None or delay != 0 or not isinstance(_motor_index(robot.motor_v_idx), slice):
        return None
    model = robot.model
    nq = model.nq
    iq = np.asarray(robot.motor_v_idx)
    iqv = np.concatenate([iq, nq + iq])
    offsets, gain = affine
    gain_tree = np.zeros((model.nv, 2 * nq))
    gain_tree[np.ix_(iq, iqv)] = gain
    offsets_tree = np.zeros((len(offsets), model.nv))
    offsets_tree[:, iq] = offsets
    return offsets, gain, offsets_tree, gain_tree


def _integrate_compiled(robot: Robot, controller: Controller, q: np.ndarray, v: np.ndarray,
                        times: np.ndarray, every: int, lim: np.ndarray | None,
                        max_speed: float, delay: int = 0
                        ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, str, int]:
    """:func:`_integrate_python`'s loop in the compiled engine (same returns).

    An affine law runs entirely in C++ (one call for the run); any other controller is
    called from Python at each control instant and the engine integrates the steps
    until the next one (one call per control period).
    """
    engine = robot._engine
    model = robot.model
    closed = robot.is_closed
    nq = model.nq
    n_steps = len(times) - 1
    states = np.empty((n_steps + 1, 2 * nq))
    tips = np.empty((n_steps + 1, 2, 3)) if closed else None
    tips_rows = tips.reshape(n_steps + 1, 6) if closed else np.empty((0, 6))
    tau_cmd = np.zeros((n_steps + 1, robot.n_motors))
    states[0, :nq] = q
    states[0, nq:] = v
    h = float(times[1] - times[0]) if n_steps else 0.0
    max2 = max_speed * max_speed
    law = _tree_law(robot, controller, delay)
    iq = np.asarray(robot.motor_v_idx)
    iqv = np.concatenate([iq, nq + iq])

    def done(reason: str, stop: int):
        if law is not None:  # the affine law at every control instant reached
            offsets, gain = law[0], law[1]
            ticks = np.arange(0, stop, every)
            tau_cmd[ticks] = offsets[ticks] - states[ticks][:, iqv] @ gain.T
        elif tau_log:
            tau_cmd[: len(tau_log) * every : every] = tau_log
        return states, tips, tau_cmd, reason, stop

    def failed(status: int, index: int) -> tuple:
        if status == _compiled.SPEED:
            return done(f"motor speed exceeded {max_speed:.6g} rad/s", max(index, 1))
        if status == _compiled.NON_FINITE:
            return done("the state became non-finite", max(index, 1))
        # A failed projection leaves sample `index` invalid; keep at least the start.
        if index == 0 and closed:
            _place_tips(robot, states[0, :nq], tips[0])
        return done("the loop could not be closed: projection onto the loop did not "
                    "converge", max(index, 1))

    tau_log: list[np.ndarray] = []
    if law is not None:
        lim_tree = np.full(model.nv, np.inf)
        if lim is not None:
            lim_tree[iq] = lim
        status, index = engine.run_affine(states, tips_rows, 0, n_steps, law[2], law[3],
                                          lim_tree, every, h, max2, PROJECTION_THRESHOLD)
        if status != _compiled.OK:
            return failed(status, index)
    else:
        midx = _motor_index(robot.motor_v_idx)
        uses_model = closed and getattr(controller, "uses_model", True)
        torque = controller.torque
        t_list = times.tolist()
        tau_full = np.zeros(model.nv)
        zero_tau = np.zeros(robot.n_motors)
        lo = None if lim is None else -lim
        for i in range(0, n_steps, every):
            y = states[i]
            qm = y[iq]
            vm = y[nq + iq]
            if uses_model:
                robot._remember(qm, y[:nq].copy())
            try:
                tau = _held_command(torque, t_list[i], qm, vm, tau_log, delay, zero_tau)
            except PinFiveBarError as exc:  # e.g. the state reached a singularity
                if closed:
                    _place_tips(robot, y[:nq], tips[i])
                return done(f"the controller failed: {exc}", i + 1)
            if lim is not None:
                tau = np.minimum(np.maximum(tau, lo), lim)
            tau_full[midx] = tau
            status, index = engine.advance(states, tips_rows, i, min(every, n_steps - i),
                                           tau_full, h, max2, PROJECTION_THRESHOLD)
            if status != _compiled.OK:
                return failed(status, index)
    if closed:  # the last sample has no step of its own
        _place_tips(robot, states[n_steps, :nq], tips[n_steps])
    out = done("", n_steps + 1)
    tau_cmd[n_steps] = tau_cmd[n_steps - 1] if n_steps else 0.0
    return out


def _integrate_python(robot: Robot, controller: Controller, q: np.ndarray, v: np.ndarray,
                      times: np.ndarray, every: int, lim: np.ndarray | None,
                      max_speed: float, delay: int = 0
                      ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, str, int]:
    """The hot loop in Python: fixed-step RK4 in tree coordinates with a zero-order hold.

    The stages live in one preallocated buffer whose row ``j`` is ``(q_j, v_j, a_j)``, so
    the stage state ``y_j = (q_j, v_j)`` and its derivative ``k_j = (v_j, a_j)`` are two
    overlapping views of it: each RK4 stage is one dynamics call plus two in-place NumPy
    operations on the stacked state, with the same floating-point operations, in the same
    order, as ``q + h v`` and ``v + h a`` written separately. The first stage's
    ``constraintDynamics`` call also places the two closure frames at the sample's
    configuration; they are recorded for :func:`_endpoints` (the same numbers as
    ``forwardKinematics`` + ``updateFramePlacement``, which :func:`_place_tips` uses for
    the samples no step starts from, without a second pass over the run).

    Returns:
        Tree states (N, nq + nv), closure-frame positions (N, 2, 3) [m] (None for a
        serial robot), commanded torques (N, n), the divergence reason ("" if none) and
        the number of valid samples.
    """
    model = robot.model
    closed = robot.is_closed
    nq = model.nq
    # One dynamics call for both kinds of robot: constraintDynamics with the loop closure
    # (mu = 1e-12: two proximal iterations reach the exact constrained acceleration, to
    # ~1e-15, where mu = 1e-9 needs three), or with no constraint at all for a tree.
    prox = pin.ProximalSettings(1e-14, 1e-14, 1e-12, 20)
    if closed:
        data = robot._constraint_data
        cms, cds = robot._constraint_models, robot._constraint_datas
        cdata = cds[0]
        # Live views of the closure frames' positions, refreshed by every dynamics call.
        tip_a = cdata.oMc1.translation
        tip_b = cdata.oMc2.translation
    else:
        data = model.createData()
        cms, cds = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
        pin.initConstraintDynamics(model, data, cms, cds)
    fd = pin.constraintDynamics
    midx = _motor_index(robot.motor_v_idx)
    iq = np.asarray(robot.motor_v_idx)
    iv = nq + iq
    # Model-based controllers call the robot at the sample's tree state: cache it for them.
    uses_model = closed and getattr(controller, "uses_model", True)
    iqv = np.concatenate([iq, iv])
    law = _tree_law(robot, controller, delay)
    remember = robot._remember
    torque = controller.torque
    n_steps = len(times) - 1
    t_list = times.tolist()
    states = np.empty((n_steps + 1, 2 * nq))
    tips = np.empty((n_steps + 1, 2, 3)) if closed else None
    tau_cmd = np.zeros((n_steps + 1, robot.n_motors))
    tau_full = np.zeros(model.nv)
    if law is not None:
        # The law straight onto the tree torques: tau_tree = offsets_tree[i] - G_tree y.
        offsets, gain, offsets_tree, gain_tree = law
        tau_motor = tau_full[midx]  # a view: the motor entries of tau_full
    else:
        gain_tree = None
    # Row j of `stages`: (q_j, v_j, a_j) of RK4 stage j; all views are made once here.
    stages = np.empty((4, 3 * nq))
    y0, y1, y2, y3 = (stages[j, :2 * nq] for j in range(4))
    q0, q1, q2, q3 = (stages[j, :nq] for j in range(4))
    v0, v1, v2, v3 = (stages[j, nq:2 * nq] for j in range(4))
    a0, a1, a2, a3 = (stages[j, 2 * nq:] for j in range(4))
    k_rows = stages[:, nq:]
    # (y0, k_j) as one 2-row strided view of `stages`, so y0 + c k_j is one dot product.
    item = stages.itemsize
    yk0, yk1, yk2 = (np.lib.stride_tricks.as_strided(
        stages[0], shape=(2, 2 * nq), strides=((j * 3 * nq + nq) * item, item))
        for j in range(3))
    tmp = np.empty(2 * nq)
    add = np.add
    # np.dot's C function itself, past the __array_function__ dispatcher (~0.2 us a call).
    dot = getattr(np.dot, "__wrapped__", np.dot)
    copy = getattr(np.copyto, "__wrapped__", np.copyto)
    last = n_steps - 1
    q0[:] = q
    v0[:] = v
    states[0] = y0
    h = t_list[1] - t_list[0] if n_steps else 0.0
    h2, h6 = 0.5 * h, h / 6.0
    weights = np.array([h6, 2.0 * h6, 2.0 * h6, h6])
    c_half = np.array([1.0, h2])
    c_full = np.array([1.0, h])
    max2 = max_speed * max_speed
    lo = None if lim is None else -lim
    lim_list = None if lim is None else lim.tolist()
    # The tightest symmetric bound: inside it no joint can be clipped.
    lim_hi = None if lim is None else float(np.min(lim))
    lim_lo = None if lim is None else -lim_hi
    reason = ""
    i = 0
    tau_log: list[np.ndarray] = []
    zero_tau = np.zeros(robot.n_motors)

    def done(reason: str, stop: int):
        if tau_log:  # commanded torques of the control instants, in order
            tau_cmd[: len(tau_log) * every : every] = tau_log
        elif gain_tree is not None:  # the affine law at every control instant reached
            ticks = np.arange(0, stop, every)
            tau_cmd[ticks] = offsets[ticks] - states[ticks][:, iqv] @ gain.T
        return states, tips, tau_cmd, reason, stop

    for i in range(n_steps):
        if gain_tree is not None:
            if i % every == 0:  # the affine law: no call, no copy, commands rebuilt after
                np.subtract(offsets_tree[i], dot(gain_tree, y0), out=tau_full)
                if lim is not None:
                    tl = tau_full.tolist()
                    if not (lim_lo <= min(tl) and max(tl) <= lim_hi):
                        tau_motor[:] = np.minimum(np.maximum(tau_motor, lo), lim)
        elif i % every == 0:
            # The controller sees fresh arrays (fancy indexing copies), not the buffer.
            qm = y0[iq]
            vm = y0[iv]
            if uses_model:
                remember(qm, y0[:nq].copy())
            try:
                tau = _held_command(torque, t_list[i], qm, vm, tau_log, delay, zero_tau)
            except PinFiveBarError as exc:  # e.g. the state reached a singularity
                if closed:  # sample i is valid but its first stage has not run
                    _place_tips(robot, q0, tips[i])
                return done(f"the controller failed: {exc}", i + 1)
            # Clip to the effort limits only when needed (np.clip costs more than a test).
            if lim is not None:
                tl = tau.tolist()
                if not (lim_lo <= min(tl) and max(tl) <= lim_hi) and not all(
                        -b <= x <= b for x, b in zip(tl, lim_list, strict=True)):
                    tau = np.minimum(np.maximum(tau, lo), lim)
            tau_full[midx] = tau
        copy(a0, fd(model, data, q0, v0, tau_full, cms, cds, prox))
        if closed:
            tips[i, 0] = tip_a
            tips[i, 1] = tip_b
        dot(c_half, yk0, out=y1)  # y0 + h/2 k0
        copy(a1, fd(model, data, q1, v1, tau_full, cms, cds, prox))
        dot(c_half, yk1, out=y2)  # y0 + h/2 k1
        copy(a2, fd(model, data, q2, v2, tau_full, cms, cds, prox))
        dot(c_full, yk2, out=y3)  # y0 + h k2
        copy(a3, fd(model, data, q3, v3, tau_full, cms, cds, prox))
        # y0 + h/6 (k0 + 2 k1 + 2 k2 + k3): one weighted sum over the stage rows.
        dot(weights, k_rows, out=tmp)
        add(y0, tmp, out=y0)
        if i % _DIVERGENCE_CHECK_EVERY == 0 or i == last:
            vv = v0.dot(v0)
            if not vv < max2:  # also catches NaN
                # The state went bad within the last check interval: stop at the first
                # recorded sample that is bad, keeping the finite ones before it.
                states[i + 1] = y0
                first = i + 1
                for j in range(max(0, i + 1 - _DIVERGENCE_CHECK_EVERY), i + 2):
                    vj = states[j, nq:]
                    if not vj.dot(vj) < max2:
                        first = j
                        break
                reason = (f"motor speed exceeded {math.sqrt(max2):.6g} rad/s"
                          if math.isfinite(vv) else "the state became non-finite")
                return done(reason, max(first, 1))
        if closed and i % _CLOSURE_CHECK_EVERY == 0:
            fd(model, data, q0, v0, tau_full, cms, cds, prox)
            err = tip_a - tip_b
            if err.dot(err) > PROJECTION_THRESHOLD**2:
                try:
                    q_new, v_new = _projected_state(robot, q0, v0)
                except Exception as exc:  # noqa: BLE001 - any failure means the loop broke
                    return done(f"the loop could not be closed: {exc}", i + 1)
                q0[:] = q_new
                v0[:] = v_new
        states[i + 1] = y0
    if closed:  # the last sample has no step of its own
        _place_tips(robot, q0, tips[n_steps])
    out = done(reason, n_steps + 1)
    tau_cmd[n_steps] = tau_cmd[n_steps - 1] if n_steps else 0.0
    return out


def _place_tips(robot: Robot, q: np.ndarray, out: np.ndarray) -> None:
    """Write the two closure frames' positions [m] at tree configuration q into out (2, 3)."""
    model, data = robot.model, robot.data
    fa, fb = robot._frame_ids
    pin.forwardKinematics(model, data, q)
    out[0] = pin.updateFramePlacement(model, data, fa).translation
    out[1] = pin.updateFramePlacement(model, data, fb).translation


def _assemble(robot: Robot, controller: Controller, times: np.ndarray, states: np.ndarray,
              tips: np.ndarray | None, tau_cmd: np.ndarray, lim: np.ndarray | None,
              reason: str, stop: int, dt: float, period: float, max_error: float,
              delay: int = 0) -> SimulationResult:
    """Turn the loop's raw arrays into a :class:`SimulationResult` (vectorised)."""
    nq = robot.model.nq
    midx = robot.motor_v_idx
    every = int(round(period / dt))
    ref = controller.samples
    q_full = states[:stop, :nq]
    v_full = states[:stop, nq:]
    q = q_full[:, midx]
    # The held torque: the controller output of the tick `delay` periods before the
    # last tick at or before each sample (zero before the first delayed command).
    held_idx = (np.arange(stop) // every - delay) * every
    tau_c = tau_cmd[np.clip(held_idx, 0, len(tau_cmd) - 1)]
    tau_c[held_idx < 0] = 0.0
    if stop == len(times):
        tau_c[-1] = tau_c[-2] if stop > 1 else tau_c[-1]
    tau = tau_c if lim is None else np.clip(tau_c, -lim, lim)
    err = np.max(np.abs(q - ref.q[:stop]), axis=1)
    bad = err > max_error
    if np.any(bad):
        k = int(np.argmax(bad))
        reason = reason or f"the motor tracking error exceeded {max_error:.6g} rad"
        stop = k + 1
        q_full, v_full, q, tau_c, tau = (a[:stop] for a in (q_full, v_full, q, tau_c, tau))
    x, residual = _endpoints(stop, None if tips is None else tips[:stop])
    flip = _assembly_flip(robot, q, x)
    if flip is not None:
        reason = (f"the loop passed through a type 2 singularity into the other assembly "
                  f"mode at t = {times[flip]:.6g} s")
        stop = flip
        q_full, v_full, q, tau_c, tau, x, residual = (
            a[:stop] for a in (q_full, v_full, q, tau_c, tau, x, residual))
    status = "diverged" if reason else "ok"
    diverged_at = float(times[stop - 1]) if reason else float("nan")
    src = "" if robot.source is None else str(robot.source)
    return SimulationResult(
        t=times[:stop].copy(), q=q, v=v_full[:, midx], tau=tau, tau_commanded=tau_c,
        saturated=tau != tau_c, x=x, q_desired=ref.q[:stop].copy(),
        v_desired=ref.v[:stop].copy(), x_desired=ref.x[:stop].copy(), q_full=q_full.copy(),
        closure_residual=residual, status=status, diverged_at=diverged_at, reason=reason,
        controller=controller.name, dt=dt, control_period=period, robot_source=src)


def _assembly_flip(robot: Robot, q: np.ndarray, x: np.ndarray) -> int | None:
    """First sample whose distal links meet on the other side than the robot's assembly mode.

    Passing through a type 2 singularity lets a five-bar fold into its other assembly
    mode while the closure stays satisfied; the sign of (E_R - E_L) x (P - E_L) tells.
    """
    if not robot.is_closed or len(q) == 0:
        return None
    elbows = []
    for k, leg in enumerate(robot._legs):
        theta = leg.motor_sign * q[:, k] + leg.proximal_offset
        elbows.append(leg.motor + leg.proximal * np.stack([np.cos(theta), np.sin(theta)], 1))
    d, p = elbows[1] - elbows[0], x - elbows[0]
    side = (d[:, 0] * p[:, 1] - d[:, 1] * p[:, 0]) * check_assembly_mode(robot.assembly_mode)
    wrong = side < 0.0
    if not np.any(wrong):
        return None
    return max(1, int(np.argmax(wrong)))


def _endpoints(n: int, tips: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Endpoint positions [m] and closure residuals [m] of ``n`` samples.

    Args:
        n: Number of samples.
        tips: Positions of the two closure frames [m], shape (n, 2, 3); None for a serial
            robot (endpoint NaN, residual 0).
    """
    if tips is None:
        return np.full((n, 2), np.nan), np.zeros(n)
    d = (tips[:, 0] - tips[:, 1])[:, None, :]
    # Row-wise d . d as a stacked matmul: the same dot kernel as d.dot(d) per sample.
    return tips[:, 0, :2].copy(), np.sqrt((d @ d.transpose(0, 2, 1))[:, 0, 0])
