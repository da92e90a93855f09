"""Closed-loop simulation: ``simulate(urdf, controller)``, one loop for every backend.

The plant is integrated in the robot's *tree* coordinates with a fixed-step integrator
(classical RK4 by default, or explicit or semi-implicit Euler) by the robot's backend
(:mod:`pinfivebar.backends`): each stage solves the loop's equations of motion with the
closure as a bilateral point constraint (Pinocchio's ``constraintDynamics`` in the Python
backend, the same KKT system solved exactly in the compiled one), so the loop is exact
at the acceleration level; at every step the closure residual is checked and the passive
joints are projected back onto the loop (Newton on the closure Jacobian) if it exceeds
``settings.projection_threshold``, and the speed is checked against its bound.

This module is the one skeleton around the backend's stepper: the control schedule
(the controller is called every ``control_period``, a multiple of ``dt``), the
zero-order hold, the delay, the saturation to the effort limits, the checks after the
run (tracking error, a fold through a type 2 singularity, a sustained oscillation of the
command: :mod:`~pinfivebar.simulation.oscillation`) and the outcome with its reason
(:class:`~pinfivebar.backends.Status`). The built-in laws with measured speeds (PD,
feedforward, computed torque, gravity-compensated PD) are data the backend evaluates at
each tick, the whole simulation in one call (``run_model_law``, with any control period,
delay, saturation and torque limit); a user's controller whose
law is affine in the state (``affine_law``) also runs in one call (``run_law``); any other
controller is called here at each control instant and the backend integrates the steps in
between (``hold``). A run that ends places the closure frames at every sample itself.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import replace
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._memory import check_simulation_memory
from .._validation import as_positive_float, as_vector
from ..backends import Backend, Status
from ..backends.protocol import INTEGRATORS, LawRun
from ..control.controllers import Controller, ReferenceSamples
from ..exceptions import InvalidInputError, PinFiveBarError
from ..io.loading import load_robot
from ..io.record import record_json
from ..model.legs import ARRAYS
from ..robot import Robot
from ..robot.closure import endpoints
from .controller_checks import (
    as_torque,
    check_controller,
    checked_affine_law,
    controller_label,
    controller_turn,
)
from .oscillation import (
    ROUNDOFF_FLOOR,
    Growth,
    Oscillation,
    first_oscillation,
    growing_oscillation,
)
from .result import Crossing, SimulationResult, saturation_reason
from .sensors import EncoderModel

__all__ = ["DEFAULT_MAX_SPEED", "EndpointForce", "default_max_speed", "simulate"]

#: A force from outside on the endpoint: ``f(t [s], x [m], xdot [m/s]) -> (fx, fy)`` [N].
EndpointForce = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

#: Divergence bound on the joint speed norm [rad/s] of a robot whose motors do not all
#: declare a finite speed limit (an MJCF has none unless pinfivebar wrote it): about
#: 9500 rpm at the joint, far above any motion of the robots here.
DEFAULT_MAX_SPEED = 1000.0


def default_max_speed(robot: Robot) -> float:
    """The default divergence bound of a run [rad/s]: 10 times the largest speed limit.

    The limits are the motors' (:attr:`Robot.velocity_limit`); if one of them is not a
    finite number > 0 (none declared), :data:`DEFAULT_MAX_SPEED`.
    """
    limits = robot.velocity_limit.tolist()
    if limits and all(0.0 < v < math.inf for v in limits) and math.isfinite(10.0 * max(limits)):
        return 10.0 * max(limits)
    return DEFAULT_MAX_SPEED


#: Largest float spacing of the run's times, relative to dt [-]: beyond it (a reference
#: that starts at a Unix time, 1.7e9 s, where floats are 2.4e-7 s apart) the steps of the
#: time grid differ from dt by more than one part in a million.
RESOLUTION = 1e-6


def _largest_time(dt: float) -> float:
    """The largest time [s] at which floats are at most RESOLUTION * dt apart."""
    return 2.0 ** math.floor(math.log2(RESOLUTION * dt / np.spacing(1.0)) + 1.0)


def _schedule(controller: Controller, duration: float | None, dt: float,
              control_period: float | None, control_delay: int, max_error: float
              ) -> tuple[np.ndarray, float, int, int, float]:
    """Checked time grid, dt [s], steps per control period, delay and error bound."""
    dt = as_positive_float(dt, "dt [s]")
    t0 = float(controller.reference.start_time)
    if duration is None:
        duration = controller.reference.end_time - t0
    duration = as_positive_float(duration, "duration [s]")
    if dt > duration:
        raise InvalidInputError(f"dt = {dt} s is longer than the run ({duration} s)")
    # The duration of a reference that starts late carries the rounding of its times
    # (1e6 + 0.05 - 1e6 = 0.05000000004): a step is added only beyond it.
    slack = 1e-9 + 4.0 * float(np.spacing(abs(t0) + duration)) / dt
    n_steps = int(math.ceil(duration / dt - slack))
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
    if every > n_steps:  # the controller would act once, at the start, for the whole run
        raise InvalidInputError(
            f"control_period = {period} s is longer than the run ({duration} s): the "
            f"controller would act only once; valid: a period <= the duration")
    if int(control_delay) * every >= n_steps:  # also bounds it for the backends (int64)
        raise InvalidInputError(
            f"control_delay = {control_delay} periods of {period} s "
            f"({float(control_delay) * period:.6g} s) is not shorter than the run "
            f"({duration} s): no command would reach the motors; valid: 0 to "
            f"{max(0, (n_steps - 1) // every)} periods")
    end = abs(t0) + duration
    if np.spacing(end) > RESOLUTION * dt:
        raise InvalidInputError(
            f"start_time = {t0:.6g} s is too far from 0 for dt = {dt} s: floats near "
            f"{end:.6g} s are {np.spacing(end):.3g} s apart, more than {RESOLUTION:g} of dt, "
            f"so the time steps would drift; valid: a reference that starts within "
            f"{_largest_time(dt):.3g} s of 0 (e.g. start_time=0)")
    try:
        times = t0 + dt * np.arange(n_steps + 1)
    except (ValueError, MemoryError) as exc:
        raise InvalidInputError(
            f"duration = {duration} s at dt = {dt} s needs {n_steps} steps, too many to "
            f"store") from exc
    return times, dt, every, int(control_delay), max_error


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
    free_v0: np.ndarray | None = None,
    saturate: bool = True,
    torque_limit: float | np.ndarray | None = None,
    max_speed: float | None = None,
    max_error: float = 0.5 * math.pi,
    integrator: str = "rk4",
    sensor: EncoderModel | None = None,
    endpoint_force: EndpointForce | None = None,
    force_frame: str | None = None,
) -> SimulationResult:
    """Simulate a robot under a controller.

    Args:
        urdf: URDF or MJCF path (a URDF's sidecar beside it) or a loaded :class:`Robot`.
        controller: The controller; it is bound to the robot here.
        duration: Length of the run [s]; default: until the reference ends.
        dt: Integration step [s].
        control_period: Controller period [s], a positive multiple of dt, at most the
            duration; default dt.
        control_delay: Control periods between sampling the state and applying the
            torque computed from it (0: applied at once; 1: a digital controller that
            outputs its command at the next tick). Before the first delayed command
            arrives the motors give zero torque; it must arrive before the run ends.
        q0: Initial motor angles [rad]; default: the reference's first point.
        v0: Initial motor speeds [rad/s]; default: the reference's first speed.
        free_v0: Initial speeds [rad/s] of a loop's :attr:`~pinfivebar.Robot.free_joints`,
            one per free joint; default: their speeds in ``robot.state.v_tree``. The free
            joints start at their angles in ``robot.state.q_tree``.
        saturate: Clip torques to the motors' limits: ``torque_limit``, or by default the
            URDF effort limits (a limit of 0 means none).
        torque_limit: Limit of each motor's torque [N m], one number for all or one per
            motor (inf: none), instead of the URDF's; needs ``saturate=True``.
        max_speed: Joint speed norm |v| [rad/s] beyond which the run counts as diverged;
            default 10 times the largest motor speed limit (:attr:`Robot.velocity_limit`), or
            1000 rad/s if a motor declares none (:func:`default_max_speed`).
        max_error: Motor tracking error [rad] beyond which the run counts as diverged.
        integrator: The plant's fixed-step integrator: ``"rk4"`` (fourth order),
            ``"euler"`` (explicit, first order) or ``"semi-implicit-euler"`` (first order,
            symplectic). Each keeps the loop closed at the acceleration level and projects
            the drift back onto the loop.
        sensor: What the controller reads (:class:`~pinfivebar.EncoderModel`): quantised,
            noisy angles and the speed estimated from them at each control tick; None:
            the true state. The result keeps both (``q``/``v`` and
            ``q_measured``/``v_measured``). A model-based controller then evaluates its
            model at the measured angles.
        endpoint_force: A force from outside at the endpoint (a user's hand, a load):
            ``f(t, x, xdot) -> (2,)`` [N] at time t [s], endpoint x [m] and velocity
            xdot [m/s], such as :class:`pinfivebar.haptics.Hand`. It is evaluated at every
            integration step from the state at its start and held over the step, applied
            as the equivalent motor torques ``J(q)^T f`` (virtual work: the same motion as
            the force at the endpoint), never clipped by the motors' limits, and recorded
            in :attr:`SimulationResult.endpoint_force`. If it has a ``reset()`` method,
            that is called before the run. Needs a robot with an endpoint, or a
            ``force_frame``.
        force_frame: Apply ``endpoint_force`` as a wrench on this frame of the tree instead
            (any robot, a serial one too): then ``f(t, p, pdot) -> (6,)`` gets the frame's
            origin p (3,) [m] and its velocity (3,) [m/s] in world axes and returns the
            force [N] and the moment about the frame's origin [N m], in world axes; it is
            applied as the tree torques ``J_frame^T w`` (Pinocchio's frame Jacobian,
            ``LOCAL_WORLD_ALIGNED``), held over each step like the endpoint force, and
            recorded (shape (N, 6)).

    Returns:
        The :class:`SimulationResult`. A run that blows up stops early with status
        ``"diverged"`` and finite arrays up to that time; a run that ends but whose torque
        command oscillates at the control rate without decaying (a loop above its
        stability bound, held in a limit cycle by the saturation or growing slowly) has
        status ``"unstable"``; a run that ends, stable, but with its torque saturated in
        at least 5 % of the samples and a maximum tracking error above 10 mm (0.05 rad
        for a serial robot) has status ``"saturated"`` (:attr:`SimulationResult.status`); the
        reason says which, with its numbers.

    Raises:
        InvalidInputError: On bad dt, duration, control period, shapes or values; a
            ``urdf`` that is neither a Robot nor a path; a control period longer than the
            run, or a delay of as many periods as the run lasts (no command would reach the
            motors); a reference that starts so far from 0 s that floats there are more
            than :data:`RESOLUTION` dt apart; a controller not initialised by
            ``Controller.__init__``, whose ``torque`` cannot be called as
            ``torque(t, q, v)``, whose ``affine_law`` has the wrong shapes, or that does not
            return n real motor torques.
        WorkspaceError: If the reference leaves the workspace (before simulating).
        SingularityError: If the reference passes near a singularity (before simulating).
    """
    if not isinstance(urdf, Robot | str | os.PathLike):
        raise InvalidInputError(
            f"urdf must be a loaded pinfivebar Robot or the path of a URDF or MJCF file (str "
            f"or os.PathLike), got {type(urdf).__name__}")
    if not isinstance(controller, Controller):
        raise InvalidInputError(
            f"controller must be a pinfivebar Controller (PDController, FeedforwardPDController, "
            f"ComputedTorqueController, ...), got {type(controller).__name__}")
    check_controller(controller)
    robot = urdf if isinstance(urdf, Robot) else load_robot(urdf)
    if not isinstance(integrator, str) or integrator not in INTEGRATORS:
        raise InvalidInputError(
            f"unknown integrator {integrator!r}; valid: {', '.join(map(repr, INTEGRATORS))}")
    if sensor is not None and not isinstance(sensor, EncoderModel):
        raise InvalidInputError(
            f"sensor must be None or a pinfivebar.EncoderModel, got {type(sensor).__name__}")
    force = _check_force(endpoint_force, robot, force_frame)
    if sensor is not None and controller.reads_tree_state:
        raise InvalidInputError(
            f"controller {controller_label(controller)} feeds back the whole tree state "
            f"(passive joints included), which encoders on the motors do not measure; "
            f"valid: sensor=None with it")
    # One run at a time per controller: simulate binds it and keeps its cursor and
    # memory, so runs of one controller object on several threads take turns.
    with controller_turn(controller):
        check_simulation_memory(robot, controller, duration, dt)
        times, dt, every, delay, max_error = _schedule(controller, duration, dt, control_period,
                                                       control_delay, max_error)
        controller.bind(robot, times)
        controller.reset()
        ref = controller.samples
        if ref is None:
            raise InvalidInputError(
                f"controller {controller_label(controller)} has no reference samples after "
                f"bind(robot, times); a Controller subclass that overrides bind must call "
                f"super().bind")
        n = robot.n_motors
        tree_start = ref.q_tree.size > 0 and q0 is None and v0 is None and free_v0 is None
        q0 = ref.q[0] if q0 is None else as_vector(q0, n, "q0")
        v0 = ref.v[0] if v0 is None else as_vector(v0, n, "v0")
        max_speed = (default_max_speed(robot) if max_speed is None
                     else as_positive_float(max_speed, "max_speed [rad/s]"))
        lim = motor_torque_limit(robot, saturate, torque_limit)
        run = _Run(robot, controller, ref, times, every, delay, lim, max_speed, integrator,
                   sensor, force)
        nq = robot.model.nq
        if tree_start:  # a tree-space reference starts at its own tree state (any side)
            run.states[0, :nq] = ref.q_tree[0]
            run.states[0, nq:] = ref.v_tree[0]
        else:
            run.states[0, :nq] = robot.full_configuration(q0)
            run.states[0, nq:] = robot.full_velocity(q0, v0, free_v0)
        status, valid, error = run.integrate()
        return _assemble(run, status, valid, error, dt, max_error)


def _check_force(endpoint_force: object, robot: Robot,
                 frame: str | None = None) -> _Force | None:
    """The endpoint force function (or frame wrench), checked and reset (None: none)."""
    if endpoint_force is None:
        if frame is not None:
            raise InvalidInputError(
                f"force_frame = {frame!r} needs an endpoint_force (the wrench function)")
        return None
    if not callable(endpoint_force):
        raise InvalidInputError(
            f"endpoint_force must be None or a function f(t, x, xdot) -> (2,) force [N], "
            f"got {type(endpoint_force).__name__}")
    frame_id = None
    if frame is not None:
        names = [f.name for f in robot.model.frames]
        if not isinstance(frame, str) or frame not in names:
            raise InvalidInputError(
                f"force_frame {frame!r} is not a frame of {robot.model.name!r}; valid: "
                f"{names[1:]}")
        frame_id = names.index(frame)
    elif not robot.is_closed:
        raise InvalidInputError(
            f"endpoint_force needs a robot with an endpoint (a loop closure), or a "
            f"force_frame; {robot.model.name!r} is a serial tree")
    reset = getattr(endpoint_force, "reset", None)
    if callable(reset):
        reset()
    return _Force(endpoint_force, frame_id)


class _Force(NamedTuple):
    """A run's force from outside: the function, and the frame of a wrench (None: endpoint)."""

    function: EndpointForce
    frame: int | None


def motor_torque_limit(robot: Robot, saturate: bool, torque_limit) -> np.ndarray | None:
    """Per-motor clipping bound [N m] (inf: none), or None without saturation."""
    if not isinstance(saturate, (bool, np.bool_)):
        raise InvalidInputError(f"saturate must be True or False, got {saturate!r}")
    if torque_limit is None:
        if not saturate:
            return None
        return np.where(robot.effort_limit > 0.0, robot.effort_limit, np.inf)
    if not saturate:
        raise InvalidInputError(
            f"torque_limit = {torque_limit!r} needs saturate=True (saturate=False applies "
            f"no limit)")
    n = robot.n_motors
    try:
        lim = np.array(np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,)))
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"torque_limit must be one number or {n} numbers [N m], got {torque_limit!r}"
        ) from exc
    if not np.all(lim > 0.0):  # also refuses NaN
        raise InvalidInputError(f"torque_limit must be > 0 [N m] (inf: none), got {torque_limit!r}")
    return lim


