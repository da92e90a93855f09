"""Where the tutorial's reach turns unstable, and which ingredient of the solution moves it.

:func:`instability_onset` bisects on K for the worked solution's replay
(:func:`~pinfivebar.simulation.replay.replay`), :func:`simulated_onset` for
:func:`~pinfivebar.simulate` of the same reach at a sampled period; both judge a run by
one criterion, :data:`CRITERION`: the status that :func:`~pinfivebar.simulate` gives a
run. :func:`onset_table` puts side by side the replay's onset, the replay with each
ingredient removed in turn, :func:`~pinfivebar.simulate` at 100 Hz with and without a
one-sample delay, and the eigenvalue prediction of the sampled loop at the start pose
(:func:`~pinfivebar.control.stability.critical_gain`). :func:`feedforward_errors`
measures the feedforward run's error against K, replayed and accurate.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._validation import as_positive_float
from ..control.controllers import controller_class
from ..control.stability import critical_gain
from ..control.tutorial_reach import tutorial_reference
from ..exceptions import InvalidInputError
from ..io.loading import load_robot
from ..robot import Robot
from .loop import simulate
from .replay import CONTROLLERS, FAITHFUL, Quirks, replay
from .result import SimulationResult

__all__ = ["CRITERION", "FEEDBACK_QUIRKS", "FeedforwardErrors", "Onset", "OnsetRow",
           "bisect_onset", "feedforward_errors", "instability_onset", "onset_table",
           "simulated_onset"]

#: The instability criterion of every onset here, in words.
CRITERION = (
    "a run is unstable when simulate's rules give it a status other than 'ok': it diverged "
    "(speed norm of the tree's joints above 10 times the velocity limit, a motor tracking "
    "error above pi/2 rad, a non-finite state or the model failing) or its torque command "
    "oscillates at the sampling rate without decaying over the last quarter of the run "
    "(simulation.oscillation.command_oscillation: RMS tick-to-tick second difference of "
    "at least 10 % of the largest command, not decaying)")

#: The ingredients of the solution's scheme that act on its feedback run.
FEEDBACK_QUIRKS = ("euler_reference", "coriolis_at_zero_speed", "speed_lag",
                   "derivative_one_step_back", "integrator")

_REMOVED = {
    "euler_reference": "without the Euler-integrated reference (IK at every sample)",
    "coriolis_at_zero_speed": "without the Coriolis term at zero speed (V(q, w))",
    "speed_lag": "without the step of lag in the speed update (u_i = tau_i)",
    "derivative_one_step_back": "without the forward-difference derivative (measured speed)",
    "integrator": "without the Euler plant (RK4, 1 ms steps, torque held 10 ms)",
}


@dataclass(frozen=True)
class Onset:
    """The smallest unstable gain found by bisection, with the evidence.

    Attributes:
        gain: Smallest K found unstable [N m/rad] (the upper end of the last bracket).
        stable_gain: Largest K found stable below it [N m/rad].
        reason: Why the run at ``gain`` is unstable (its status reason).
        runs: Runs the bisection made.
        criterion: The criterion (:data:`CRITERION`).
    """

    gain: float
    stable_gain: float
    reason: str
    runs: int
    criterion: str = CRITERION


def bisect_onset(run: Callable[[float], SimulationResult], low: float, high: float,
                 rtol: float = 1e-3) -> Onset:
    """Bisect (geometrically) for the smallest K whose run is unstable by :data:`CRITERION`.

    Args:
        run: K [N m/rad] -> the run at that gain.
        low: A gain whose run is stable [N m/rad].
        high: A gain whose run is unstable [N m/rad].
        rtol: Relative width of the last bracket.

    Raises:
        InvalidInputError: If ``low`` is not stable or ``high`` not unstable, or the
            bounds or tolerance are not positive numbers with ``low < high``.
    """
    low, high = as_positive_float(low, "low [N m/rad]"), as_positive_float(high, "high [N m/rad]")
    rtol = as_positive_float(rtol, "rtol")
    if not low < high:
        raise InvalidInputError(f"low = {low} must be below high = {high} [N m/rad]")
    first, last = run(low), run(high)
    if first.status != "ok":
        raise InvalidInputError(
            f"the run at low = {low} N m/rad is already unstable ({first.reason}); "
            "lower `low`")
    if last.status == "ok":
        raise InvalidInputError(
            f"the run at high = {high} N m/rad is stable; raise `high` to bracket the onset")
    reason, runs = last.reason, 2
    while high - low > rtol * high:
        mid = math.sqrt(low * high)
        res = run(mid)
        runs += 1
        if res.status == "ok":
            low = mid
        else:
            high, reason = mid, res.reason
    return Onset(float(high), float(low), reason, runs)


def _checked_controller(controller: str) -> str:
    if not isinstance(controller, str) or controller not in CONTROLLERS:
        raise InvalidInputError(f"unknown controller {controller!r}; valid: {list(CONTROLLERS)}")
    return controller


def instability_onset(controller: str = "feedback", *, k: float = 100.0,
                      robot: Robot | str | os.PathLike | None = None, duration: float = 2.0,
                      ts: float = 0.01, quirks: Quirks = FAITHFUL, dt: float = 1e-3,
                      low: float = 0.005, high: float = 0.5, rtol: float = 1e-3) -> Onset:
    """Smallest K whose replayed reach is unstable, by bisection.

    The criterion (:data:`CRITERION`) is the one :func:`~pinfivebar.simulate` uses for
    its status: a run diverged, or its torque command still oscillates from sample to
    sample, without decaying, over the last quarter of the run.

    Args:
        controller: ``"feedback"`` or ``"feedforward"``.
        k: Derivative time constant [s] (Kd = k K).
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        duration: Length of each run [s].
        ts: Step of the replay [s].
        quirks: The ingredients kept (:class:`~pinfivebar.simulation.replay.Quirks`).
        dt: Step of the RK4 plant [s] (``quirks.integrator == "rk4"``).
        low: A stable gain [N m/rad].
        high: An unstable gain [N m/rad].
        rtol: Relative width of the last bracket.

    Returns:
        The :class:`Onset`.

    Raises:
        InvalidInputError: On a bad controller or argument, or a bracket that does not
            hold the onset.
    """
    controller = _checked_controller(controller)
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    return bisect_onset(lambda gain: replay(gain, k, controller, robot=robot, duration=duration,
                                            ts=ts, quirks=quirks, dt=dt), low, high, rtol)


def simulated_onset(controller: str = "feedback", *, k: float = 100.0,
                    robot: Robot | str | os.PathLike | None = None, duration: float = 2.0,
                    control_period: float = 0.01, control_delay: int = 0, dt: float = 1e-3,
                    low: float = 0.005, high: float = 0.5, rtol: float = 1e-3) -> Onset:
    """Smallest K whose reach under :func:`~pinfivebar.simulate` is unstable, by bisection.

    The tutorial's reach with the tutorial's controller (Kp = K, Kd = k K, measured
    speed), the controller sampled every ``control_period`` (zero-order hold), RK4 at
    ``dt``, no torque saturation (the worked solution had none); same criterion
    (:data:`CRITERION`) as :func:`instability_onset`.

    Args:
        controller: ``"feedback"`` or ``"feedforward"``.
        k: Derivative time constant [s].
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        duration: Length of each run [s].
        control_period: Controller period [s].
        control_delay: Periods between sampling and applying a command.
        dt: Integration step [s].
        low: A stable gain [N m/rad].
        high: An unstable gain [N m/rad].
        rtol: Relative width of the last bracket.

    Raises:
        InvalidInputError: On a bad controller or argument, or a bracket that does not
            hold the onset.
    """
    cls = controller_class(_checked_controller(controller))
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    ref = tutorial_reference()

    def run(gain: float) -> SimulationResult:
        return simulate(robot, cls.from_tutorial_gains(ref, gain, k), duration=duration, dt=dt,
                        control_period=control_period, control_delay=control_delay,
                        saturate=False)

    return bisect_onset(run, low, high, rtol)


class OnsetRow(NamedTuple):
    """One row of :func:`onset_table`.

    Attributes:
        key: Short name (``"replay"``, ``"replay_without_speed_lag"``, ``"simulate"``, ...).
        label: What was run, in words.
        gain: The onset K [N m/rad] (for the eigenvalue rows: the predicted threshold).
        method: ``"replay"``, ``"simulate"`` or ``"eigenvalues"``.
    """

    key: str
    label: str
    gain: float
    method: str


def onset_table(robot: Robot | str | os.PathLike | None = None, *, k: float = 100.0,
                ts: float = 0.01, rtol: float = 1e-3) -> tuple[OnsetRow, ...]:
    """The feedback loop's onset gain, replayed, ingredient by ingredient, and accurate.

    Rows: the worked solution replayed; the replay with each of :data:`FEEDBACK_QUIRKS`
    removed in turn (the others kept); :func:`simulated_onset` at ``ts`` without and
    with a one-sample delay; the eigenvalue prediction of the sampled PD loop at the
    reach's start pose (:func:`~pinfivebar.control.stability.critical_gain`, measured
    speed) without and with the delay.

    Args:
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        k: Derivative time constant [s].
        ts: Sampling period [s].
        rtol: Relative tolerance of each bisection.
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    rows = [OnsetRow("replay", "worked solution replayed (every ingredient)",
                     instability_onset(k=k, robot=robot, ts=ts, rtol=rtol).gain, "replay")]
    for name in FEEDBACK_QUIRKS:
        onset = instability_onset(k=k, robot=robot, ts=ts, rtol=rtol,
                                  quirks=FAITHFUL.without(name))
        rows.append(OnsetRow(f"replay_without_{name}", f"replay {_REMOVED[name]}",
                             onset.gain, "replay"))
    period = f"{1.0 / ts:.0f} Hz" if abs(1.0 / ts - round(1.0 / ts)) < 1e-9 else f"{ts:g} s"
    for delay, key, words in ((0, "simulate", ""), (1, "simulate_delay", ", one-sample delay")):
        onset = simulated_onset(k=k, robot=robot, control_period=ts, control_delay=delay,
                                rtol=rtol)
        rows.append(OnsetRow(key, f"simulate, PD sampled at {period} (RK4 1 ms){words}",
                             onset.gain, "simulate"))
    q0 = robot.inverse_kinematics(tutorial_reference().start)
    for delay, key, words in ((0, "eigenvalues", ""), (1, "eigenvalues_delay",
                                                       ", one-sample delay")):
        gain = critical_gain(robot, q0, ts, k, "measured", delay=delay)
        rows.append(OnsetRow(key, f"eigenvalues of the {period} loop at the start pose{words}",
                             gain, "eigenvalues"))
    return tuple(rows)


