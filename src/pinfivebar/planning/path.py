r"""Geometric paths ``x(s)`` through via points, with no time: lines and quintic blends.

A path runs through via points ``P_0 ... P_k`` in task space (endpoint positions [m]) or
joint space (motor angles [rad]). Between via points it follows straight segments
parametrised by arc length (Euclidean in joint space too), so ``|dx/ds| = 1`` on them.
At an interior via point with blend radius ``r > 0``, incoming unit direction ``u_1`` and
outgoing ``u_2``, the path leaves the incoming line at ``P_i - r u_1`` and joins the
outgoing one at ``P_i + r u_2`` through a quintic Hermite blend ``B(sigma)``,
``sigma = (s - s_0) / L`` in [0, 1]:

.. math::

    B(\sigma) = B_0 + L u_1 h_1(\sigma) + L u_2 h_4(\sigma) + (B_1 - B_0) h_5(\sigma)

with ``h_1 = sigma - 6 sigma^3 + 8 sigma^4 - 3 sigma^5``,
``h_4 = -4 sigma^3 + 7 sigma^4 - 3 sigma^5`` and ``h_5 = 10 sigma^3 - 15 sigma^4 + 6 sigma^5``.
It matches position, ``dx/ds`` (``u_1`` and ``u_2``) and ``d2x/ds2`` (zero, as on the
lines) at both ends, so ``x(s)`` is C2 and its curvature continuous across every
junction. ``L`` is the blend's parameter length: the arc length of the blend curve, which
itself depends on ``L``, found by fixed-point iteration ``L <- int_0^1 |B'(sigma; L)|
dsigma`` with 32-point Gauss-Legendre quadrature (accurate to ~1e-15 for turns up to 179
degrees), started from the circular arc tangent at both ends. The map is a contraction
(its Lipschitz constant is at most ``int |h_1'| + |h_4'| ~ 0.79``); about 20 iterations
reach 1e-13 at a right-angle corner. On the blend ``|dx/ds|`` then stays within 0.2 % of
1 at a right angle, 4 % at 135 degrees.

An interior via point with blend 0 where the direction changes is a *stop*: the path is
not C1 there and a motion along it must come to rest (:attr:`Path.stops`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..exceptions import InvalidInputError

__all__ = ["Path", "PathSample"]

_SPACES = ("task", "joint")
#: Two unit directions closer than this are equal (collinear) or opposite (a reversal) [-].
_DIRECTION_TOL = 1e-9
#: Relative tolerance [-] on radii against segment lengths and on s against the range of s.
_REL_TOL = 1e-12
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(32)
_GL_NODES = 0.5 * (_GL_NODES + 1.0)
_GL_WEIGHTS = 0.5 * _GL_WEIGHTS


class PathSample(NamedTuple):
    """Position and its first two derivatives along a path at one or more values of s.

    For a scalar ``s`` each array has shape (n,); for an array of N values, (N, n).

    Attributes:
        position: Position x(s) [m] (task space) or [rad] (joint space).
        first: Derivative dx/ds [-] (a unit vector on the straight segments).
        second: Second derivative d2x/ds2 [1/m] (task space) or [1/rad] (joint space).
    """

    position: np.ndarray
    first: np.ndarray
    second: np.ndarray


def _basis(t: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Derivative ``order`` (0, 1, 2) of the Hermite basis h_1, h_4, h_5 at ``t`` [-]."""
    if order == 0:
        return (t * (1.0 + t * t * (-6.0 + t * (8.0 - 3.0 * t))),
                t ** 3 * (-4.0 + t * (7.0 - 3.0 * t)),
                t ** 3 * (10.0 + t * (-15.0 + 6.0 * t)))
    if order == 1:
        return (1.0 + t * t * (-18.0 + t * (32.0 - 15.0 * t)),
                t * t * (-12.0 + t * (28.0 - 15.0 * t)),
                t * t * (30.0 + t * (-60.0 + 30.0 * t)))
    return (t * (-36.0 + t * (96.0 - 60.0 * t)),
            t * (-24.0 + t * (84.0 - 60.0 * t)),
            t * (60.0 + t * (-180.0 + 120.0 * t)))


def _blend_length(chord: np.ndarray, u1: np.ndarray, u2: np.ndarray, radius: float) -> float:
    """Parameter length L of a blend [m] or [rad]: the fixed point L = arc length(L)."""
    d1, d4, d5 = _basis(_GL_NODES, 1)
    turn = math.acos(min(1.0, max(-1.0, float(u1 @ u2))))
    # Start from the circular arc tangent to both lines at the blend's ends.
    length = 2.0 * radius if turn < 1e-6 else radius * turn / math.tan(0.5 * turn)
    for _ in range(100):
        velocity = np.outer(d5, chord) + length * (np.outer(d1, u1) + np.outer(d4, u2))
        new = float(_GL_WEIGHTS @ np.linalg.norm(velocity, axis=1))
        done = abs(new - length) <= 1e-13 * new
        length = new
        if done:
            break
    return length


