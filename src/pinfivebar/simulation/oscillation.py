"""Whether a finished run was unstable: its torque command oscillates at the control rate.

A sampled loop whose gain is above its stability bound does not always blow up: the torque
saturation can hold it in a limit cycle, or the growth can be too slow to reach the speed
bound before the run ends. What all these runs share is visible in the command itself: a
stable loop's command is smooth at the scale of the control period (it follows the
reference and the slow error dynamics), an unstable loop's alternates from tick to tick
with an amplitude comparable to the whole command.

The criterion, on the commanded torques at the control ticks (before saturation), is
applied to the run up to every tick from :data:`FIRST_JUDGED_TICKS` on
(:func:`first_oscillation`; so a loop unstable for a while that recovers later, as
the inertia grows along the path, is caught) -- for a run up to a tick:

- the window is the last quarter of those ticks (at least :data:`MIN_TICKS`);
- the oscillation amplitude is the RMS of the second difference
  ``tau[k+1] - 2 tau[k] + tau[k-1]`` over the window's second half, per motor;
- the run is unstable if, for some motor, that amplitude is at least
  :data:`AMPLITUDE_RATIO` times the largest command magnitude of the run, at least
  :data:`SUSTAIN_RATIO` times the amplitude over the window's first half (not decaying),
  and the oscillation is present throughout the window: in each half, at least
  :data:`PRESENT_FRACTION` of the second differences reach a quarter of that amplitude
  (a single jump of the command, a step of its reference, is not an oscillation).

Measured on the tutorial robot: stable runs (feedback and feedforward, 1 kHz and
100 Hz, near the sampled loop's bound) stay below 0.008 of the largest command; the
saturated limit cycles at K = 0.2 and 0.3 (100 Hz) and the delayed loop at K = 0.07 reach
0.5 to 1.3.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["AMPLITUDE_RATIO", "FIRST_JUDGED_TICKS", "GROWTH_AMPLITUDE_RATIO",
           "GROWTH_SUSTAIN_RATIO", "GROWTH_WINDOWS", "MIN_TICKS", "ROUNDOFF_FLOOR", "SUSTAIN_RATIO",
           "Growth",
           "Oscillation", "command_oscillation", "first_oscillation", "growing_oscillation"]

#: Tick-rate amplitude, relative to the largest command, from which a loop is unstable.
AMPLITUDE_RATIO = 0.1
#: Second half over first half of the window: below this the oscillation is decaying.
SUSTAIN_RATIO = 0.8
#: Fraction of each half-window's second differences that must reach a quarter of the
#: amplitude (the oscillation is there throughout, not in one jump).
PRESENT_FRACTION = 0.5
#: RMS second difference of a command [N m] below which it is round-off, never a loop's
#: instability: a run whose commands are all ~1e-12 N m (a controller on a reference that
#: needs no torque) would otherwise be judged relative to that round-off.
ROUNDOFF_FLOOR = 1e-9
#: Fewest ticks in the window (shorter runs are not judged).
MIN_TICKS = 8
#: Fewest ticks of a run's beginning judged by :func:`first_oscillation` (earlier windows
#: are too short to tell a tick-rate oscillation from the smooth start of a reach).
FIRST_JUDGED_TICKS = 4 * MIN_TICKS


class Oscillation(NamedTuple):
    """A sustained tick-rate oscillation of the torque command.

    Attributes:
        motor: Index of the motor whose command oscillates most.
        amplitude: Its RMS second difference over the window's second half [N m].
        relative: That amplitude over the run's largest command magnitude [-].
        sustain: Second half over first half of the window [-].
        since: Time at which the window starts [s].
    """

    motor: int
    amplitude: float
    relative: float
    sustain: float
    since: float

    def reason(self) -> str:
        """The criterion and its numbers, in words."""
        return (f"the torque command of motor {self.motor} oscillates at the "
                f"control rate without decaying since t = {self.since:.6g} s (tick-to-tick "
                f"second difference {self.amplitude:.3g} N m RMS, {self.relative:.0%} of the "
                f"largest command; {self.sustain:.2f} of its level half a window before)")


def command_oscillation(times: np.ndarray, commands: np.ndarray,
                        floor: float | np.ndarray = 0.0) -> Oscillation | None:
    """Judge a run by its commands at the control ticks.

    Args:
        times: Tick times [s], shape (n,).
        commands: Commanded torques at those ticks [N m], shape (n, n_motors).
        floor: RMS of the second difference [N m] (scalar or per motor) that the noise of
            the controller's readings alone explains (a sensor's,
            :meth:`~pinfivebar.EncoderModel.command_noise`): an oscillation must exceed it.

    Returns:
        The :class:`Oscillation` if the run was unstable, else None.
    """
    n = len(commands)
    width = max(MIN_TICKS, n // 4)
    if n < width or width < MIN_TICKS:
        return None
    window = commands[n - width:]
    d2 = window[2:] - 2.0 * window[1:-1] + window[:-2]
    half = len(d2) // 2
    first = np.sqrt(np.mean(d2[:half] ** 2, axis=0))
    second = np.sqrt(np.mean(d2[half:] ** 2, axis=0))
    scale = float(np.max(np.abs(commands)))
    if not (scale > 0.0 and np.all(np.isfinite(second))):
        return None
    relative = second / scale
    sustain = np.divide(second, first, out=np.full_like(second, np.inf), where=first > 0.0)
    unstable = (relative >= AMPLITUDE_RATIO) & (sustain >= SUSTAIN_RATIO) & (second > floor)
    if np.any(unstable):
        level = 0.25 * second
        present = [np.mean(np.abs(part) >= level, axis=0) >= PRESENT_FRACTION
                   for part in (d2[:half], d2[half:])]
        unstable &= present[0] & present[1]
    if not np.any(unstable):
        return None
    motor = int(np.argmax(np.where(unstable, relative, -np.inf)))
    return Oscillation(motor, float(second[motor]), float(relative[motor]),
                       float(sustain[motor]), float(times[n - width]))


def first_oscillation(times: np.ndarray, commands: np.ndarray,
                      first: int = FIRST_JUDGED_TICKS, floor: float | np.ndarray = 0.0
                      ) -> tuple[Oscillation, int] | None:
    """The rule of :func:`command_oscillation` applied to the run up to every tick.

    The run up to tick ``end`` (``first <= end <= n``) is judged as
    ``command_oscillation(times[:end], commands[:end])`` judges it: the amplitude and
    sustain tests for every ``end`` at once (running sums: linear in the run's length),
    then the full rule on those candidates, in order. A loop that is unstable for a
    while and then recovers (an inertia that grows along the path, say) is caught too.

    Args:
        times: Tick times [s], shape (n,).
        commands: Commanded torques at those ticks [N m], shape (n, n_motors).
        first: The first prefix length judged.
        floor: As for :func:`command_oscillation` [N m].

    Returns:
        ``(oscillation, end)`` for the shortest unstable prefix, or None.
    """
    c = np.asarray(commands, dtype=float)
    n = len(c)
    first = max(first, MIN_TICKS)
    if n < first:
        return None
    d2 = c[2:] - 2.0 * c[1:-1] + c[:-2]  # d2[j]: centred on tick j + 1
    # A prefix is a candidate only if its window holds some |d2[j]| >= AMPLITUDE_RATIO x
    # the running largest command up to tick j + 2 (its mean square is at most its largest
    # term, and the scale only grows): without one in any window (j >= j0), no prefix is
    # (the usual, stable case, settled by a few array operations).
    magnitude = np.abs(c[:, 0])  # max over the motors, a column at a time (faster than
    for j in range(1, c.shape[1]):  # a reduction along the short axis)
        np.maximum(magnitude, np.abs(c[:, j]), out=magnitude)
    running = np.maximum.accumulate(magnitude)
    j0 = first - max(MIN_TICKS, first // 4)  # the first window's first d2
    if not (np.abs(d2[j0:]) >= AMPLITUDE_RATIO * running[j0 + 2:, None]).any():
        return None
    ends = np.arange(first, n + 1)
    width = np.maximum(MIN_TICKS, ends // 4)
    start = ends - width  # window [start, end)
    sums = np.vstack([np.zeros((1, c.shape[1])), np.cumsum(d2**2, axis=0)])
    count = width - 2
    half = count // 2
    # the window's second differences are d2[start .. start + count - 1]
    a, m, b = start, start + half, start + count
    first_rms = np.sqrt((sums[m] - sums[a]) / np.maximum(half, 1)[:, None])
    second_rms = np.sqrt((sums[b] - sums[m]) / (count - half)[:, None])
    scale = running[ends - 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = second_rms / scale[:, None]
        sustain = np.where(first_rms > 0.0, second_rms / first_rms, np.inf)
    unstable = ((relative >= AMPLITUDE_RATIO) & (sustain >= SUSTAIN_RATIO)
                & (scale[:, None] > 0.0) & np.isfinite(second_rms) & (second_rms > floor))
    for k in np.flatnonzero(np.any(unstable, axis=1)):  # candidates, checked in full
        end = int(ends[k])
        osc = command_oscillation(times[:end], c[:end], floor)
        if osc is not None:
            return osc, end
    return None


#: Windows a run is cut into by :func:`growing_oscillation`.
GROWTH_WINDOWS = 6
#: Last window over second window of :func:`growing_oscillation` from which an
#: oscillation is not decaying (a sustained one measures 1 to within its sampling phase).
GROWTH_SUSTAIN_RATIO = 0.95
#: RMS second difference, relative to the largest command, below which a run's command
#: is smooth (a motion's force varies by about (2 pi f T)^2 of its size per tick).
GROWTH_AMPLITUDE_RATIO = 1e-3


class Growth(NamedTuple):
    """An oscillation of the command that does not decay (a rendered environment's).

    Attributes:
        motor: Index of the motor whose command oscillates most.
        first: RMS second difference of its command in the second window [N m].
        last: The same in the last window [N m].
        since: Start of the second window [s].
        until: End of the run [s].
    """

    motor: int
    first: float
    last: float
    since: float
    until: float

    def reason(self) -> str:
        """The criterion and its numbers, in words."""
        return (f"the torque command of motor {self.motor} oscillates without decaying "
                f"(tick-to-tick second difference {self.first:.3g} N m RMS from t = "
                f"{self.since:.6g} s, {self.last:.3g} N m RMS at the end, t = "
                f"{self.until:.6g} s)")


def growing_oscillation(times: np.ndarray, commands: np.ndarray) -> Growth | None:
    """Judge a run of a controller that tracks nothing (a virtual environment).

    An environment rendered above its stable stiffness oscillates at the environment's
    own frequency, not at the control rate (:func:`first_oscillation` would not see it),
    and the oscillation grows until contact is lost and regained, a bouncing limit
    cycle. The run is cut into :data:`GROWTH_WINDOWS` windows of ticks; per motor, the
    RMS of the command's second difference ``tau[k+1] - 2 tau[k] + tau[k-1]`` in the
    second window (after the first impact) and in the last is compared. The run is
    unstable if, for some motor, the last is at least :data:`GROWTH_SUSTAIN_RATIO` times
    the second (not decaying) and at least :data:`GROWTH_AMPLITUDE_RATIO` times the
    largest command magnitude (an oscillation, not a smooth change of the force or
    round-off).

    Args:
        times: Tick times [s], shape (n,).
        commands: Commanded torques at those ticks [N m], shape (n, n_motors).

    Returns:
        The :class:`Growth`, or None if the run decays or is too short to judge (fewer
        than :data:`MIN_TICKS` ticks per window).
    """
    n = len(commands)
    size = n // GROWTH_WINDOWS
    if size < MIN_TICKS:
        return None
    d2 = commands[2:] - 2.0 * commands[1:-1] + commands[:-2]
    scale = float(np.max(np.abs(commands)))
    if not scale > 0.0:
        return None
    second = np.sqrt(np.mean(d2[size:2 * size] ** 2, axis=0))
    last = np.sqrt(np.mean(d2[-size:] ** 2, axis=0))
    grows = (last >= GROWTH_SUSTAIN_RATIO * second) & (last >= GROWTH_AMPLITUDE_RATIO * scale)
    if not np.any(grows):
        return None
    motor = int(np.argmax(np.where(grows, last, -1.0)))
    return Growth(motor, float(second[motor]), float(last[motor]), float(times[size]),
                  float(times[-1]))