class _Run:
    """The arrays of one run and the control schedule that fills them."""

    def __init__(self, robot: Robot, controller: Controller, reference: ReferenceSamples,
                 times: np.ndarray, every: int, delay: int, lim: np.ndarray | None,
                 max_speed: float, integrator: str, sensor: EncoderModel | None = None,
                 force: _Force | None = None) -> None:
        self.robot, self.controller, self.times = robot, controller, times
        self.reference = reference  # the controller's samples on the grid (read-only)
        self.every, self.delay, self.lim, self.max_speed = every, delay, lim, max_speed
        # Whether any motor's torque is bounded (a finite limit): the result clips then.
        self.bounded = lim is not None and any(math.isfinite(x) for x in lim.tolist())
        self.integrator, self.method = integrator, INTEGRATORS[integrator]
        self.sensor, self.force = sensor, force
        # The endpoint force held over each step [N] (a run with one).
        width = 2 if force is None or force.frame is None else 6
        self.forces = np.zeros((len(times) if force is not None else 0, width))
        # Pinocchio data of this run's frame Jacobians (a wrench on a frame only).
        self.force_data = (robot.model.createData() if force is not None
                           and force.frame is not None else None)
        self.measured: np.ndarray | None = None  # (ticks, 2 n): readings and speed estimates
        self.impl: Backend = robot.implementation
        nv = robot.model.nv
        n_samples = len(times)
        self.states = np.empty((n_samples, 2 * nv))
        self.tips = np.empty((n_samples if robot.is_closed else 0, 6))
        self.tau_cmd = np.zeros((n_samples, robot.n_motors))
        self.h = float(times[1] - times[0]) if n_samples > 1 else 0.0

    def integrate(self) -> tuple[Status, int, str]:
        """Run the backend's stepper; returns (status, valid samples, controller error)."""
        robot, controller, every = self.robot, self.controller, self.every
        n_steps = len(self.times) - 1
        nq, iq = robot.model.nq, robot.motor_v_idx
        max2 = self.max_speed**2
        lim_tree = np.full(robot.model.nv, np.inf)
        if self.lim is not None:
            lim_tree[iq] = self.lim
        per_tick = (self.sensor is not None or self.force is not None
                    or controller.reads_tree_state)
        law = None if per_tick else controller.model_law()  # the true state
        if law is not None:
            spec = LawRun(law, lim_tree, every, self.h, max2, self.integrator, self.delay)
            status, valid = self.impl.run_model_law(self.states, self.tips, self.tau_cmd, 0,
                                                    n_steps, spec)
            if status == Status.OK:
                return status, n_steps + 1, ""
            return status, valid, self._law_error(status, valid)
        direct = self.delay == 0 and not per_tick
        affine = controller.affine_law() if direct else None
        if affine is not None:  # a user's affine law (PDController's runs as a model law)
            offsets, gain = checked_affine_law(controller, affine, len(self.times),
                                                robot.n_motors)
            offsets_tree = np.zeros((len(offsets), robot.model.nv))
            offsets_tree[:, iq] = offsets
            iqv = np.concatenate([iq, nq + iq])
            gain_tree = np.zeros((robot.model.nv, 2 * nq))
            gain_tree[np.ix_(iq, iqv)] = gain
            status, valid = self.impl.run_law(self.states, self.tips, 0, n_steps, offsets_tree,
                                              gain_tree, lim_tree, every, self.h, max2,
                                              self.method)
            valid = n_steps + 1 if status == Status.OK else valid
            # The commands at the ticks, by the tree law (slices of the rows, no copies).
            law = offsets_tree[0:valid:every] - self.states[0:valid:every] @ gain_tree.T
            self.tau_cmd[0:valid:every] = law[:, iq]
            return status, valid, ""
        uses_model = robot.is_closed and getattr(controller, "uses_model", True)
        tree_feedback = controller.reads_tree_state
        log: list[np.ndarray] = []
        zero = np.zeros(robot.n_motors)
        tau_tree = np.zeros(robot.model.nv)
        lo, hi = -lim_tree, lim_tree
        bound = float(np.min(lim_tree))  # inside +-bound no torque is clipped
        iv = nq + iq
        t_list = self.times.tolist()
        status, valid = Status.OK, 0
        reader = (None if self.sensor is None
                  else self.sensor.reader(robot.n_motors, every * self.h))
        measured: list[np.ndarray] = []
        free = bool(robot.free_joints)  # a model-based law reads the free spin's speed
        for i in range(0, n_steps, every):
            y = self.states[i]
            if free:
                robot.state.v_tree = y[nq:]
            if tree_feedback:  # the whole tree's state, valid on both sides of a type 2
                q_c, v_c = y[:nq], y[nq:]  # singularity (the motor chart is not)
            elif reader is None:
                q_c, v_c = y[iq], y[iv]
                if uses_model:
                    robot.state.q_tree = y[:nq]
            else:  # the controller's model then closes the loop at the readings itself
                q_c, v_c = reader.read(y[iq])
                measured.append(np.concatenate([q_c, v_c]))
            try:
                out = (controller.tree_torque(t_list[i], q_c, v_c) if tree_feedback
                       else controller.torque(t_list[i], q_c, v_c))
            except PinFiveBarError as exc:  # e.g. the state reached a singularity
                self._log(log)
                if measured:
                    self.measured = np.array(measured)
                return Status.CONTROLLER, i + 1, str(exc)
            tau = as_torque(out, controller, t_list[i], robot.n_motors)
            if not math.isfinite(sum(tau.tolist())):  # NaN or inf in the command
                self._log(log)
                return (Status.CONTROLLER, i + 1, f"it returned the non-finite torque "
                        f"{tau.tolist()} [N m] at t = {t_list[i]:.6g} s")
            log.append(tau)
            k = len(log) - 1 - self.delay
            tau_tree[iq] = log[k] if k >= 0 else zero
            values = tau_tree.tolist()
            if not -bound <= min(values) <= max(values) <= bound:
                np.minimum(np.maximum(tau_tree, lo), hi, out=tau_tree)
            if self.force is None:
                status, valid = self.impl.hold(self.states, self.tips, i,
                                               min(every, n_steps - i), tau_tree, self.h, max2,
                                               self.method)
            else:
                status, valid = self._hold_with_force(i, min(every, n_steps - i), tau_tree,
                                                      max2)
            if status != Status.OK:
                break
        self._log(log)
        if measured:
            self.measured = np.array(measured)
        return status, n_steps + 1 if status == Status.OK else valid, ""

    def _hold_with_force(self, start: int, steps: int, tau_tree: np.ndarray,
                         max2: float) -> tuple[Status, int]:
        """Steps start .. start + steps - 1 under the held torque plus J^T f of each step."""
        robot, force, t_list = self.robot, self.force, self.times
        assert force is not None
        nq, iq = robot.model.nq, robot.motor_v_idx
        iv = nq + iq
        applied = tau_tree.copy()
        status, valid = Status.OK, start + 1
        model, data = robot.model, self.force_data
        for j in range(start, start + steps):
            y = self.states[j]
            t = float(t_list[j])
            if data is None:  # at the endpoint: J^T f in motor coordinates
                robot.state.q_tree = y[:nq]
                q, v = y[iq], y[iv]
                jac = robot.jacobian(q)
                f = _as_force(force.function(t, robot.endpoint(q), jac @ v), t, 2)
                applied[iq] = tau_tree[iq] + jac.T @ f
            else:  # a wrench on a frame: J_frame^T w in tree coordinates
                jac = pin.computeFrameJacobian(model, data, y[:nq], force.frame,
                                               pin.LOCAL_WORLD_ALIGNED)
                origin = data.oMf[force.frame].translation.copy()
                f = _as_force(force.function(t, origin, jac[:3] @ y[nq:]), t, 6)
                applied = tau_tree + jac.T @ f
            self.forces[j] = f
            status, valid = self.impl.hold(self.states, self.tips, j, 1, applied, self.h,
                                           max2, self.method)
            if status != Status.OK:
                break
        return status, valid

    def _law_error(self, status: Status, valid: int) -> str:
        """Why a model-based law failed at sample valid - 1: the controller's error there.

        The controller's ``torque`` evaluates the same law (``law_torque``) at that state,
        so the reason is the one of the per-tick path.
        """
        if status != Status.CONTROLLER:
            return ""
        robot, nq, iq = self.robot, self.robot.model.nq, self.robot.motor_v_idx
        y = self.states[valid - 1]
        try:
            robot.state.q_tree = y[:nq]
            robot.state.v_tree = y[nq:]
            self.controller.torque(float(self.times[valid - 1]), y[iq], y[nq + iq])
        except PinFiveBarError as exc:
            return str(exc)
        finally:
            self.controller.reset()
        return "the motor terms could not be evaluated"

    def _log(self, log: list[np.ndarray]) -> None:
        """Store the commands of the control instants reached."""
        if log:
            self.tau_cmd[: len(log) * self.every: self.every] = log


