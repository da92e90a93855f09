"""Argument checks shared by the modules (private)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .exceptions import InvalidInputError


def as_vector(value: Any, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of shape ``(size,)``.

    Raises:
        InvalidInputError: On a wrong shape, a non-numeric or a non-finite value.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{name} must be numeric with shape ({size},), got {value!r}") from exc
    if arr.shape != (size,):
        raise InvalidInputError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def as_finite_float(value: Any, name: str) -> float:
    """Return ``value`` as a finite Python float.

    Raises:
        InvalidInputError: On a non-numeric or non-finite value.
    """
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a finite number, got {value!r}") from exc
    if not math.isfinite(out):
        raise InvalidInputError(f"{name} must be finite, got {out}")
    return out


def as_positive_float(value: Any, name: str) -> float:
    """Return ``value`` as a finite float > 0.

    Raises:
        InvalidInputError: On a non-numeric, non-finite or non-positive value.
    """
    out = as_finite_float(value, name)
    if out <= 0.0:
        raise InvalidInputError(f"{name} must be > 0, got {out}")
    return out


def as_gain(value: Any, size: int, name: str) -> np.ndarray:
    """Return a scalar or per-joint gain as a non-negative vector of shape ``(size,)``.

    Raises:
        InvalidInputError: On a wrong shape, a non-finite or a negative gain.
    """
    if type(value) is float or type(value) is int:  # the usual scalar gain, checked cheaply
        if math.isfinite(value) and value >= 0.0:
            return np.full(size, float(value))
    arr = (np.asarray(value, dtype=float) if np.ndim(value)
           else np.full(size, as_finite_float(value, name)))
    arr = as_vector(arr, size, name)
    if np.any(arr < 0.0):
        raise InvalidInputError(f"{name} must be >= 0, got {arr.tolist()}")
    return arr
