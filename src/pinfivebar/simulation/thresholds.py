"""Stability thresholds of the sampled PD loop found by simulation.

:mod:`pinfivebar.control.stability` predicts where the sampled (zero-order hold) PD loop
goes unstable from the eigenvalues of its linearisation. This module finds the same
threshold without linearising: :func:`is_sampled_loop_unstable` holds a pose with the
full nonlinear simulation and tells whether a tiny perturbation grows, and
:func:`simulated_critical_gain` bisects on it (its bracket, by default, around the
prediction, widened until it holds the threshold). The two agree to within the bisection's
tolerance where the linearisation holds, which is what the tutorial and the tests check.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_vector
from ..control.controllers import PDController
from ..control.planner import minimum_jerk
from ..control.stability import GAIN_SEARCH_RANGE, find_critical_gain
from ..exceptions import InvalidInputError
from .loop import simulate

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["is_sampled_loop_unstable", "simulated_critical_gain"]


def is_sampled_loop_unstable(robot: Robot, q: np.ndarray, gain: float, period: float,
                             k: float = 100.0, velocity_estimate: str = "measured",
                             perturbation: float = 1e-6, hold: float = 2.0,
                             dt: float = 1e-3, delay: int = 0) -> bool:
    """Decide by simulation whether the sampled PD loop holding pose q is unstable.

    The robot starts on q with a tiny speed ``perturbation`` (both modes excited), the
    controller holds q at period T without torque saturation, and the loop counts as
    unstable if the speed over the last 10 % of ``hold`` exceeds the initial one (it
    grew instead of decaying, possibly into a nonlinear limit cycle) or the run
    diverged. Speeds, not angles, are compared: the slow PD mode (rate Kp / Kd) barely
    moves them, so the fast, sampling-limited mode is what they show.

    Args:
        robot: The robot.
        q: Pose held, motor angles [rad].
        gain: K, with Kp = K [N m/rad] and Kd = k K [N m s/rad].
        period: Controller period T [s].
        k: Ratio Kd / Kp [s].
        velocity_estimate: ``"measured"`` or ``"backward_difference"``.
        perturbation: Initial speed [rad/s].
        hold: Length of the run [s].
        dt: Integration step [s].
        delay: Periods between sampling and applying a command (``simulate``'s
            ``control_delay``).

    Returns:
        True if the perturbation grew or the run diverged.
    """
    q = as_vector(q, robot.n_motors, "q")
    hold_ref = minimum_jerk(q, q, hold, space="joint")
    controller = PDController(hold_ref, gain, k * gain, velocity_estimate=velocity_estimate)
    v0 = perturbation * np.linspace(1.0, -0.5, robot.n_motors)
    res = simulate(robot, controller, duration=hold, dt=dt, control_period=period,
                   v0=v0, saturate=False, control_delay=delay)
    if res.status == "diverged":  # "unstable" is judged below, by this function's own rule
        return True
    speed = np.max(np.abs(res.v), axis=1)
    late = speed[res.t >= 0.9 * hold]
    return bool(np.max(late) > np.max(np.abs(v0)))


def simulated_critical_gain(robot: Robot, q: np.ndarray, period: float, k: float = 100.0,
                            velocity_estimate: str = "measured", low: float | None = None,
                            high: float | None = None, rtol: float = 1e-3, delay: int = 0,
                            *, gain_max: float = GAIN_SEARCH_RANGE[1]) -> float:
    """Smallest K at which the sampled loop goes unstable, found by simulation (bisection).

    The bracket is [``low``, ``high``]; without one it is taken around the eigenvalue
    prediction K* (:func:`~pinfivebar.control.stability.find_critical_gain`): ``low``
    inside the stable range below it (the larger of K* / 2 and the geometric mean of the
    range's ends), ``high`` = 2 K*. A ``high`` that turns out stable is doubled until a
    run is unstable, up to ``gain_max``: the search finds the threshold or says that
    none lies below its bound.

    Args:
        robot: The robot.
        q: Pose held [rad].
        period: Controller period T [s].
        k: Ratio Kd / Kp [s].
        velocity_estimate: ``"measured"`` or ``"backward_difference"``.
        low: A gain known to be stable [N m/rad]; default from the prediction.
        high: A first guess of an unstable gain [N m/rad]; default from the prediction.
        rtol: Relative tolerance of the bisection.
        delay: Periods between sampling and applying a command.
        gain_max: Hard bound of the search [N m/rad] (default 1e6).

    Returns:
        The threshold K [N m/rad].

    Raises:
        InvalidInputError: If ``low`` is unstable, if every run up to ``gain_max`` is
            stable, or (without a bracket) if the prediction finds no threshold.
    """
    def unstable(gain: float) -> bool:
        return is_sampled_loop_unstable(robot, q, gain, period, k, velocity_estimate,
                                        delay=delay)

    if low is None or high is None:
        search = find_critical_gain(robot, q, period, k, velocity_estimate, gain_max,
                                    delay=delay, hint=False)
        if not search.found:
            raise InvalidInputError(
                f"no bracket for the simulated threshold: {search.message} (give low and high)")
        if low is None:
            low = max(0.5 * search.gain, math.sqrt(search.stable_from * search.gain))
        if high is None:
            high = min(2.0 * search.gain, gain_max)
    if unstable(low):
        raise InvalidInputError(
            f"the bracket [{low:.6g}, {high:.6g}] N m/rad does not contain the stability "
            "threshold")
    first = low
    while not unstable(high):
        if high >= gain_max:
            raise InvalidInputError(
                f"the sampled loop is stable in simulation for every K tried from {first:.6g} "
                f"to the search's bound {gain_max:.6g} N m/rad: no threshold below it")
        low, high = high, min(2.0 * high, gain_max)
    while high - low > rtol * high:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if unstable(mid) else (mid, high)
    return float(high)