def _as_force(out: object, t: float, width: int) -> np.ndarray:
    """An endpoint force (2) or frame wrench (6) function's output, finite floats [N, N m]."""
    try:
        f = np.array(out, dtype=float)
    except (TypeError, ValueError):
        f = None
    if f is None or f.shape != (width,) or not np.all(np.isfinite(f)):
        what = ("a finite force (fx, fy) [N]" if width == 2 else
                "a finite wrench (fx, fy, fz [N], mx, my, mz [N m]) in world axes")
        raise InvalidInputError(
            f"endpoint_force returned {out!r} at t = {t:.6g} s; it must return {what}")
    return f


def _assemble(run: _Run, status: Status, valid: int, error: str, dt: float,
              max_error: float) -> SimulationResult:
    """Turn the run's raw arrays into a :class:`SimulationResult` (vectorised)."""
    robot, controller, times = run.robot, run.controller, run.times
    stop = max(valid, 1)
    if robot.is_closed and status != Status.OK:
        # The samples no step started from (where the controller failed, or the last valid
        # one of a run that stopped early) get their closure frames from the kinematics;
        # a run that ends placed them at every sample.
        written = valid - 1 if status == Status.CONTROLLER else valid
        for i in range(written, stop):
            run.tips[i] = robot.closure_frame_positions(run.states[i, :robot.model.nq]).ravel()
    nq, midx = robot.model.nq, robot.motor_v_idx
    every, delay = run.every, run.delay
    ref = run.reference
    q_full = run.states[:stop, :nq]
    n = robot.n_motors
    q, v = _columns(run.states[:stop], midx), _columns(run.states[:stop], nq + midx)
    # The held torque: the command of the tick `delay` periods before the last tick at or
    # before each sample (zero before the first delayed command).
    if every == 1 and delay == 0:
        tau_c = run.tau_cmd[:stop].copy()
    else:
        held = (np.arange(stop) // every - delay) * every
        tau_c = run.tau_cmd[np.clip(held, 0, len(run.tau_cmd) - 1)]
        tau_c[held < 0] = 0.0
    if stop == len(times) and stop > 1:
        tau_c[-1] = tau_c[-2]
    lim = run.lim
    if run.bounded and lim is not None:  # bounded: a finite limit somewhere
        tau = np.minimum(tau_c, lim)
        np.maximum(tau, -lim, out=tau)
    else:
        tau = tau_c.copy()
    if run.measured is None:
        q_meas = v_meas = np.empty((0, n))
    else:  # each tick's reading held until the next tick
        tick = np.minimum(np.arange(stop) // every, len(run.measured) - 1)
        q_meas, v_meas = run.measured[tick, :n], run.measured[tick, n:]
    reason = status.reason(max_speed=run.max_speed, error=error)
    tracks = controller.tracks
    unstable: Oscillation | Growth | None = None
    if status == Status.OK:
        ticks = slice(0, len(times) - 1, every)  # the last sample starts no step
        floor = (0.0 if run.sensor is None else
                 run.sensor.command_noise(controller.kp, controller.kd, every * dt))
        if run.sensor is not None and run.lim is not None:  # chatter between the limits
            floor = np.minimum(floor, run.lim)              # is never explained by noise
        floor = np.maximum(floor, ROUNDOFF_FLOOR)
        found = first_oscillation(times[ticks], run.tau_cmd[ticks], floor=floor)
        unstable = None if found is None else found[0]
        if unstable is None and not tracks:
            unstable = growing_oscillation(times[ticks], run.tau_cmd[ticks])
    error_q = np.abs(q - ref.q[:stop])
    if tracks and error_q.max(initial=0.0) > max_error:  # the first event ends the run: here the
        bad = np.max(error_q, axis=1) > max_error  # tracking error bound
        first = int(np.argmax(bad)) + 1
        if first < stop or status == Status.OK:
            reason = Status.TRACKING.reason(max_error=max_error)
        stop = first
    if robot.is_closed:
        tips = run.tips[:stop].reshape(-1, 2, 3)
        x = (tips[:, 0, :2] if robot.legs is not None  # a general loop: its effector
             else endpoints(robot.model, robot.data, robot.topology, q_full[:stop]))
        dx, dy, dz = (tips[:, 0, k] - tips[:, 1, k] for k in range(3))
        residual = np.sqrt(dx * dx + dy * dy + dz * dz)
        crossings = assembly_crossings(robot, times[:stop], q_full[:stop])
    else:
        x, residual = np.full((stop, 2), np.nan), np.zeros(stop)
        crossings = ()
    diverged = bool(reason)
    if unstable is not None and not diverged:
        reason = unstable.reason()
    if reason and not tracks:  # an environment: name it and its parameters
        reason = f"{reason} (under the {controller.describe()})"
    # The run's own arrays are handed over as they are (no other reference to them is
    # kept); the reference's are the controller's read-only samples, shared.
    result = SimulationResult(
        t=times[:stop] if stop < len(times) else times, q=q[:stop], v=v[:stop],
        tau=tau[:stop], tau_commanded=tau_c[:stop],
        saturated=(tau[:stop] != tau_c[:stop] if run.bounded
                   else np.zeros((stop, n), dtype=bool)),
        x=x[:stop], q_desired=ref.q[:stop], v_desired=ref.v[:stop], x_desired=ref.x[:stop],
        q_full=q_full[:stop], closure_residual=residual[:stop],
        status="diverged" if diverged else ("unstable" if reason else "ok"),
        diverged_at=float(times[stop - 1]) if diverged else float("nan"), reason=reason,
        controller=controller.name, dt=dt, control_period=every * dt,
        robot_source="" if robot.source is None else str(robot.source),
        robot_record=record_json(robot), q_measured=q_meas[:stop], v_measured=v_meas[:stop],
        endpoint_force=_held_forces(run, stop), crossings=crossings,
        v_full=run.states[:stop, nq:])
    if not reason and tracks:  # ended, stable: "saturated" if its motors were held at their limits
        saturated = saturation_reason(result)  # and it missed its reference (result.py)
        if saturated:
            result = replace(result, status="saturated", reason=saturated)
    return result


def _held_forces(run: _Run, stop: int) -> np.ndarray:
    """The endpoint force of each sample [N] (the last sample holds the step before)."""
    if run.force is None:
        return np.empty((0, 2))
    forces = run.forces[:stop]
    if stop == len(run.times) and stop > 1:
        forces[-1] = forces[-2]
    return forces


def _columns(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``a[:, idx]``: a strided view when the indices are evenly spaced, else a copy."""
    first, last = int(idx[0]), int(idx[-1])
    step = (last - first) // (len(idx) - 1) if len(idx) > 1 else 1
    if step > 0 and np.array_equal(idx, np.arange(first, last + 1, step)):
        return a[:, first:last + 1:step]
    return a[:, idx]


def assembly_crossings(robot: Robot, times: np.ndarray, q_full: np.ndarray
                       ) -> tuple[Crossing, ...]:
    """The run's crossings of type 2 singularities, from one assembly mode to the other.

    A five-bar's assembly mode is the sign of sin(phi_R - phi_L) of its distal links'
    angles (``Legs.distal_cross``); it changes only where the distal links align, a type
    2 singularity, which the tree-coordinate dynamics pass through. Each change of sign
    between two samples is one crossing, timed where the sine, linear between them, is
    zero. A general loop has no closed-form legs: no crossings are recorded for it.
    """
    legs = robot.legs
    if len(q_full) < 2 or legs is None:
        return ()
    sine = legs.distal_cross(_columns(q_full, robot.motor_v_idx),
                             _columns(q_full, robot.passive_v_idx), ARRAYS)
    side = np.sign(sine)
    nonzero = np.flatnonzero(side)
    if len(nonzero) < 2:
        return ()
    sides = side[nonzero]
    changes = np.flatnonzero(sides[1:] != sides[:-1])
    out = []
    for k in changes.tolist():
        i, j = int(nonzero[k]), int(nonzero[k + 1])  # samples on either side
        w = float(sine[i] / (sine[i] - sine[j]))
        out.append(Crossing(float(times[i] + w * (times[j] - times[i])),
                            "+" if sides[k] > 0 else "-", "+" if sides[k + 1] > 0 else "-"))
    return tuple(out)
