r"""Minimum-jerk trajectories (Flash & Hogan 1985), single segments and via-point paths.

A rest-to-rest minimum-jerk segment from ``x_0`` to ``x_0 + D`` of duration ``T``:

.. math::

    x(t) = x_0 + D s(w),\quad s(w) = 10 w^3 - 15 w^4 + 6 w^5,\quad w = t / T

with analytic velocity ``D s'(w) / T`` and acceleration ``D s''(w) / T^2``. Before the
start the trajectory holds the start, after the end it holds the goal, at rest.

A trajectory lives in task space (endpoint positions [m], the default) or in joint space
(motor angles [rad]); controllers turn a task-space trajectory into joint references
through the robot's inverse kinematics and Jacobians.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_finite_float, as_positive_float, as_vector
from ..exceptions import InvalidInputError
from .reference import TrajectorySample

__all__ = ["MinimumJerkPath", "minimum_jerk", "minimum_jerk_path"]

#: A minimum-jerk polynomial runs in task or joint space (in tree space it would leave
#: the loop between its ends: a tree motion is a planning.TreeTrajectory).
_SPACES = ("task", "joint")


def _profile(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(w), s'(w), s''(w) of the minimum-jerk profile, held constant outside [0, 1]."""
    w = np.clip(w, 0.0, 1.0)
    w2 = w * w
    s = w2 * w * (10.0 - 15.0 * w + 6.0 * w2)
    ds = 30.0 * w2 * (1.0 - 2.0 * w + w2)
    dds = 60.0 * w * (1.0 - 3.0 * w + 2.0 * w2)
    return s, ds, dds


