r"""A trajectory of the whole tree: every joint's angle, speed and acceleration over time.

Motor coordinates are a chart of a closed robot's state that breaks down at type 2
singularities (:mod:`pinfivebar.robot.state`). A motion that crosses one, from one
assembly mode to the other, is written in *tree* coordinates instead: the angles of all
joints, passive ones included. :class:`TreeTrajectory` is such a motion, given at knots
``t_k`` by the tree configuration ``q_k`` [rad], speeds ``v_k`` [rad/s] and accelerations
``a_k`` [rad/s^2], and between knots by the quintic Hermite polynomial of each joint that
matches position, speed and acceleration at both ends (so the trajectory is C2; SciPy's
``BPoly.from_derivatives``). It
implements the reference protocol (:class:`~pinfivebar.control.Reference`) with
``space = "tree"``: ``sample(t)`` returns arrays of shape (nq,) (or (N, nq)).

The knots of a planned motion (:func:`~pinfivebar.planning.singularity_crossing`) lie on
the loop; between knots the polynomial leaves it by the interpolation error (of order
``h^6`` times the sixth derivative, nanometres at millisecond knots).

Optionally it carries the motor torques of the plan at the knots (``torque``, linear
between knots), the feed-forward a tree-state controller
(:class:`~pinfivebar.control.LQRController`) adds to its feedback.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import BPoly

from ..control.reference import TrajectorySample
from ..exceptions import InvalidInputError

if TYPE_CHECKING:
    from .crossing import CrossingReport

__all__ = ["TreeTrajectory"]


@dataclass(frozen=True)
class TreeTrajectory:
    """A tree-space reference through knots (see the module docstring).

    Before the first knot it holds the first configuration at rest, after the last the
    last one at rest.

    Attributes:
        times: Knot times [s], shape (K,), strictly increasing, K >= 2.
        q: Tree configurations at the knots [rad], shape (K, nq).
        v: Tree speeds [rad/s], shape (K, nq).
        a: Tree accelerations [rad/s^2], shape (K, nq).
        torque: Motor torques of the plan at the knots [N m], shape (K, n), or None.
        report: How a planner found it (a :class:`~pinfivebar.planning.CrossingReport`
            from :func:`~pinfivebar.planning.singularity_crossing`), or None.
    """

    times: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    torque: np.ndarray | None = None
    report: CrossingReport | None = field(default=None, compare=False)
    # The piecewise quintic and its first two derivatives (made from the knots).
    _polynomials: tuple[BPoly, BPoly, BPoly] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float)
        if times.ndim != 1 or len(times) < 2 or not np.all(np.isfinite(times)) \
                or np.any(np.diff(times) <= 0.0):
            raise InvalidInputError(
                f"times must be a finite, strictly increasing 1-D array of >= 2 knots [s], "
                f"got {np.asarray(self.times).tolist()!r}"[:300])
        arrays = {}
        for name in ("q", "v", "a"):
            value = np.array(getattr(self, name), dtype=float)
            if value.ndim != 2 or value.shape[0] != len(times) or value.shape[1] < 1:
                raise InvalidInputError(
                    f"{name} must have shape ({len(times)}, nq) (one row per knot), got "
                    f"{value.shape}")
            if not np.all(np.isfinite(value)):
                raise InvalidInputError(f"{name} must be finite")
            arrays[name] = value
        if not arrays["q"].shape == arrays["v"].shape == arrays["a"].shape:
            raise InvalidInputError(
                f"q, v and a must have one shape, got {arrays['q'].shape}, "
                f"{arrays['v'].shape}, {arrays['a'].shape}")
        torque = None
        if self.torque is not None:
            torque = np.array(self.torque, dtype=float)
            if torque.ndim != 2 or torque.shape[0] != len(times) \
                    or not np.all(np.isfinite(torque)):
                raise InvalidInputError(
                    f"torque must be finite with shape ({len(times)}, n_motors) [N m], got "
                    f"{torque.shape}")
        for value in (times, *arrays.values(), *(() if torque is None else (torque,))):
            value.setflags(write=False)
        object.__setattr__(self, "times", times)
        for name, value in arrays.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "torque", torque)
        position = BPoly.from_derivatives(times, np.stack([arrays["q"], arrays["v"],
                                                           arrays["a"]], axis=1))
        object.__setattr__(self, "_polynomials", (position, position.derivative(),
                                                  position.derivative(2)))

    @property
    def space(self) -> str:
        """``"tree"``: positions are tree configurations [rad]."""
        return "tree"

    @property
    def start_time(self) -> float:
        """Time of the first knot [s]."""
        return float(self.times[0])

    @property
    def end_time(self) -> float:
        """Time of the last knot [s]."""
        return float(self.times[-1])

    @property
    def duration(self) -> float:
        """Length of the motion [s]."""
        return self.end_time - self.start_time

    def then(self, other: TreeTrajectory, *, tolerance: float = 1e-9) -> TreeTrajectory:
        """This motion followed by ``other``, which starts where and when this one ends.

        The joined trajectory has both trajectories' knots (the shared one once, with
        ``other``'s acceleration and torque: a plan at rest there has the same state on
        both sides) and no report. Both carry torques, or the result carries none.

        Args:
            other: The next motion: its first knot at this one's last time, in its last
                configuration and speed (within ``tolerance``).
            tolerance: Largest difference of the shared knot's time [s], angles [rad] and
                speeds [rad/s].

        Raises:
            InvalidInputError: If ``other`` is not a TreeTrajectory of the same tree, or
                does not start where and when this one ends.
        """
        if not isinstance(other, TreeTrajectory) or other.q.shape[1] != self.q.shape[1]:
            raise InvalidInputError(
                f"then() joins a TreeTrajectory of the same tree ({self.q.shape[1]} angles), "
                f"got {type(other).__name__}")
        gaps = {"time [s]": abs(other.start_time - self.end_time),
                "angles [rad]": float(np.max(np.abs(other.q[0] - self.q[-1]))),
                "speeds [rad/s]": float(np.max(np.abs(other.v[0] - self.v[-1])))}
        bad = {k: v for k, v in gaps.items() if not v <= tolerance}
        if bad:
            raise InvalidInputError(
                f"the next motion must start where and when this one ends (to {tolerance:g}); "
                f"it is off by " + ", ".join(f"{v:.3g} in {k}" for k, v in bad.items()))
        torque = (None if self.torque is None or other.torque is None
                  else np.concatenate([self.torque[:-1], other.torque]))
        return TreeTrajectory(np.concatenate([self.times[:-1], other.times]),
                              np.concatenate([self.q[:-1], other.q]),
                              np.concatenate([self.v[:-1], other.v]),
                              np.concatenate([self.a[:-1], other.a]), torque)

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """Tree positions [rad], speeds [rad/s] and accelerations [rad/s^2] at time(s) t [s]."""
        scalar = np.ndim(t) == 0
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        inside = np.clip(tt, self.times[0], self.times[-1])
        position, velocity, acceleration = (p(inside) for p in self._polynomials)
        outside = inside != tt
        if outside.any():  # held at rest at the first or last configuration
            velocity[outside] = 0.0
            acceleration[outside] = 0.0
        if scalar:
            return TrajectorySample(position[0], velocity[0], acceleration[0])
        return TrajectorySample(position, velocity, acceleration)

    def feedforward(self, t: float | np.ndarray) -> np.ndarray:
        """The plan's motor torques [N m] at time(s) t [s], linear between knots.

        Raises:
            InvalidInputError: If the trajectory carries no torques.
        """
        if self.torque is None:
            raise InvalidInputError("this TreeTrajectory carries no torques (torque=None)")
        tt = np.asarray(t, dtype=float)  # linear between knots, held outside
        return np.stack([np.interp(tt, self.times, column) for column in self.torque.T],
                        axis=-1)