def _points(value: Any) -> np.ndarray:
    """Via points as a finite float array of shape (k + 1, n), k >= 1, n >= 1."""
    try:
        points = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"points must be numeric, got {value!r}") from exc
    if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] < 1:
        raise InvalidInputError("points must have shape (k + 1, n) with k >= 1 segments and "
                                f"n >= 1 coordinates, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise InvalidInputError(f"points must be finite, got {points.tolist()}")
    return points


def _blends(value: Any, count: int) -> np.ndarray:
    """Blend radii: a scalar for every interior point or one per interior point, >= 0."""
    try:
        blends = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"blend radii must be numbers, got {value!r}") from exc
    if blends.ndim == 0:
        blends = np.full(count, float(blends))
    if blends.shape != (count,):
        raise InvalidInputError(f"blends must be a scalar or have one radius per interior via "
                                f"point ({count}), got shape {blends.shape}")
    bad = [(i + 1, r) for i, r in enumerate(blends.tolist()) if not (math.isfinite(r) and r >= 0)]
    if bad:
        raise InvalidInputError(f"blend radius {bad[0][1]} at via point {bad[0][0]} must be "
                                "finite and >= 0 [m] or [rad]")
    return blends


@dataclass(frozen=True)
class Path:
    """A geometric path x(s), s in [0, length], in task space [m] or joint space [rad].

    Straight segments join the via points; a blend radius r > 0 at an interior point
    replaces its corner by a quintic Hermite blend from ``P_i - r u_1`` to ``P_i + r u_2``
    (see the module's documentation). s is the arc length on the segments.

    Attributes:
        points: Via points [m] (task space) or [rad] (joint space), shape (k + 1, n):
            start, interior points, goal. Stored as a read-only copy.
        blends: Blend radius at each interior via point [m] or [rad], shape (k - 1,)
            (a scalar applies to every one); 0 keeps the corner.
        space: ``"task"`` (endpoint positions (x, y) [m]) or ``"joint"`` (motor angles
            [rad]).
    """

    points: np.ndarray
    blends: np.ndarray
    space: str = "task"
    _breaks: np.ndarray = field(init=False, repr=False, compare=False)
    _start: np.ndarray = field(init=False, repr=False, compare=False)
    _end: np.ndarray = field(init=False, repr=False, compare=False)
    _u1: np.ndarray = field(init=False, repr=False, compare=False)
    _u2: np.ndarray = field(init=False, repr=False, compare=False)
    _is_blend: np.ndarray = field(init=False, repr=False, compare=False)
    _stops: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        points = _points(self.points)
        if not isinstance(self.space, str) or self.space not in _SPACES:
            raise InvalidInputError(f"unknown space {self.space!r}; valid spaces: {list(_SPACES)}")
        k, n = points.shape[0] - 1, points.shape[1]
        if self.space == "task" and n != 2:
            raise InvalidInputError(f"task-space points are endpoint positions (x, y) [m] with "
                                    f"n = 2 coordinates, got n = {n}; use space='joint' for "
                                    "motor angles")
        steps = np.diff(points, axis=0)
        lengths = np.linalg.norm(steps, axis=1)
        if np.any(lengths == 0.0):
            j = int(np.flatnonzero(lengths == 0.0)[0])
            raise InvalidInputError(f"via points {j} and {j + 1} are equal "
                                    f"({points[j].tolist()}): a segment has zero length")
        directions = steps / lengths[:, None]
        blends = _blends(self.blends, k - 1)
        radius = np.concatenate(([0.0], blends, [0.0]))  # radius[i] at via point i
        for i in range(1, k):
            u1, u2 = directions[i - 1], directions[i]
            if radius[i] > 0 and np.linalg.norm(u1 + u2) <= _DIRECTION_TOL:
                raise InvalidInputError(
                    f"via point {i} ({points[i].tolist()}) reverses the direction, where a "
                    f"blend cannot turn back: got blend {radius[i]}, use blend 0 there (the "
                    "motion stops)")
            allowed = min(lengths[i - 1] - radius[i - 1], lengths[i] - radius[i + 1])
            if radius[i] > allowed + _REL_TOL * max(lengths[i - 1], lengths[i]):
                raise InvalidInputError(
                    f"blend radius {radius[i]} at via point {i} ({points[i].tolist()}) overruns "
                    f"segment {i - 1} (length {lengths[i - 1]}) or segment {i} (length "
                    f"{lengths[i]}), counting the blends of the neighbouring via points "
                    f"{radius[i - 1]} and {radius[i + 1]}: the largest radius allowed there is "
                    f"{max(allowed, 0.0)}")
        pieces: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]] = []
        stops: list[float] = []
        s = 0.0
        for j in range(k):
            u = directions[j]
            a = points[j] + radius[j] * u
            b = points[j + 1] - radius[j + 1] * u
            line = lengths[j] - radius[j] - radius[j + 1]
            if line > _REL_TOL * lengths[j]:
                pieces.append((line, a, b, u, u, False))
                s += line
            if j + 1 == k:
                break
            u_next = directions[j + 1]
            if radius[j + 1] > 0:
                end = points[j + 1] + radius[j + 1] * u_next
                blend = _blend_length(end - b, u, u_next, float(radius[j + 1]))
                pieces.append((blend, b, end, u, u_next, True))
                s += blend
            elif np.linalg.norm(u_next - u) > _DIRECTION_TOL:
                stops.append(s)
        breaks = np.concatenate(([0.0], np.cumsum([p[0] for p in pieces])))
        derived = {"_breaks": breaks, "_start": np.array([p[1] for p in pieces]),
                   "_end": np.array([p[2] for p in pieces]),
                   "_u1": np.array([p[3] for p in pieces]),
                   "_u2": np.array([p[4] for p in pieces]),
                   "_is_blend": np.array([p[5] for p in pieces]),
                   "_stops": np.array(stops, dtype=float), "points": points, "blends": blends}
        for name, value in derived.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def line(cls, start: Any, goal: Any, *, space: str = "task") -> Path:
        """A straight path from ``start`` to ``goal``.

        Args:
            start: First point [m] (task space) or [rad] (joint space), shape (n,).
            goal: Last point [m] or [rad], shape (n,).
            space: ``"task"`` or ``"joint"``.

        Raises:
            InvalidInputError: On non-finite or equal points, or an unknown space.
        """
        return cls.through([start, goal], space=space)

    @classmethod
    def through(cls, points: Any, *, blend: Any = 0.0, space: str = "task") -> Path:
        """A path through via points, its corners blended with radius ``blend``.

        Args:
            points: Via points [m] (task space) or [rad] (joint space), shape (k + 1, n).
            blend: Blend radius [m] or [rad]: one for every interior via point, or an
                array of one radius per interior via point (shape (k - 1,)).
            space: ``"task"`` or ``"joint"``.

        Raises:
            InvalidInputError: On invalid points, space or radii (see :class:`Path`).
        """
        return cls(points, blend, space)

    @property
    def length(self) -> float:
        """Parameter range of the path [m] or [rad]: s runs from 0 to this length."""
        return float(self._breaks[-1])

    @property
    def dim(self) -> int:
        """Number of coordinates n of a point."""
        return int(self.points.shape[1])

    @property
    def start(self) -> np.ndarray:
        """First point of the path [m] or [rad] (a new array)."""
        return self.points[0].copy()

    @property
    def goal(self) -> np.ndarray:
        """Last point of the path [m] or [rad] (a new array)."""
        return self.points[-1].copy()

    @property
    def stops(self) -> np.ndarray:
        """Values of s [m] or [rad] of the corners without a blend, where a motion must rest.

        These are the interior via points with blend 0 where the direction changes (the
        path is not C1 there); empty for a smooth path.
        """
        return self._stops.copy()

    @property
    def breakpoints(self) -> np.ndarray:
        """Values of s [m] or [rad] where the pieces (segments, blends) meet, with 0 and length."""
        return self._breaks.copy()

    def sample(self, s: Any) -> PathSample:
        """Position and the first two derivatives with respect to s at ``s``.

        Args:
            s: Path parameter [m] (task space) or [rad] (joint space), a scalar or an
                array, in [0, length].

        Returns:
            The sample; each array has shape ``np.shape(s) + (n,)``.

        Raises:
            InvalidInputError: If ``s`` is not numeric, not finite or outside [0, length].
        """
        try:
            values = np.array(s, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"s must be numeric [m] or [rad], got {s!r}") from exc
        flat = values.ravel()
        if not np.all(np.isfinite(flat)):
            raise InvalidInputError(f"s must be finite, got {flat[~np.isfinite(flat)][0]}")
        slack = _REL_TOL * self.length
        outside = (flat < -slack) | (flat > self.length + slack)
        if np.any(outside):
            raise InvalidInputError(f"s = {flat[outside][0]} is outside the path's range "
                                    f"[0, {self.length}]")
        flat = np.clip(flat, 0.0, self.length)
        piece = np.clip(np.searchsorted(self._breaks, flat, side="right") - 1,
                        0, len(self._is_blend) - 1)
        s0 = self._breaks[piece]
        span = (self._breaks[piece + 1] - s0)[:, None]
        p0, p1 = self._start[piece], self._end[piece]
        u1, u2 = self._u1[piece], self._u2[piece]
        chord = (p1 - p0) / span
        t = (flat - s0) / span[:, 0]
        h1, h4, h5 = (h[:, None] for h in _basis(t, 0))
        d1, d4, d5 = (h[:, None] for h in _basis(t, 1))
        c1, c4, c5 = (h[:, None] for h in _basis(t, 2))
        blend = self._is_blend[piece][:, None]
        # Written so that both ends of a piece are met exactly (h5 = 1, h1 = h4 = 0 at t = 1).
        position = np.where(blend, p0 * (1.0 - h5) + p1 * h5 + span * (u1 * h1 + u2 * h4),
                            p0 * (1.0 - t[:, None]) + p1 * t[:, None])
        first = np.where(blend, u1 * d1 + u2 * d4 + chord * d5, u1)
        second = np.where(blend, (u1 * c1 + u2 * c4 + chord * c5) / span, 0.0)
        shape = values.shape + (self.dim,)
        return PathSample(position.reshape(shape), first.reshape(shape), second.reshape(shape))
