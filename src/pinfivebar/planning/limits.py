"""Per-motor limits given as a scalar or a vector (private to the planners)."""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInputError

__all__ = ["as_limit"]


def as_limit(value: object, n: int, name: str, unit: str,
             default: np.ndarray | None = None, per: str = "motor") -> np.ndarray:
    """A limit as a float vector of shape (n,): each entry > 0, ``inf`` for none.

    Args:
        value: A scalar (every entry), a vector of n numbers, or None for ``default``.
        n: Number of entries.
        name: Name of the argument, for error messages.
        unit: Its unit, for error messages.
        default: The robot's own limits, used when ``value`` is None; entries of 0 or less
            mean none (``inf``), as in ``simulate``.
        per: What one entry is for ("motor", "axis"), for error messages.

    Raises:
        InvalidInputError: If the value is not numeric, of another shape, NaN or <= 0.
    """
    if value is None and default is not None:
        limits = np.asarray(default, dtype=float)
        return np.where(limits > 0.0, limits, np.inf)
    valid = (f"{name} must be > 0 [{unit}] (inf: none), one number or one per {per} "
             f"({n}), got {value!r}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(valid) from exc
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,) or np.any(np.isnan(array)) or np.any(array <= 0):
        raise InvalidInputError(valid)
    return array
