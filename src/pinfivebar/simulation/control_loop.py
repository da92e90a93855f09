"""A controller run as a device runs it: ``ControlLoop.step(t, q_measured) -> tau``.

The hardware entry point. A device's loop, at each tick of its period T, reads the motor
angles, estimates the speeds, calls the controller, delays the command by the loop's
latency and clips it to the motors' limits. :class:`ControlLoop` keeps that state (the
encoder readings' backward difference and filter, the delayed commands) and does exactly
what :func:`~pinfivebar.simulate` does at its control ticks with the same period,
delay, sensor and limits, so a controller tuned in simulation runs unchanged on the
robot (tested: the torques equal a simulated run's at its ticks).

The controller is bound without a time grid: its reference is evaluated in closed form
at whatever time the device gives (a minimum-jerk reach on a five-bar: a few µs; see
``benchmarks/control_loop.py`` for the latency percentiles of each built-in controller).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .._validation import as_positive_float, as_vector
from ..control.controllers import Controller
from ..exceptions import InvalidInputError
from ..robot import Robot
from .controller_checks import as_torque, check_controller, controller_label
from .loop import motor_torque_limit
from .sensors import EncoderModel

__all__ = ["ControlLoop"]


class ControlLoop:
    """A controller in a device's sampled loop, with its speed estimate and its delay.

    Args:
        robot: The robot the controller's model describes.
        controller: Any controller (a built-in one or a user's); it is bound here.
        period: The loop's period T [s] (``simulate``'s ``control_period``).
        delay: Periods between reading the angles and applying the command computed from
            them (``simulate``'s ``control_delay``): the first ``delay`` steps return 0.
        sensor: The encoders' model (``simulate``'s ``sensor``): the angles given to
            :meth:`step` are read through it (rounded to its counts, a reading that is
            already a count is kept) and the speed is its backward difference, filtered
            as it says. None: the angles are used as given, and the speed is the one given
            to :meth:`step` or, if none is, the backward difference of the angles.
        saturate: Clip the torques to the limits (as ``simulate``).
        torque_limit: Each motor's limit [N m] (one number or one per motor); default the
            robot's effort limits (0: none).

    Raises:
        InvalidInputError: On a bad controller, period, delay, sensor or limit.
    """

    def __init__(self, robot: Robot, controller: Controller, *, period: float = 1e-3,
                 delay: int = 0, sensor: EncoderModel | None = None, saturate: bool = True,
                 torque_limit: float | np.ndarray | None = None) -> None:
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be a pinfivebar Robot, got {type(robot).__name__}")
        if not isinstance(controller, Controller):
            raise InvalidInputError(
                f"controller must be a pinfivebar Controller, got {type(controller).__name__}")
        check_controller(controller)
        if controller.reads_tree_state:
            raise InvalidInputError(
                f"controller {controller_label(controller)} feeds back the whole tree state "
                f"(passive joints included), which a device loop reading its motors' angles "
                f"does not have; valid: a controller of the motor state (PD, feedforward, "
                f"computed torque, a virtual environment)")
        if sensor is not None and not isinstance(sensor, EncoderModel):
            raise InvalidInputError(
                f"sensor must be None or a pinfivebar.EncoderModel, got {type(sensor).__name__}")
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
            raise InvalidInputError(f"delay must be a whole number of periods >= 0, got {delay!r}")
        self.robot, self.controller, self.sensor = robot, controller, sensor
        self.period = as_positive_float(period, "period [s]")
        self.delay = int(delay)
        self.limit = motor_torque_limit(robot, saturate, torque_limit)  # simulate's rule
        self.n = robot.n_motors
        # Inside +-bound no torque is clipped (the simulator's shortcut).
        self._bound = 0.0 if self.limit is None else float(np.min(self.limit))
        controller.bind(robot)
        self.reset()

    def reset(self) -> None:
        """Start again: forget the readings, the speed estimate and the delayed commands."""
        self.controller.reset()
        self._reader = (None if self.sensor is None
                        else self.sensor.reader(self.n, self.period))
        self._commands: deque[np.ndarray] = deque()
        self._previous: np.ndarray | None = None
        self._zero = np.zeros(self.n)

    def step(self, t: float, q_measured: np.ndarray,
             v_measured: np.ndarray | None = None) -> np.ndarray:
        """The torques to apply now [N m], from the angles read at time t.

        Args:
            t: The tick's time [s] (increasing from tick to tick).
            q_measured: The motor angles read [rad], shape (n,).
            v_measured: The motor speeds [rad/s] if the device measures them (used only
                without a ``sensor``); None: the backward difference of the angles.

        Returns:
            The command of ``delay`` ticks ago (0 before), clipped to the limits.

        Raises:
            InvalidInputError: On a bad angle or speed, or a controller output that is not
                n finite torques.
        """
        q = np.asarray(q_measured, dtype=float)
        if q.shape != (self.n,) or not math.isfinite(sum(q.tolist())):
            q = as_vector(q_measured, self.n, "q_measured [rad]")  # raises, saying why
        if self._reader is not None:
            q, v = self._reader.read(q)
        elif v_measured is not None:
            v = as_vector(v_measured, self.n, "v_measured [rad/s]")
        else:
            previous = self._previous
            v = self._zero if previous is None else (q - previous) / self.period
            self._previous = q
        tau = as_torque(self.controller.torque(t, q, v), self.controller, t, self.n)
        if not math.isfinite(sum(tau.tolist())):
            raise InvalidInputError(
                f"controller {controller_label(self.controller)} returned the non-finite torque "
                f"{tau.tolist()} [N m] at t = {t:.6g} s")
        if self.delay:
            commands = self._commands
            commands.append(tau)
            if len(commands) <= self.delay:
                return np.zeros(self.n)
            tau = commands.popleft()
        limit = self.limit
        if limit is None or self._inside(tau):
            return tau
        return np.minimum(np.maximum(tau, -limit), limit)

    def _inside(self, tau: np.ndarray) -> bool:
        """Whether every torque is within the smallest limit (no clipping needed)."""
        values = tau.tolist()
        return -self._bound <= min(values) and max(values) <= self._bound
