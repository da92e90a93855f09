"""Timed paths saved as JSON, for ``pinfivebar plan`` and ``pinfivebar simulate --path``.

A saved timed path holds the geometric path (via points, blend radii, space) and its
timing (the grid of s, the path speeds and the times), so that loading it gives back
the same reference, sample for sample; plus free-form information (the limits and the
robot it was planned for), which loading keeps but does not need.
"""

from __future__ import annotations

import json
import os
from pathlib import Path as FilePath

import numpy as np

from .._io import atomic_write_json
from ..exceptions import InvalidInputError, PinFiveBarError
from .path import Path
from .time_optimal import TimedPath

__all__ = ["FORMAT", "load_timed_path", "save_timed_path"]

#: The format tag of a saved timed path.
FORMAT = "pinfivebar-timed-path-1"


def save_timed_path(timed: TimedPath, file: str | os.PathLike, *,
                    info: dict | None = None) -> FilePath:
    """Write a timed path as JSON (atomically: whole or not at all).

    Args:
        timed: The timed path.
        file: Destination file.
        info: Extra JSON-able information to store (limits, robot, ...).

    Returns:
        The path written.

    Raises:
        InvalidInputError: If ``timed`` is not a TimedPath.
        OutputPathError: If the destination cannot be written.
    """
    if not isinstance(timed, TimedPath):
        raise InvalidInputError(f"timed must be a planning.TimedPath, got {type(timed).__name__}")
    content = {
        "format": FORMAT,
        "path": {"points": timed.path.points.tolist(), "blends": timed.path.blends.tolist(),
                 "space": timed.path.space},
        "s": timed.s.tolist(), "speed": timed.speed.tolist(), "times": timed.times.tolist(),
        "duration": timed.duration,
        "info": info or {},
    }
    return atomic_write_json(file, content)


def load_timed_path(file: str | os.PathLike) -> TimedPath:
    """Read a timed path written by :func:`save_timed_path`.

    Args:
        file: The JSON file.

    Returns:
        The :class:`TimedPath` (without a planning report).

    Raises:
        InvalidInputError: If the file cannot be read or is not a saved timed path (the
            file and what is wrong named).
    """
    where = str(file)
    try:
        content = json.loads(FilePath(file).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InvalidInputError(f"cannot read the timed path {where!r}: {exc}") from exc
    if not isinstance(content, dict) or content.get("format") != FORMAT:
        tag = content.get("format") if isinstance(content, dict) else type(content).__name__
        raise InvalidInputError(
            f"{where!r} is not a saved timed path: format {tag!r}, expected {FORMAT!r}")
    try:
        geometric = content["path"]
        path = Path(np.array(geometric["points"], dtype=float),
                    np.array(geometric["blends"], dtype=float), space=geometric["space"])
        return TimedPath(path, content["s"], content["speed"], content["times"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"the timed path {where!r} is incomplete or invalid: "
                                f"{type(exc).__name__} {exc}") from exc
    except PinFiveBarError as exc:
        raise InvalidInputError(f"the timed path {where!r} is invalid: {exc}") from exc
