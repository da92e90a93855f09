"""Where the tutorial's reach turns unstable, and which ingredient of the solution moves it.

:func:`instability_onset` bisects on K for the worked solution's replay
(:func:`~pinfivebar.tutorial.worked_solution.replay`), :func:`simulated_onset` for
:func:`~pinfivebar.simulate` of the same reach at a sampled period; both judge a run by
the same criterion (:func:`instability`, :data:`CRITERIA`): ``"oscillation"``, the torque
command oscillates at the sampling rate without decaying at some moment of the run (the
rule :func:`~pinfivebar.simulate` applies to the end of a run, applied at every tick), or
``"divergence"``, the run blows up. :func:`onset_table` puts side by side the replay's
onset, the replay with each ingredient removed in turn, :func:`~pinfivebar.simulate` at
100 Hz with and without a one-sample delay, and the eigenvalue prediction of the sampled
loop at the start pose (:func:`~pinfivebar.control.stability.critical_gain`).
:func:`feedforward_errors` measures the feedforward run's error against K, replayed and
accurate.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import numpy as np

from .._validation import as_positive_float
from ..control.controllers import controller_class
from ..control.stability import critical_gain
from ..exceptions import InvalidInputError
from ..io.loading import load_robot
from ..robot import Robot
from ..simulation.loop import simulate
from ..simulation.oscillation import FIRST_JUDGED_TICKS, first_oscillation
from ..simulation.result import SimulationResult
from .reach import tutorial_reference
from .worked_solution import CONTROLLERS, FAITHFUL, Quirks, replay

__all__ = ["CRITERIA", "CRITERION", "FEEDBACK_QUIRKS",
           "INGREDIENTS", "FeedforwardErrors", "Onset", "OnsetRow", "bisect_onset",
           "feedforward_errors", "instability", "instability_onset", "onset_table",
           "simulated_onset"]


#: The two criteria of an onset, in words.
CRITERIA = {
    "oscillation": (
        "a run is unstable when its torque command, at some moment, oscillates at the "
        "sampling rate without decaying: simulate's rule "
        "(simulation.oscillation.command_oscillation: over the last quarter of the ticks so "
        "far, an RMS tick-to-tick second difference of at least 10 % of the largest command "
        "so far, its second half at least 0.8 of its first) applied to the run up to every "
        f"tick from tick {FIRST_JUDGED_TICKS} on, not only at its end; or when it diverged"),
    "divergence": (
        "a run is unstable when it diverged: the speed norm of the tree's joints above 10 "
        "times the velocity limit, a motor tracking error above pi/2 rad, a non-finite state, "
        "a fold through a type 2 singularity (simulate) or the model failing"),
}
#: The default criterion, in words.
CRITERION = CRITERIA["oscillation"]


def instability(result: SimulationResult, criterion: str = "oscillation") -> str:
    """Why a run counts as unstable by ``criterion`` (see :data:`CRITERIA`), or "".

    Args:
        result: A run of :func:`~pinfivebar.simulate` or of the replay; its ticks are the
            samples at multiples of its control period.
        criterion: ``"oscillation"`` (the oscillation grows at some moment, or the run
            diverged) or ``"divergence"`` (the run diverged).

    Raises:
        InvalidInputError: On an unknown criterion.
    """
    if criterion not in CRITERIA:
        raise InvalidInputError(f"unknown criterion {criterion!r}; valid: {list(CRITERIA)}")
    if result.status == "diverged":
        return result.reason
    if criterion == "divergence" or len(result.t) < 2:
        return ""
    every = max(1, int(round(result.control_period / (result.t[1] - result.t[0]))))
    times = result.t[:-1:every]  # the last sample starts no period
    commands = result.tau_commanded[:-1:every]
    found = first_oscillation(times, commands, FIRST_JUDGED_TICKS)
    if found is not None:
        oscillation, end = found
        return f"{oscillation.reason()} (the run judged up to t = {times[end - 1]:.6g} s)"
    return ""


#: The ingredients of the solution's scheme that act on its feedback run.
FEEDBACK_QUIRKS = ("euler_reference", "coriolis_at_zero_speed", "speed_lag",
                   "derivative_one_step_back", "integrator")

#: Each ingredient of the scheme in words, and what replaces it when it is removed.
INGREDIENTS = {
    "euler_reference": ("the Euler-integrated reference", "IK at every sample"),
    "coriolis_at_zero_speed": ("the Coriolis term at zero speed", "V(q, w)"),
    "speed_lag": ("the step of lag in the speed update", "u_i = tau_i"),
    "derivative_one_step_back": ("the forward-difference derivative", "measured speed"),
    "integrator": ("the Euler plant", "RK4 steps of {dt:g} ms, the torque held {ts:g} ms"),
}


@dataclass(frozen=True)
class Onset:
    """The smallest unstable gain found by bisection, with the evidence.

    Attributes:
        gain: Smallest K found unstable [N m/rad] (the upper end of the last bracket).
        stable_gain: Largest K found stable below it [N m/rad].
        reason: Why the run at ``gain`` is unstable, with its numbers.
        runs: Runs the bisection made.
        criterion: Name of the criterion (a key of :data:`CRITERIA`).
        criterion_text: The criterion in words.
    """

    gain: float
    stable_gain: float
    reason: str
    runs: int
    criterion: str = "oscillation"
    criterion_text: str = CRITERION


def bisect_onset(run: Callable[[float], SimulationResult], low: float, high: float,
                 rtol: float = 1e-3, criterion: str = "oscillation") -> Onset:
    """Bisect (geometrically) for the smallest K whose run is unstable by ``criterion``.

    Args:
        run: K [N m/rad] -> the run at that gain.
        low: A gain whose run is stable [N m/rad].
        high: A gain whose run is unstable [N m/rad].
        rtol: Relative width of the last bracket [-].
        criterion: A key of :data:`CRITERIA` (see :func:`instability`).

    Raises:
        InvalidInputError: If ``low`` is not stable or ``high`` not unstable, or the
            bounds or tolerance are not positive numbers with ``low < high``, or the
            criterion is unknown.
    """
    if criterion not in CRITERIA:
        raise InvalidInputError(f"unknown criterion {criterion!r}; valid: {list(CRITERIA)}")
    low, high = as_positive_float(low, "low [N m/rad]"), as_positive_float(high, "high [N m/rad]")
    rtol = as_positive_float(rtol, "rtol")
    if not low < high:
        raise InvalidInputError(f"low = {low} must be below high = {high} [N m/rad]")
    first, reason = instability(run(low), criterion), instability(run(high), criterion)
    if first:
        raise InvalidInputError(
            f"the run at low = {low} N m/rad is already unstable by the {criterion} criterion "
            f"({first}); lower `low`")
    if not reason:
        raise InvalidInputError(
            f"the run at high = {high} N m/rad is stable by the {criterion} criterion; raise "
            "`high` to bracket the onset")
    runs = 2
    while high - low > rtol * high:
        mid = math.sqrt(low * high)
        why = instability(run(mid), criterion)
        runs += 1
        if why:
            high, reason = mid, why
        else:
            low = mid
    return Onset(float(high), float(low), reason, runs, criterion, CRITERIA[criterion])


def _checked_controller(controller: str) -> str:
    if not isinstance(controller, str) or controller not in CONTROLLERS:
        raise InvalidInputError(f"unknown controller {controller!r}; valid: {list(CONTROLLERS)}")
    return controller


def instability_onset(controller: str = "feedback", *, k: float = 100.0,
                      robot: Robot | str | os.PathLike | None = None, duration: float = 2.0,
                      ts: float = 0.01, quirks: Quirks = FAITHFUL, dt: float = 1e-3,
                      low: float = 0.005, high: float = 0.5, rtol: float = 1e-3,
                      criterion: str = "oscillation") -> Onset:
    """Smallest K whose replayed reach is unstable, by bisection.

    The default criterion, ``"oscillation"`` (:data:`CRITERION`): at some moment of the
    run the torque command oscillates from sample to sample without decaying, by the rule
    :func:`~pinfivebar.simulate` applies to the end of a run
    (:func:`~pinfivebar.simulation.oscillation.command_oscillation`), or the run
    diverged; ``"divergence"``: the run blew up (see :data:`CRITERIA`).

    Args:
        controller: ``"feedback"`` or ``"feedforward"``.
        k: Derivative time constant [s] (Kd = k K).
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        duration: Length of each run [s].
        ts: Step of the replay [s].
        quirks: The ingredients kept (:class:`~pinfivebar.tutorial.worked_solution.Quirks`).
        dt: Step of the RK4 plant [s] (``quirks.integrator == "rk4"``).
        low: A stable gain [N m/rad].
        high: An unstable gain [N m/rad].
        rtol: Relative width of the last bracket [-].
        criterion: ``"oscillation"`` or ``"divergence"``.

    Returns:
        The :class:`Onset`, with its criterion in words.

    Raises:
        InvalidInputError: On a bad controller, criterion or argument, or a bracket that
            does not hold the onset.
    """
    controller = _checked_controller(controller)
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    return bisect_onset(lambda gain: replay(gain, k, controller, robot=robot, duration=duration,
                                            ts=ts, quirks=quirks, dt=dt),
                        low, high, rtol, criterion)


def simulated_onset(controller: str = "feedback", *, k: float = 100.0,
                    robot: Robot | str | os.PathLike | None = None, duration: float = 2.0,
                    control_period: float = 0.01, control_delay: int = 0, dt: float = 1e-3,
                    low: float = 0.005, high: float = 0.5, rtol: float = 1e-3,
                    criterion: str = "oscillation") -> Onset:
    """Smallest K whose reach under :func:`~pinfivebar.simulate` is unstable, by bisection.

    The tutorial's reach with the tutorial's controller (Kp = K, Kd = k K, measured
    speed), the controller sampled every ``control_period`` (zero-order hold), RK4 at
    ``dt``, no torque saturation (the worked solution had none); the criteria of
    :func:`instability_onset`.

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
        rtol: Relative width of the last bracket [-].
        criterion: ``"oscillation"`` or ``"divergence"``.

    Raises:
        InvalidInputError: On a bad controller, criterion or argument, or a bracket that
            does not hold the onset.
    """
    cls = controller_class(_checked_controller(controller))
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    ref = tutorial_reference()

    def run(gain: float) -> SimulationResult:
        return simulate(robot, cls.from_tutorial_gains(ref, gain, k), duration=duration, dt=dt,
                        control_period=control_period, control_delay=control_delay,
                        saturate=False)

    return bisect_onset(run, low, high, rtol, criterion)


class OnsetRow(NamedTuple):
    """One row of :func:`onset_table`.

    Attributes:
        key: Short name (``"replay"``, ``"replay_without_speed_lag"``, ``"simulate"``, ...).
        label: What was run, in words.
        oscillation: Onset K by the ``"oscillation"`` criterion [N m/rad]; for the
            eigenvalue rows the predicted threshold of the start pose.
        divergence: Onset K by the ``"divergence"`` criterion [N m/rad] (NaN for the
            eigenvalue rows).
        method: ``"replay"``, ``"simulate"`` or ``"eigenvalues"``.
    """

    key: str
    label: str
    oscillation: float
    divergence: float
    method: str


def _both(bisect: Callable[..., Onset], **bracket) -> tuple[float, float]:
    """Onsets by both criteria; the divergence bisection starts at the oscillation onset."""
    grows = bisect(criterion="oscillation", **bracket)
    low = grows.stable_gain
    blows = bisect(criterion="divergence", low=low, high=bracket["high"], rtol=bracket["rtol"])
    return grows.gain, blows.gain


def onset_table(robot: Robot | str | os.PathLike | None = None, *, k: float = 100.0,
                ts: float = 0.01, dt: float = 2.5e-3, low: float = 0.02, high: float = 0.4,
                rtol: float = 1e-3) -> tuple[OnsetRow, ...]:
    """The feedback loop's onset gains, replayed, ingredient by ingredient, and accurate.

    Rows: the worked solution replayed; the replay with each of :data:`FEEDBACK_QUIRKS`
    removed in turn (the others kept); :func:`simulated_onset` at ``ts`` without and
    with a one-sample delay; the eigenvalue prediction of the sampled PD loop at the
    reach's start pose (:func:`~pinfivebar.control.stability.critical_gain`, measured
    speed) without and with the delay. Each simulated row has its onset by both
    criteria of :data:`CRITERIA`: where the oscillation first grows, and where the run
    blows up.

    Args:
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        k: Derivative time constant [s].
        ts: Sampling period [s].
        dt: Step of the replay's RK4 plant [s] (2.5 ms: its samples differ from those of
            0.25 ms steps by 2e-8 rad at the onset).
        low: A gain stable in every row [N m/rad].
        high: A gain unstable in every row [N m/rad].
        rtol: Relative tolerance of each bisection [-].
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    bracket = {"low": low, "high": high, "rtol": rtol}

    def replayed(quirks: Quirks) -> tuple[float, float]:
        return _both(partial(instability_onset, k=k, robot=robot, ts=ts, dt=dt, quirks=quirks),
                     **bracket)

    rows = [OnsetRow("replay", "worked solution replayed (every ingredient)",
                     *replayed(FAITHFUL), "replay")]
    for name in FEEDBACK_QUIRKS:
        what, instead = INGREDIENTS[name]
        label = f"replay without {what} ({instead.format(dt=1e3 * dt, ts=1e3 * ts)})"
        rows.append(OnsetRow(f"replay_without_{name}", label,
                             *replayed(FAITHFUL.without(name)), "replay"))
    period = f"{1.0 / ts:.0f} Hz" if abs(1.0 / ts - round(1.0 / ts)) < 1e-9 else f"{ts:g} s"
    for delay, key, words in ((0, "simulate", ""), (1, "simulate_delay", ", one-sample delay")):
        gains = _both(partial(simulated_onset, k=k, robot=robot, control_period=ts,
                              control_delay=delay), **bracket)
        rows.append(OnsetRow(key, f"simulate, PD sampled at {period} (RK4 1 ms){words}",
                             *gains, "simulate"))
    q0 = robot.inverse_kinematics(tutorial_reference().start)
    for delay, key, words in ((0, "eigenvalues", ""),
                              (1, "eigenvalues_delay", ", one-sample delay")):
        gain = critical_gain(robot, q0, ts, k, "measured", delay=delay)
        rows.append(OnsetRow(key, f"eigenvalues of the {period} loop at the start pose{words}",
                             gain, float("nan"), "eigenvalues"))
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


def feedforward_errors(gains: Sequence[float] = (0.01, 0.02, 0.04, 0.08), *,
                       k: float = 100.0, robot: Robot | str | os.PathLike | None = None,
                       ts: float = 0.01, dt: float = 2.5e-3) -> FeedforwardErrors:
    """Maximum endpoint errors of the feedforward reach at each K, replayed and accurate.

    Args:
        gains: K values [N m/rad].
        k: Derivative time constant [s].
        robot: The robot, its URDF, or None for the embedded tutorial robot.
        ts: Step of the replay and period of the sampled simulation [s].
        dt: Step of the replay's RK4 plant [s].
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    ref = tutorial_reference()
    cls = controller_class("feedforward")
    columns: dict[str, list[float]] = {name: [] for name in FeedforwardErrors._fields[1:6]}
    for gain in gains:
        runs = {
            "replay": replay(gain, k, "feedforward", robot=robot, ts=ts),
            "replay_rk4": replay(gain, k, "feedforward", robot=robot, ts=ts, dt=dt,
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
    values = {name: tuple(columns[name]) for name in FeedforwardErrors._fields[1:6]}
    return FeedforwardErrors(tuple(float(g) for g in gains), **values, euler_lag=ts * peak)
