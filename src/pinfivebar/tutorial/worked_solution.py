r"""The tutorial's worked solution, replayed: its own numerical scheme on the Pinocchio model.

The worked solution (``worked-solution.md`` of the tutorial) simulated the reach with a
program of its own, a fixed step ``ts = 0.01 s`` for controller and plant alike. Its
observations -- the feedback loop "unstable around K ~ 0.06", the feedforward plots that
"did not change as K increased" -- come from that scheme. :func:`replay` runs the same
recursion, with ``H``, ``V``, ``J`` and ``J_dot`` from the :class:`~pinfivebar.Robot`
(Pinocchio: the URDF's tree and its loop closure) instead of the handwritten formulas,
and :class:`Quirks` switches each of its ingredients off, one at a time.

The recursion, written causally. Sample ``i`` is the time ``t_i = i ts``; the robot is in
``(q_i, w_i)``; the controller's law gives ``tau_i``; the torque ``u_i`` is held on
``[t_i, t_{i+1})``; the plant advances the state to ``t_{i+1}``. With every quirk on
(the worked solution), for the feedback run:

.. math::

    \tau_i = K \left(e_i + k \frac{e_{i+1} - e_i}{t_s}\right),\quad
    u_i = \tau_{i-1}\ (u_0 = 0),\quad
    a_i = H(q_i)^{-1} (u_i - V(q_i, 0)),\quad
    q_{i+1} = q_i + t_s w_i,\quad w_{i+1} = w_i + t_s a_i

with ``e_i = qd_i - q_i`` and the desired angles Euler-integrated,
``qd_{i+1} = qd_i + ts wd_i``, ``wd_i = J(qd_i)^-1 xdot_d(t_i)`` (``wd_0 = 0``). This is
``worked-solution.md`` line by line: its ``tau_{i-1}`` is ``tau_i`` here (it needs
``e_i``, available once ``q_i = q_{i-1} + ts w_{i-1}`` is) and its
``w_i = w_{i-1} + ts a_{i-1}`` advances the speed with the acceleration that the torque
of the step before produced. For the feedforward run
``tau_i = H(q_i) a_ff_i + V(q_i, w_i) + K e_i`` with
``a_ff_i = J(q_i)^-1 (xddot_d(t_i) - J_dot(q_i, w_i) w_i)``, ``u_i = tau_i`` and
``a_i = H(q_i)^-1 (u_i - V(q_i, w_i))``.

``V(q, v)`` is the robot's bias (:meth:`~pinfivebar.Robot.bias_forces`): the tutorial's
``[[0, -gamma], [gamma, 0]] qdot^2`` on its horizontal robot, plus gravity on others.

With every quirk off and the RK4 plant (:meth:`Quirks.none`) the replay is a
zero-order-hold controller sampled every ``ts`` on an accurate plant: what
:func:`~pinfivebar.simulate` computes with ``control_period=ts`` (and, with only
``speed_lag`` on, with ``control_delay=1``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields, replace

import numpy as np

from .._validation import as_finite_float, as_positive_float
from ..backends import Status
from ..control.controllers import reference_samples
from ..control.reference import Reference, check_reference
from ..exceptions import InvalidInputError, PinFiveBarError
from ..io.loading import load_robot
from ..io.record import record_json
from ..robot import Robot
from ..simulation.loop import default_max_speed
from ..simulation.oscillation import first_oscillation
from ..simulation.result import SimulationResult
from .reach import tutorial_reference

__all__ = ["CONTROLLERS", "FAITHFUL", "PLANT_INTEGRATORS", "QUIRK_NAMES", "Quirks", "replay"]

#: The worked solution's two runs.
CONTROLLERS = ("feedback", "feedforward")
#: The plants a replay can run on: the solution's explicit Euler step, or RK4.
PLANT_INTEGRATORS = ("euler", "rk4")


@dataclass(frozen=True)
class Quirks:
    """The ingredients of the worked solution's scheme; each can be switched off.

    The default (every quirk on, the Euler plant) is the worked solution itself.

    Attributes:
        euler_reference: The desired angles are Euler-integrated,
            ``qd_{i+1} = qd_i + ts wd_i`` with ``wd_i = J(qd_i)^-1 xdot_d(t_i)``
            (``wd_0 = 0``), and drift from the inverse kinematics of ``x_d``. Off: the
            inverse kinematics at every sample, ``qd_i = IK(x_d(t_i))``,
            ``wd_i = J(qd_i)^-1 xdot_d(t_i)`` (both runs).
        coriolis_at_zero_speed: The feedback run's plant evaluates ``V(q_i, 0)`` (the
            program read the speed of a step before computing it). Off: ``V(q_i, w_i)``.
        speed_lag: In the feedback run the torque computed at sample i acts one sample
            later, ``u_i = tau_{i-1}`` (the program's ``w_i = w_{i-1} + ts a_{i-1}``:
            the speed is advanced with the acceleration of the step before). Off:
            ``u_i = tau_i``.
        derivative_one_step_back: The error derivative of sample i is the forward
            difference ``(e_{i+1} - e_i) / ts`` (the program's ``tau_{i-1}`` reads
            ``e_i``); on the Euler plant ``e_{i+1}`` is known at sample i, on another
            plant only with ``speed_lag``. Off: the measured speed error ``wd_i - w_i``.
        feedforward_without_derivative: The feedforward run's feedback part is ``K e_i``
            alone (the derivative read an entry not yet computed, zero). Off:
            ``K (e_i + k e_dot_i)`` with the derivative above.
        integrator: The plant: ``"euler"``, one explicit Euler step of ``ts`` per sample
            (the solution's), or ``"rk4"``, classical RK4 in motor coordinates with
            steps of the replay's ``dt`` under the held torque (an accurate plant).
    """

    euler_reference: bool = True
    coriolis_at_zero_speed: bool = True
    speed_lag: bool = True
    derivative_one_step_back: bool = True
    feedforward_without_derivative: bool = True
    integrator: str = "euler"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "integrator":
                if not isinstance(value, str) or value not in PLANT_INTEGRATORS:
                    raise InvalidInputError(
                        f"Quirks.integrator must be one of {list(PLANT_INTEGRATORS)}, got "
                        f"{value!r}")
            elif isinstance(value, bool | np.bool_):
                object.__setattr__(self, f.name, bool(value))
            else:
                raise InvalidInputError(f"Quirks.{f.name} must be True or False, got {value!r}")

    @classmethod
    def none(cls) -> Quirks:
        """No quirk and the RK4 plant: a zero-order-hold controller sampled every ts."""
        return cls(False, False, False, False, False, "rk4")

    def without(self, name: str) -> Quirks:
        """These quirks with the ingredient ``name`` removed (``"integrator"``: RK4 plant).

        Raises:
            InvalidInputError: If ``name`` is not a field of :class:`Quirks`.
        """
        if name not in QUIRK_NAMES:
            raise InvalidInputError(f"unknown quirk {name!r}; valid: {list(QUIRK_NAMES)}")
        if name == "integrator":
            return replace(self, integrator="rk4")
        return replace(self, **{name: False})  # type: ignore[arg-type]  # a bool field

    def active(self) -> tuple[str, ...]:
        """Names of the ingredients present (the Euler plant as ``"integrator"``)."""
        return tuple(f.name for f in fields(self)
                     if getattr(self, f.name) in (True, "euler"))


#: Names of the ingredients, in the order of :class:`Quirks`.
QUIRK_NAMES = tuple(f.name for f in fields(Quirks))
#: The worked solution's scheme: every quirk on, the Euler plant.
FAITHFUL = Quirks()


def replay(
    K: float,
    k: float = 100.0,
    controller: str = "feedback",
    *,
    robot: Robot | str | os.PathLike | None = None,
    duration: float = 2.0,
    ts: float = 0.01,
    quirks: Quirks = FAITHFUL,
    reference: Reference | None = None,
    dt: float = 1e-3,
    max_speed: float | None = None,
    max_error: float = 0.5 * math.pi,
) -> SimulationResult:
    """Run the worked solution's recursion (see the module) on a robot.

    Args:
        K: Overall gain [N m/rad]: Kp = K, Kd = k K.
        k: Derivative time constant [s].
        controller: ``"feedback"`` (``tau = K (e + k e_dot)``) or ``"feedforward"``
            (``H a_ff + V`` plus the feedback part).
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        duration: Length of the run [s] (the reference holds its goal after it ends).
        ts: The step of controller and Euler plant [s].
        quirks: Which ingredients of the solution's scheme to keep.
        reference: The endpoint's path, task space; default the tutorial's reach.
        dt: Step of the RK4 plant [s], dividing ``ts`` (unused on the Euler plant).
        max_speed: Speed norm of the tree's joints [rad/s] (motors and passive joints, as
            :func:`~pinfivebar.simulate` measures it) beyond which the run diverged; default
            that of :func:`~pinfivebar.simulate` (10 times the largest motor speed limit, or
            1000 rad/s if a motor declares none).
        max_error: Motor tracking error |q - qd| [rad] beyond which the run diverged.

    Returns:
        A :class:`SimulationResult` on the ``ts`` grid: states, the held torques (no
        saturation: the solution had none), references, the endpoint and the closure
        residual from Pinocchio, and a status judged by :func:`~pinfivebar.simulate`'s
        rules: ``"diverged"`` (a bound exceeded, a non-finite state, the model failing),
        ``"unstable"`` (at some moment the command oscillates at the sampling rate without
        decaying, :func:`~pinfivebar.simulation.oscillation.first_oscillation`) or
        ``"ok"``. Its ``control_period`` is ``ts`` (the spacing of the samples), its ``dt``
        the plant's step (``ts`` on the Euler plant, ``dt`` on the RK4 one).

    Raises:
        InvalidInputError: On a bad gain, controller, step, duration or quirks, on a
            robot without a loop closure, or on a forward difference that the RK4 plant
            cannot provide (``derivative_one_step_back`` without ``speed_lag``).
        WorkspaceError: If the reference leaves the workspace (before the run).
        SingularityError: If the reference passes near a singularity (before the run).
    """
    run = _Replay(K, k, controller, robot, duration, ts, quirks, reference, dt, max_speed,
                  max_error)
    return run.result()


def _as_gain(value: float, name: str) -> float:
    out = as_finite_float(value, name)
    if out < 0.0:
        raise InvalidInputError(f"{name} must be >= 0, got {out}")
    return out


class _Replay:
    """One replay: the checked arguments, the reference, the recursion and its arrays."""

    def __init__(self, K: float, k: float, controller: str,
                 robot: Robot | str | os.PathLike | None, duration: float, ts: float,
                 quirks: Quirks, reference: Reference | None, dt: float,
                 max_speed: float | None, max_error: float) -> None:
        self.K, self.k = _as_gain(K, "K [N m/rad]"), _as_gain(k, "k [s]")
        if not isinstance(controller, str) or controller not in CONTROLLERS:
            raise InvalidInputError(
                f"unknown controller {controller!r}; valid: {list(CONTROLLERS)}")
        if not isinstance(quirks, Quirks):
            raise InvalidInputError(
                f"quirks must be a pinfivebar.tutorial.Quirks, got "
                f"{type(quirks).__name__}")
        self.controller, self.quirks = controller, quirks
        self.ts = as_positive_float(ts, "ts [s]")
        duration = as_positive_float(duration, "duration [s]")
        if self.ts > duration:
            raise InvalidInputError(f"ts = {self.ts} s is longer than the run ({duration} s)")
        self.n_steps = int(math.ceil(duration / self.ts - 1e-9))
        self.substeps = 1
        if quirks.integrator == "rk4":
            dt = as_positive_float(dt, "dt [s]")
            ratio = self.ts / dt
            self.substeps = int(round(ratio))
            if self.substeps < 1 or abs(ratio - self.substeps) > 1e-9 * max(1.0, ratio):
                raise InvalidInputError(
                    f"ts = {self.ts} s must be a whole multiple of dt = {dt} s for the RK4 "
                    f"plant (ratio {ratio:.6g})")
        self.derivative = controller == "feedback" or not quirks.feedforward_without_derivative
        self.lag = controller == "feedback" and quirks.speed_lag
        self.forward_difference = self.derivative and quirks.derivative_one_step_back
        if self.forward_difference and not self.lag and quirks.integrator != "euler":
            raise InvalidInputError(
                "derivative_one_step_back needs speed_lag or the Euler plant: the forward "
                "difference (e_{i+1} - e_i) / ts needs q_{i+1} before the torque of "
                f"[t_i, t_{{i+1}}) is known, and the {quirks.integrator!r} plant's q_{{i+1}} "
                "depends on it")
        self.robot = robot if isinstance(robot, Robot) else load_robot(robot)
        if not self.robot.is_closed:
            raise InvalidInputError(
                "the worked solution's replay needs a five-bar (its J and J_dot); the robot "
                f"{self.robot.model.name!r} is a serial tree")
        if reference is None:
            reference = tutorial_reference()
        if check_reference(reference) != 2 or reference.space != "task":
            raise InvalidInputError(
                f"reference must be a task-space reference (endpoint [m]), e.g. a "
                f"MinimumJerkPath, got {reference!r}")
        self.reference = reference
        self.max_speed = (default_max_speed(self.robot) if max_speed is None
                          else as_positive_float(max_speed, "max_speed [rad/s]"))
        self.max_error = as_positive_float(max_error, "max_error [rad]")
        self.times = self.reference.start_time + self.ts * np.arange(self.n_steps + 1)
        self.task = self.reference.sample(self.times)
        self.qd, self.wd = self._desired()

    def _desired(self) -> tuple[np.ndarray, np.ndarray]:
        """Desired angles [rad] and speeds [rad/s] on the grid, Euler-integrated or by IK."""
        robot, xdot = self.robot, self.task.velocity
        if not self.quirks.euler_reference:
            ref = reference_samples(robot, self.reference, self.times)
            return ref.q, ref.v
        qd = np.empty((len(self.times), robot.n_motors))
        wd = np.zeros_like(qd)
        qd[0] = robot.inverse_kinematics(self.task.position[0])
        for i in range(1, len(self.times)):
            qd[i] = qd[i - 1] + self.ts * wd[i - 1]
            wd[i] = robot.solve_jacobian(qd[i], xdot[i])
        return qd, wd

    def _law(self, i: int, q: np.ndarray, w: np.ndarray, q_next: np.ndarray | None
             ) -> np.ndarray:
        """The controller's torque tau_i [N m] at sample i (q_next: q_{i+1}, if needed)."""
        e = self.qd[i] - q
        fb = e
        if self.derivative:
            if self.forward_difference:
                e_dot = ((self.qd[i + 1] - q_next) - e) / self.ts
            else:
                e_dot = self.wd[i] - w
            fb = e + self.k * e_dot
        if self.controller == "feedback":
            return self.K * fb
        robot = self.robot
        terms = robot.motor_dynamics(q, w)
        a_ff = robot.solve_jacobian(q, self.task.acceleration[i]
                                    - terms.jacobian_derivative @ w, jacobian=terms.jacobian)
        return terms.mass_matrix @ a_ff + terms.bias_forces + self.K * fb

    def _advance(self, q: np.ndarray, w: np.ndarray, u: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The state at the next sample under the held torque u [N m]."""
        robot = self.robot
        zero_speed = self.controller == "feedback" and self.quirks.coriolis_at_zero_speed

        def accel(qq: np.ndarray, ww: np.ndarray) -> np.ndarray:
            return robot.forward_dynamics(qq, 0.0 * ww if zero_speed else ww, u)

        if self.quirks.integrator == "euler":
            return q + self.ts * w, w + self.ts * accel(q, w)
        h = self.ts / self.substeps
        for _ in range(self.substeps):
            k1q, k1w = w, accel(q, w)
            k2q, k2w = w + 0.5 * h * k1w, accel(q + 0.5 * h * k1q, w + 0.5 * h * k1w)
            k3q, k3w = w + 0.5 * h * k2w, accel(q + 0.5 * h * k2q, w + 0.5 * h * k2w)
            k4q, k4w = w + h * k3w, accel(q + h * k3q, w + h * k3w)
            q = q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
            w = w + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
        return q, w

    def result(self) -> SimulationResult:
        """Run the recursion and return its :class:`SimulationResult`."""
        robot, ts, n = self.robot, self.ts, self.n_steps
        nm = robot.n_motors
        q = np.empty((n + 1, nm))
        w = np.empty((n + 1, nm))
        tips = np.empty((n + 1, 2, 3))
        q_full = np.empty((n + 1, robot.model.nq))
        commands = np.zeros((n + 1, nm))
        applied = np.zeros((n + 1, nm))
        q[0], w[0] = self.qd[0], 0.0
        q_full[0] = robot.full_configuration(q[0])
        tips[0] = robot.closure_frame_positions(q_full[0])
        reason, stop, held = "", n + 1, 0  # held: samples whose torque is set
        previous = np.zeros(nm)  # the command before the first one (speed_lag)
        for i in range(n):
            try:
                if self.lag:
                    applied[i], held = previous, i + 1
                    q_next, w_next = self._advance(q[i], w[i], previous)
                    commands[i] = self._law(i, q[i], w[i], q_next)
                    previous = commands[i]
                else:
                    ahead = q[i] + ts * w[i] if self.forward_difference else None
                    commands[i] = applied[i] = self._law(i, q[i], w[i], ahead)
                    held = i + 1
                    q_next, w_next = self._advance(q[i], w[i], applied[i])
                if not (np.all(np.isfinite(q_next)) and np.all(np.isfinite(w_next))):
                    reason, stop = Status.NON_FINITE.reason(), i + 1
                    break
                q_full_next = robot.full_configuration(q_next)
                tips_next = robot.closure_frame_positions(q_full_next)
                speed = float(np.linalg.norm(robot.full_velocity(q_next, w_next)))
            except PinFiveBarError as exc:  # e.g. the loop cannot close, J singular
                reason, stop = f"the robot model failed at t = {self.times[i]:.6g} s: {exc}", i + 1
                break
            q[i + 1], w[i + 1], q_full[i + 1], tips[i + 1] = q_next, w_next, q_full_next, tips_next
            if speed > self.max_speed:
                reason, stop = Status.SPEED.reason(max_speed=self.max_speed), i + 2
                break
            if float(np.max(np.abs(q_next - self.qd[i + 1]))) > self.max_error:
                reason, stop = Status.TRACKING.reason(max_error=self.max_error), i + 2
                break
        if held:  # the samples no step started from keep the last torque
            applied[held:stop] = applied[held - 1]
        status = "diverged" if reason else "ok"
        if not reason:
            found = first_oscillation(self.times[:n], commands[:n])
            if found is not None:
                status, reason = "unstable", found[0].reason()
        return self._assemble(q, w, applied, tips, q_full, stop, status, reason)

    def _assemble(self, q: np.ndarray, w: np.ndarray, applied: np.ndarray, tips: np.ndarray,
                  q_full: np.ndarray, stop: int, status: str, reason: str) -> SimulationResult:
        """The :class:`SimulationResult` of the first ``stop`` samples."""
        robot = self.robot
        gap = tips[:stop, 0] - tips[:stop, 1]
        tau = applied[:stop].copy()
        name = f"{self.controller} (worked-solution replay)"
        return SimulationResult(
            t=self.times[:stop].copy(), q=q[:stop].copy(), v=w[:stop].copy(), tau=tau,
            tau_commanded=tau.copy(), saturated=np.zeros(tau.shape, dtype=bool),
            x=tips[:stop, 0, :2].copy(), q_desired=self.qd[:stop].copy(),
            v_desired=self.wd[:stop].copy(), x_desired=self.task.position[:stop].copy(),
            q_full=q_full[:stop].copy(), closure_residual=np.sqrt(np.sum(gap**2, axis=1)),
            status=status,
            diverged_at=float(self.times[stop - 1]) if status == "diverged" else float("nan"),
            reason=reason, controller=name,
            dt=self.ts / self.substeps if self.quirks.integrator == "rk4" else self.ts,
            control_period=self.ts,
            robot_source="" if robot.source is None else str(robot.source),
            robot_record=record_json(robot))
