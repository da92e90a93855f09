"""The reference protocol: what a controller follows.

A reference is any object with

- ``space``: ``"task"`` (endpoint positions [m]), ``"joint"`` (motor angles [rad]) or
  ``"tree"`` (the angles of every joint of the tree, passive ones included [rad]: a
  motion that may cross a type 2 singularity, where motor coordinates break down);
- ``start_time`` and ``end_time`` [s]: the motion's span (before it the reference holds
  its start, after it its goal, or whatever it defines there);
- ``sample(t)``: a :class:`TrajectorySample` of positions, velocities and accelerations
  at a scalar time (arrays of shape (n,)) or at an array of N times (shape (N, n)).

:class:`~pinfivebar.MinimumJerkPath` implements it, and so do the timed paths of
:mod:`pinfivebar.planning` and its tree trajectories (``TreeTrajectory``); controllers
accept any object that does
(:func:`check_reference` says what is missing).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from ..exceptions import InvalidInputError

__all__ = ["REFERENCE_SPACES", "Reference", "TrajectorySample", "check_reference"]

#: The spaces a reference may live in.
REFERENCE_SPACES = ("task", "joint", "tree")


class TrajectorySample(NamedTuple):
    """Positions, velocities and accelerations of a trajectory at one or more times.

    For a scalar time each array has shape (n,); for N times, shape (N, n).

    Attributes:
        position: Position [m] (task space) or [rad] (joint space).
        velocity: Velocity [m/s] or [rad/s].
        acceleration: Acceleration [m/s^2] or [rad/s^2].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@runtime_checkable
class Reference(Protocol):
    """What a controller follows (see the module docstring).

    Attributes:
        space: ``"task"`` (endpoint [m]), ``"joint"`` (motor angles [rad]) or ``"tree"``
            (every joint of the tree [rad]).
        start_time: Time at which the motion starts [s].
        end_time: Time at which it ends [s] (>= ``start_time``).
    """

    @property
    def space(self) -> str:
        """``"task"``, ``"joint"`` or ``"tree"``."""
        ...

    @property
    def start_time(self) -> float:
        """Start of the motion [s]."""
        ...

    @property
    def end_time(self) -> float:
        """End of the motion [s]."""
        ...

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """Positions, velocities and accelerations at time(s) ``t`` [s]."""
        ...


def check_reference(reference: object, name: str = "reference") -> int:
    """Check that an object implements the reference protocol.

    Args:
        reference: The object to check.
        name: Its name in error messages.

    Returns:
        The dimension n of its positions.

    Raises:
        InvalidInputError: If an attribute is missing or invalid, naming it and the value.
    """
    missing = [attr for attr in ("space", "start_time", "end_time", "sample")
               if not hasattr(reference, attr)]
    if missing:
        raise InvalidInputError(
            f"{name} must implement the reference protocol (space, start_time, end_time, "
            f"sample(t)), e.g. a MinimumJerkPath or a planning.TimedPath; "
            f"{type(reference).__name__} lacks {missing}")
    space = reference.space  # type: ignore[attr-defined]
    if space not in REFERENCE_SPACES:
        raise InvalidInputError(
            f"{name}.space must be one of {list(REFERENCE_SPACES)}, got {space!r}")
    times = []
    for attr in ("start_time", "end_time"):
        value = getattr(reference, attr)
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        if not math.isfinite(value):
            raise InvalidInputError(
                f"{name}.{attr} must be a finite time [s], got {getattr(reference, attr)!r}")
        times.append(value)
    if times[1] < times[0]:
        raise InvalidInputError(
            f"{name}.end_time ({times[1]} s) is before its start_time ({times[0]} s)")
    sampler = reference.sample  # type: ignore[attr-defined]
    if not callable(sampler):
        raise InvalidInputError(f"{name}.sample must be callable, got {sampler!r}")
    sample = sampler(times[0])
    try:
        position, velocity, acceleration = (np.asarray(a, dtype=float) for a in sample)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{name}.sample(t) must return (position, velocity, acceleration) arrays, got "
            f"{sample!r}") from exc
    if position.ndim != 1 or position.size < 1 or velocity.shape != position.shape \
            or acceleration.shape != position.shape:
        raise InvalidInputError(
            f"{name}.sample(t) at a scalar time must return three arrays of one shape (n,), "
            f"got shapes {position.shape}, {velocity.shape}, {acceleration.shape}")
    return int(position.shape[0])