@dataclass(frozen=True)
class MinimumJerkPath:
    """A path through via points, each segment a rest-to-rest minimum-jerk motion.

    Attributes:
        points: Via points [m] (task space) or [rad] (joint space), shape (k + 1, n):
            start, intermediate points, goal.
        durations: Duration of each of the k segments in [s].
        space: ``"task"`` (endpoint positions [m]) or ``"joint"`` (motor angles [rad]).
        start_time: Time at which the first segment starts in [s].
    """

    points: np.ndarray
    durations: np.ndarray
    space: str = "task"
    start_time: float = 0.0
    _knots: np.ndarray = field(init=False, repr=False, compare=False)
    _knot_list: list = field(init=False, repr=False, compare=False)
    _point_list: list = field(init=False, repr=False, compare=False)
    _delta_list: list = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            points = np.array(self.points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"points must be numeric, got {self.points!r}") from exc
        if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] < 1:
            raise InvalidInputError(
                f"points must have shape (k + 1, n) with k >= 1 segments, got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise InvalidInputError(f"points must be finite, got {points.tolist()}")
        try:
            durations = np.atleast_1d(np.array(self.durations, dtype=float))
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"durations must be numbers [s], one per segment, got {self.durations!r}") from exc
        if durations.shape != (points.shape[0] - 1,):
            raise InvalidInputError(
                f"durations must have one entry per segment ({points.shape[0] - 1}), "
                f"got shape {durations.shape}")
        for k, d in enumerate(durations):
            as_positive_float(d, f"durations[{k}] [s]")
        if self.space not in _SPACES:
            raise InvalidInputError(f"unknown space {self.space!r}; valid spaces: {list(_SPACES)}")
        start_time = as_finite_float(self.start_time, "start_time [s]")
        points.setflags(write=False)
        durations.setflags(write=False)
        knots = start_time + np.concatenate(([0.0], np.cumsum(durations)))
        knots.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "start_time", start_time)
        object.__setattr__(self, "_knots", knots)
        # The same as floats, for a scalar time's closed-form evaluation (sample_at).
        object.__setattr__(self, "_knot_list", knots.tolist())
        object.__setattr__(self, "_point_list", points.tolist())
        object.__setattr__(self, "_delta_list", (points[1:] - points[:-1]).tolist())

    @property
    def start(self) -> np.ndarray:
        """First point of the path."""
        return self.points[0]

    @property
    def goal(self) -> np.ndarray:
        """Last point of the path."""
        return self.points[-1]

    @property
    def duration(self) -> float:
        """Total duration in [s]."""
        return float(self._knots[-1] - self.start_time)

    @property
    def end_time(self) -> float:
        """Time at which the goal is reached in [s]."""
        return float(self._knots[-1])

    @property
    def dim(self) -> int:
        """Dimension n of the points."""
        return int(self.points.shape[1])

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """Positions, velocities and accelerations at time(s) ``t`` [s].

        Args:
            t: A scalar time or an array of N times [s].

        Returns:
            A :class:`TrajectorySample` with arrays of shape (n,) or (N, n).

        Raises:
            InvalidInputError: If a time is not a finite number.
        """
        if type(t) is float and math.isfinite(t):
            return self.sample_at(t)
        try:
            times = np.asarray(t, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"sample times must be numbers [s], got {t!r}") from exc
        scalar = times.ndim == 0
        times = np.atleast_1d(times)
        if not np.all(np.isfinite(times)):
            raise InvalidInputError(
                f"sample times must be finite, got {times[~np.isfinite(times)].tolist()}")
        seg = np.clip(np.searchsorted(self._knots, times, side="right") - 1, 0,
                      len(self.durations) - 1)
        duration = self.durations[seg]
        w = (times - self._knots[seg]) / duration
        s, ds, dds = _profile(w)
        delta = self.points[seg + 1] - self.points[seg]
        pos = self.points[seg] + delta * s[:, None]
        vel = delta * (ds / duration)[:, None]
        acc = delta * (dds / duration**2)[:, None]
        if scalar:
            return TrajectorySample(pos[0], vel[0], acc[0])
        return TrajectorySample(pos, vel, acc)


    def sample_at(self, t: float) -> TrajectorySample:
        """:meth:`sample` at one finite time t [s], in closed form on floats (a few µs)."""
        position, velocity, acceleration = self.values_at(t)
        return TrajectorySample(np.array(position), np.array(velocity), np.array(acceleration))

    def values_at(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """Position, velocity and acceleration at one finite time t [s], as lists of floats."""
        knots = self._knot_list
        seg = min(max(bisect_right(knots, t) - 1, 0), len(knots) - 2)
        duration = knots[seg + 1] - knots[seg]
        w = min(max((t - knots[seg]) / duration, 0.0), 1.0)
        w2 = w * w
        s = w2 * w * (10.0 - 15.0 * w + 6.0 * w2)
        ds = 30.0 * w2 * (1.0 - 2.0 * w + w2) / duration
        dds = 60.0 * w * (1.0 - 3.0 * w + 2.0 * w2) / (duration * duration)
        a, delta = self._point_list[seg], self._delta_list[seg]
        return ([ai + d * s for ai, d in zip(a, delta, strict=True)], [d * ds for d in delta],
                [d * dds for d in delta])


def minimum_jerk(start, goal, duration: float, *, space: str = "task",
                 start_time: float = 0.0) -> MinimumJerkPath:
    """A rest-to-rest minimum-jerk trajectory from ``start`` to ``goal``.

    Args:
        start: Start point, shape (n,): endpoint [m] (task space) or motor angles [rad].
        goal: Goal point, shape (n,).
        duration: Duration T in [s].
        space: ``"task"`` or ``"joint"``.
        start_time: Time at which the motion starts in [s].

    Returns:
        A one-segment :class:`MinimumJerkPath`.

    Raises:
        InvalidInputError: If ``start`` is not finite numbers of shape (n,), ``goal`` not
            of the same shape, ``duration`` not > 0, ``space`` unknown or ``start_time``
            not a finite number.

    Example:
        >>> traj = minimum_jerk([0.273, 0.273], [0.073, 0.173], 2.0)
        >>> traj.sample(1.0).velocity  # peak speed 1.875 |D| / T at T / 2
        array([-0.1875 , -0.09375])
    """
    given = start
    try:
        start = np.atleast_1d(np.asarray(start, dtype=float))
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"start must be a point: finite numbers, shape (n,), got {given!r}") from exc
    if start.ndim != 1:
        raise InvalidInputError(f"start must have shape (n,), got shape {start.shape}")
    if not np.all(np.isfinite(start)):  # None reads as [nan]
        raise InvalidInputError(
            f"start must be a point: finite numbers, shape (n,), got {given!r}")
    if goal is None:  # as_vector would read it as [nan], of shape (1,)
        raise InvalidInputError(
            f"goal must be a point of shape ({start.shape[0]},) like start, got None")
    goal = as_vector(goal if np.ndim(goal) else [goal], start.shape[0], "goal")
    return MinimumJerkPath(np.stack([start, goal]),
                           np.array([as_positive_float(duration, "duration [s]")]),
                           space=space, start_time=start_time)


def minimum_jerk_path(points, durations, *, space: str = "task",
                      start_time: float = 0.0) -> MinimumJerkPath:
    """A via-point path: one rest-to-rest minimum-jerk segment between consecutive points.

    Args:
        points: Points, shape (k + 1, n).
        durations: Segment durations [s], shape (k,).
        space: ``"task"`` or ``"joint"``.
        start_time: Time at which the motion starts in [s].
    """
    return MinimumJerkPath(points, durations, space=space, start_time=start_time)
