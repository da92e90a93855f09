"""Pick-and-place cycles: up, across, down and back, time-optimal with blended corners.

The industry's benchmark shape (the "Adept cycle") is 25 mm up, 305 mm across and 25 mm
down, then back the same way. :func:`pick_and_place` plans both legs with
:func:`~pinfivebar.planning.time_optimal` (the robot stops at the pick and at the place)
and, unless a blend radius is given, searches the radius of the corner blends for the
shortest cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_positive_float, as_vector
from ..control.reference import TrajectorySample
from ..exceptions import InfeasibleError, InvalidInputError
from .path import Path
from .time_optimal import DEFAULT_GRID, TimedPath, time_optimal

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["ADEPT_CYCLE", "Cycle", "pick_and_place"]

#: The benchmark cycle's (height, across) [m]: 25 mm up, 305 mm across, 25 mm down.
ADEPT_CYCLE = (0.025, 0.305)


@dataclass(frozen=True)
class Cycle:
    """A pick-and-place cycle: the outbound leg (start to goal) and the way back.

    It implements the reference protocol (the back leg starts when the outbound one
    ends), so a controller can follow the whole cycle.

    Attributes:
        outbound: Start -> up -> across -> down to the goal (with the payload, if any).
        inbound: Goal -> up -> across -> down to the start (without it).
        blend: Blend radius of the corners [m].
        searched: Blend radii tried by the search [m] and their cycle times [s] (timed on
            the search's coarser grid), shape (k, 2); empty when the radius was given.
    """

    outbound: TimedPath
    inbound: TimedPath
    blend: float
    searched: np.ndarray

    @property
    def cycle_time(self) -> float:
        """Time of the whole cycle, out and back [s]."""
        return self.outbound.duration + self.inbound.duration

    @property
    def space(self) -> str:
        """``"task"``: the endpoint [m]."""
        return "task"

    @property
    def start_time(self) -> float:
        """Start of the cycle [s]."""
        return self.outbound.start_time

    @property
    def end_time(self) -> float:
        """End of the cycle [s]."""
        return self.inbound.end_time

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """Endpoint positions [m], velocities [m/s] and accelerations [m/s^2] at t [s]."""
        scalar = np.ndim(t) == 0
        times = np.atleast_1d(np.asarray(t, dtype=float))
        out, back = self.outbound.sample(times), self.inbound.sample(times)
        second = (times >= self.inbound.start_time)[:, None]
        pieces = [np.where(second, b, a) for a, b in zip(out, back, strict=True)]
        if scalar:
            return TrajectorySample(pieces[0][0], pieces[1][0], pieces[2][0])
        return TrajectorySample(*pieces)


def _corners(start: np.ndarray, goal: np.ndarray, height: float, up: np.ndarray
             ) -> np.ndarray:
    """The four points of a leg: start, above it, above the goal, the goal."""
    return np.array([start, start + height * up, goal + height * up, goal])


def pick_and_place(robot: Robot, start, goal, height: float, *, blend: float | None = None,
                   up=None, torque_limit=None, speed_limit=None, acceleration_limit=None,
                   payload: float | None = None, grid: int = DEFAULT_GRID,
                   start_time: float = 0.0) -> Cycle:
    """The time-optimal pick-and-place cycle between two endpoint positions.

    Each leg goes ``height`` up (along ``up``), across, and ``height`` down, its two
    corners blended with radius ``blend``; the robot stops at the pick (``start``) and
    at the place (``goal``). The payload is carried on the outbound leg only.

    Args:
        robot: A five-bar.
        start: Pick position [m], shape (2,).
        goal: Place position [m], shape (2,).
        height: Height of the lift [m] (> 0).
        blend: Corner blend radius [m], in (0, min(height, across / 2)]; None searches it
            for the shortest cycle (bounded golden-section search, to 1 % of the range,
            each radius timed on a grid half as fine as ``grid``).
        up: Unit direction of "up" in the plane; default against gravity when gravity lies
            in the plane, else +y.
        torque_limit: Per-motor torque limits [N m]; default the robot's.
        speed_limit: Per-motor speed limits [rad/s]; default the robot's.
        acceleration_limit: Endpoint acceleration limit per axis [m/s^2]; None: none.
        payload: Mass carried from start to goal [kg]; None: none.
        grid: Grid intervals per rest-to-rest piece.
        start_time: Start of the cycle [s].

    Returns:
        The :class:`Cycle` (its ``cycle_time`` [s]).

    Raises:
        InvalidInputError: On bad arguments (a blend radius out of its range included).
        InfeasibleError: If a leg cannot be made within the limits.
    """
    if not robot.is_closed:
        raise InvalidInputError("pick_and_place needs a five-bar (a robot with a loop closure)")
    start = as_vector(start, 2, "start [m]")
    goal = as_vector(goal, 2, "goal [m]")
    height = as_positive_float(height, "height [m]")
    if up is None:
        g = np.asarray(robot.model.gravity.linear, dtype=float)[:2]
        up = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 1.0])
    up = as_vector(up, 2, "up")
    if not math.isclose(float(np.linalg.norm(up)), 1.0, rel_tol=1e-9):
        raise InvalidInputError(f"up must be a unit vector, got {up.tolist()}")
    across = float(np.linalg.norm(goal - start))
    if across == 0.0:
        raise InvalidInputError(f"start and goal must differ, got {start.tolist()} twice")
    largest = min(height, 0.5 * across)
    limits = dict(torque_limit=torque_limit, speed_limit=speed_limit,
                  acceleration_limit=acceleration_limit)

    def legs(radius: float, n_grid: int = grid) -> tuple[TimedPath, TimedPath]:
        out = time_optimal(robot, Path.through(_corners(start, goal, height, up), blend=radius),
                           payload=payload, start_time=start_time, grid=n_grid, **limits)
        back = time_optimal(robot, Path.through(_corners(goal, start, height, up),
                                                blend=radius),
                            start_time=out.end_time, grid=n_grid, **limits)
        return out, back

    if blend is not None:
        radius = as_positive_float(blend, "blend [m]")
        if radius > largest:
            raise InvalidInputError(
                f"blend must be <= min(height, across / 2) = {largest:.6g} m, got {blend!r}")
        out, back = legs(radius)
        return Cycle(out, back, radius, np.empty((0, 2)))
    tried: dict[float, float] = {}

    def cycle_time(radius: float) -> float:
        if radius not in tried:
            try:  # the search on a grid half as fine; the radius found is timed on grid
                out, back = legs(radius, max(10, grid // 2))
                tried[radius] = out.duration + back.duration
            except InfeasibleError:
                tried[radius] = math.inf
        return tried[radius]

    # Golden-section search on [lo, hi], then the ends (the best is often the largest).
    lo, hi = 0.02 * largest, largest
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    while hi - lo > 0.01 * largest:
        if cycle_time(a) <= cycle_time(b):
            hi, b = b, a
            a = hi - ratio * (hi - lo)
        else:
            lo, a = a, b
            b = lo + ratio * (hi - lo)
    for r in (0.02 * largest, largest, 0.5 * (lo + hi)):
        cycle_time(r)
    best = min(tried, key=lambda r: tried[r])
    if not math.isfinite(tried[best]):
        raise InfeasibleError(
            f"no blend radius in [{0.02 * largest:.6g}, {largest:.6g}] m gives a feasible "
            "cycle within the limits")
    out, back = legs(best)
    searched = np.array(sorted(tried.items()))
    return Cycle(out, back, best, searched)
