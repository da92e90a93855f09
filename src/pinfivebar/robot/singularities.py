"""A robot's singularity measures at motor angles, and the check of an endpoint path.

The measures are defined in :mod:`pinfivebar.model.singularities`
(:func:`~pinfivebar.model.singularities.five_bar_measures`, on model data); here they are
taken at a robot's closed configuration for motor angles ``q``, and along a path solved
by the robot's inverse kinematics.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_positive_float
from ..exceptions import InvalidInputError, SingularityError, WorkspaceError
from ..model.singularities import (
    DEFAULT_TOLERANCE,
    PathMeasures,
    SingularityMeasures,
    five_bar_measures,
)
from .facade import Robot

__all__ = ["check_path", "is_singular", "singularity_measures"]


def _require_five_bar(robot: Robot, what: str) -> None:
    if not robot.is_closed:
        raise InvalidInputError(
            f"{what} needs a five-bar (a robot with a loop closure); {robot.model.name!r} is a "
            "serial tree, whose only singularities are those of its Jacobian")
    if robot.legs is None:
        raise InvalidInputError(
            f"{what} needs a planar five-bar's closed-form legs; {robot.model.name!r} is a "
            f"general {robot.closure_type} loop (its singularity measures: "
            "pinfivebar.robot.paths.loop_measures)")


def singularity_measures(robot: Robot, q: np.ndarray) -> SingularityMeasures:
    """Type 1 and type 2 singularity measures at motor angles ``q``.

    Args:
        robot: A five-bar.
        q: Motor angles [rad], shape (2,).

    Returns:
        The measures (see :class:`SingularityMeasures`).

    Raises:
        InvalidInputError: If the robot has no loop closure or ``q`` is malformed.
        ClosureError: If the loop cannot close at ``q``.
    """
    _require_five_bar(robot, "singularity_measures")
    q_tree = robot.full_configuration(q)
    try:
        jacobian: np.ndarray | None = robot.jacobian(q)
    except SingularityError:
        jacobian = None
    topology, legs = robot.topology, robot.legs
    assert legs is not None and topology.frame_ids is not None  # a five-bar (checked)
    return five_bar_measures(robot.model, robot.data, legs, topology.frame_ids,
                             topology.motor_idx, topology.passive_idx, q_tree, jacobian)


def is_singular(robot: Robot, q: np.ndarray, tol: float = DEFAULT_TOLERANCE) -> bool:
    """True if ``q`` is within ``tol`` of a type 1 or a type 2 singularity.

    Args:
        robot: A five-bar.
        q: Motor angles [rad], shape (2,).
        tol: Threshold on ``type1`` and ``|type2|`` (dimensionless, > 0).
    """
    tol = as_positive_float(tol, "tol")
    m = singularity_measures(robot, q)
    return m.type1 < tol or abs(m.type2) < tol


def _fmt(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{c:.6g}" for c in point) + ")"


def check_path(robot: Robot, t: np.ndarray, x: np.ndarray, tol: float = DEFAULT_TOLERANCE
               ) -> PathMeasures:
    """Check that a sampled endpoint path stays in the workspace, away from singularities.

    Each sample is solved with the robot's inverse kinematics (in its working and
    assembly modes) and its singularity measures are compared with ``tol``. A path that
    crosses the parallel-singularity curve between two samples is caught too: beyond
    it the point is reached only in the other assembly mode, which is reported as
    leaving the workspace.

    Args:
        robot: A five-bar.
        t: Sample times [s], shape (N,).
        x: Endpoint positions [m], shape (N, 2).
        tol: Threshold on ``type1`` and ``|type2|`` (dimensionless, > 0).

    Returns:
        The motor angles and measures along the path.

    Raises:
        WorkspaceError: At the first sample outside the workspace (with its time).
        SingularityError: At the first sample within ``tol`` of a singularity, with
            ``kind`` ``"type 1"`` or ``"type 2"`` and the time.
        InvalidInputError: On malformed ``t``, ``x`` or ``tol``.
    """
    _require_five_bar(robot, "check_path")
    tol = as_positive_float(tol, "tol")
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or x.shape != (len(t), 2):
        raise InvalidInputError(
            f"t must have shape (N,) and x shape (N, 2); got t {t.shape} and x {x.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise InvalidInputError("t and x must be finite")
    n = len(t)
    q = np.empty((n, 2))
    type1, type2, cond = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        where = f"t = {t[i]:.6g} s, endpoint {_fmt(x[i])} m"
        try:
            q[i] = robot.inverse_kinematics(x[i])
            m = singularity_measures(robot, q[i])
        except WorkspaceError as exc:
            raise WorkspaceError(f"the path leaves the workspace at {where}: {exc}",
                                 point=x[i].copy(), time=float(t[i])) from exc
        except SingularityError as exc:
            raise SingularityError(f"the path meets a {exc.kind} singularity at {where}: {exc}",
                                   q=exc.q, kind=exc.kind, measure=exc.measure,
                                   time=float(t[i]), point=x[i].copy()) from exc
        if m.type1 < tol:
            raise SingularityError(
                f"the path comes within {tol:g} of a type 1 (serial) singularity at {where}: "
                f"type1 = {m.type1:.3g} (leg elbow sines {m.legs[0]:.3g}, "
                f"{m.legs[1]:.3g}; a leg is nearly stretched or folded)",
                q=q[i].copy(), kind="type 1", measure=m.type1, time=float(t[i]),
                point=np.asarray(x[i], dtype=float).copy())
        if abs(m.type2) < tol:
            raise SingularityError(
                f"the path comes within {tol:g} of a type 2 (parallel) singularity at {where}: "
                f"|type2| = {abs(m.type2):.3g} (the distal links are nearly aligned)",
                q=q[i].copy(), kind="type 2", measure=m.type2, time=float(t[i]),
                point=np.asarray(x[i], dtype=float).copy())
        type1[i], type2[i], cond[i] = m.type1, m.type2, m.condition_number
    return PathMeasures(q, type1, type2, cond)
