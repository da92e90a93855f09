"""Per-motor limits given as a scalar or a vector (private to the planners)."""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInputError

__all__ = ["as_limit"]


def as_limit(value: object, n: int, name: str) -> np.ndarray:
    """A limit as a float vector of shape (n,): each entry > 0, ``inf`` for none.

    Args:
        value: A scalar (every entry) or a vector of n numbers.
        n: Number of entries.
        name: Name (with the unit) for error messages.

    Raises:
        InvalidInputError: If the value is not numeric, of another shape, NaN or <= 0.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a number or {n} numbers, got {value!r}") from exc
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise InvalidInputError(
            f"{name} must be a number or {n} numbers (one per entry), got shape {array.shape}")
    if np.any(np.isnan(array)) or np.any(array <= 0):
        raise InvalidInputError(f"{name} must be > 0 (inf: no limit), got {array.tolist()}")
    return array