class FeedforwardErrors(NamedTuple):
    """The feedforward run's maximum endpoint error [m] against K, replayed and accurate.

    Attributes:
        gains: K values [N m/rad].
        replay: The worked solution replayed.
        replay_rk4: The replay with the RK4 plant instead of the Euler step (others kept).
        replay_with_derivative: The replay with the derivative term restored.
        simulate_sampled: :func:`~pinfivebar.simulate` with the controller sampled every ts.
        simulate: :func:`~pinfivebar.simulate` at its default, controller every 1 ms step.
        euler_lag: ``ts`` times the reach's peak endpoint speed [m]: how far an explicit
            Euler step of ``ts`` leaves the endpoint behind a path it follows exactly.
    """

    gains: tuple[float, ...]
    replay: tuple[float, ...]
    replay_rk4: tuple[float, ...]
    replay_with_derivative: tuple[float, ...]
    simulate_sampled: tuple[float, ...]
    simulate: tuple[float, ...]
    euler_lag: float


def feedforward_errors(gains: Sequence[float] = (0.01, 0.02, 0.04, 0.06, 0.08), *,
                       k: float = 100.0, robot: Robot | str | os.PathLike | None = None,
                       ts: float = 0.01) -> FeedforwardErrors:
    """Maximum endpoint errors of the feedforward reach at each K, replayed and accurate.

    Args:
        gains: K values [N m/rad].
        k: Derivative time constant [s].
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        ts: Step of the replay and period of the sampled simulation [s].
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    ref = tutorial_reference()
    cls = controller_class("feedforward")
    columns: dict[str, list[float]] = {name: [] for name in FeedforwardErrors._fields[1:6]}
    for gain in gains:
        runs = {
            "replay": replay(gain, k, "feedforward", robot=robot, ts=ts),
            "replay_rk4": replay(gain, k, "feedforward", robot=robot, ts=ts,
                                 quirks=FAITHFUL.without("integrator")),
            "replay_with_derivative": replay(
                gain, k, "feedforward", robot=robot, ts=ts,
                quirks=FAITHFUL.without("feedforward_without_derivative")),
            "simulate_sampled": simulate(robot, cls.from_tutorial_gains(ref, gain, k),
                                         control_period=ts),
            "simulate": simulate(robot, cls.from_tutorial_gains(ref, gain, k)),
        }
        for name, res in runs.items():
            columns[name].append(res.tracking_error().max)
    t = np.linspace(ref.start_time, ref.end_time, 2001)
    peak = float(np.max(np.linalg.norm(ref.sample(t).velocity, axis=1)))
    return FeedforwardErrors(tuple(float(g) for g in gains),
                             *(tuple(columns[name]) for name in FeedforwardErrors._fields[1:6]),
                             euler_lag=ts * peak)
