"""Stability thresholds of the sampled PD loop found by simulation.

:mod:`pinfivebar.control.stability` predicts where the sampled (zero-order hold) PD loop
goes unstable from the eigenvalues of its linearisation. This module finds the same
threshold without linearising: :func:`is_sampled_loop_unstable` holds a pose with the
full nonlinear simulation and tells whether a tiny perturbation grows, and
:func:`simulated_critical_gain` bisects on it. The two agree to within the bisection's
tolerance where the linearisation holds, which is what the tutorial and the tests check.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_vector
from ..control.controllers import PDController
from ..control.planner import minimum_jerk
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
                            velocity_estimate: str = "measured", low: float = 1e-3,
                            high: float = 1.0, rtol: float = 1e-3, delay: int = 0) -> float:
    """Smallest K at which the sampled loop goes unstable, found by simulation (bisection).

    Args:
        robot: The robot.
        q: Pose held [rad].
        period: Controller period T [s].
        k: Ratio Kd / Kp [s].
        velocity_estimate: ``"measured"`` or ``"backward_difference"``.
        low: A gain known to be stable [N m/rad].
        high: A gain known to be unstable [N m/rad].
        rtol: Relative tolerance of the bisection.
        delay: Periods between sampling and applying a command.

    Returns:
        The threshold K [N m/rad].

    Raises:
        InvalidInputError: If ``low`` is unstable or ``high`` is stable.
    """
    def unstable(gain: float) -> bool:
        return is_sampled_loop_unstable(robot, q, gain, period, k, velocity_estimate,
                                        delay=delay)

    if unstable(low) or not unstable(high):
        raise InvalidInputError(
            f"the bracket [{low}, {high}] N m/rad does not contain the stability threshold")
    while high - low > rtol * high:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if unstable(mid) else (mid, high)
    return float(high)
