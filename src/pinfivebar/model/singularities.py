r"""Serial (type 1) and parallel (type 2) singularities of a five-bar.

Write ``A_k`` for a motor axis, ``E_k`` for the elbow (passive joint) of leg ``k`` and
``P`` for the endpoint. Differentiating the two leg constraints ``|P - E_k| = l_{2k}``
gives ``A_x xdot = B theta_dot`` with

.. math::

    A_x = \begin{bmatrix} (P - E_L)^T \\ (P - E_R)^T \end{bmatrix}, \qquad
    B = \operatorname{diag}\big((E_k - A_k) \times (P - E_k)\big),

so that the endpoint Jacobian is ``J = A_x^{-1} B`` (up to the signs of the motor axes).

- **Type 1** (serial): ``det B = 0``: a leg is fully stretched or folded and the endpoint
  loses a direction of motion. ``det B`` is the product of the legs' own serial Jacobian
  determinants (tip with respect to the leg's motor and passive joint).
- **Type 2** (parallel): ``det A_x = 0``: the distal links are aligned, the passive part
  ``J_p`` of the closure Jacobian is singular and the loop gains an uncontrolled motion.

The measures below are these determinants made dimensionless by the link lengths:

.. math::

    s_k = \frac{(P - A_k) \times (E_k - A_k)}{l_{1k} l_{2k}}, \qquad
    \text{type1} = \min_k |s_k|, \qquad
    \text{type2} = \frac{(P - E_L) \times (P - E_R)}{l_{2L} l_{2R}},

so that ``det B = l_{1L} l_{2L} l_{1R} l_{2R} s_L s_R`` and
``det A_x = l_{2L} l_{2R} type2``. ``s_k`` is the sine of leg ``k``'s elbow angle (the
normalised determinant of the leg's own Jacobian) and its sign is the leg's
working-mode sign; the sign of ``type2`` is the assembly mode (see
:mod:`pinfivebar.modes`). For the tutorial's parallelogram
``det J = l^2 sin(q_R - q_L) = l^2 s_L s_R / type2``. The values come from Pinocchio's
frame Jacobians at the closed tree configuration, and use the same definitions as the
batch checks of :func:`pinfivebar.model.kinematics.task_to_joint` and the workspace
grid of :func:`pinfivebar.model.workspace.five_bar_solution`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from .._validation import as_positive_float
from ..exceptions import InvalidInputError, SingularityError, WorkspaceError

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["PathMeasures", "SingularityMeasures", "check_path", "is_singular",
           "singularity_measures"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Default tolerance on the dimensionless measures (|type1|, |type2|).
DEFAULT_TOLERANCE = 1e-2


class SingularityMeasures(NamedTuple):
    """How far one configuration is from the two kinds of singularity.

    Attributes:
        type1: ``min(|s_L|, |s_R|)`` (dimensionless, in [0, 1]); 0 at a serial
            singularity (a leg stretched or folded).
        type2: Normalised ``det A_x`` = sine of the angle between the distal links
            (dimensionless, in [-1, 1]); 0 at a parallel singularity. Its sign is the
            assembly mode.
        condition_number: Condition number of the endpoint Jacobian in motor
            coordinates (dimensionless, >= 1; ``inf`` at a type 2 singularity).
        legs: ``(s_L, s_R)``, the sines of the elbow angles [-]; their signs are the
            working mode.
    """

    type1: float
    type2: float
    condition_number: float
    legs: tuple[float, float]


class PathMeasures(NamedTuple):
    """Motor angles and singularity measures along a checked endpoint path.

    Attributes:
        q: Motor angles [rad], shape (N, 2), from the robot's inverse kinematics.
        type1: Type 1 measure at each sample, shape (N,).
        type2: Type 2 measure at each sample, shape (N,).
        condition_number: Condition number of the Jacobian at each sample, shape (N,).
    """

    q: np.ndarray
    type1: np.ndarray
    type2: np.ndarray
    condition_number: np.ndarray


def _require_five_bar(robot: Robot, what: str) -> None:
    if not robot.is_closed:
        raise InvalidInputError(
            f"{what} needs a five-bar (a robot with a loop closure); {robot.model.name!r} is a "
            "serial tree, whose only singularities are those of its Jacobian")
    if robot.legs is None:
        raise InvalidInputError(
            f"{what} needs a planar five-bar's closed-form legs; {robot.model.name!r} is a "
            f"general {robot.closure_type} loop (its singularity measures: "
            "pinfivebar.model.loop_kinematics.loop_measures)")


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
    q_full = robot.full_configuration(q)
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q_full)
    legs = robot.legs
    frame_ids = [model.getFrameId(name) for name in robot.closure_frames]
    tip_jacobians = [pin.getFrameJacobian(model, data, f, _LWA)[:2] for f in frame_ids]
    s = []
    for k, (leg, jac) in enumerate(zip(legs, tip_jacobians, strict=True)):
        cols = [robot.motor_v_idx[k], robot.passive_v_idx[k]]
        # det J_leg = motor_sign passive_sign (E - A) x (P - E) = -ms ps l1 l2 s_k
        det_leg = float(np.linalg.det(jac[:, cols]))
        s.append(-leg.motor_sign * leg.passive_sign * det_leg / (leg.proximal * leg.distal))
    jp = (tip_jacobians[0] - tip_jacobians[1])[:, robot.passive_v_idx]
    # det J_p = -ps_L ps_R (P - E_L) x (P - E_R)
    type2 = (-legs[0].passive_sign * legs[1].passive_sign * float(np.linalg.det(jp))
             / (legs[0].distal * legs[1].distal))
    try:
        condition = float(np.linalg.cond(robot.jacobian(q)))
    except SingularityError:
        condition = float("inf")
    return SingularityMeasures(min(abs(s[0]), abs(s[1])), type2, condition, (s[0], s[1]))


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
