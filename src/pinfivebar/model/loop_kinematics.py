r"""Inverse kinematics of a general loop, point by point and along a path, in its plane.

A general loop (:mod:`pinfivebar.model.loop`) has no closed-form legs: its inverse
kinematics is Newton's method on the motor angles, ``q += J(q)^-1 (x - x(q))`` with the
endpoint ``x(q)`` and Jacobian ``J(q)`` of the effector in the mechanism's plane, each
step at most :data:`IK_STEP` [rad] so that the loop stays on the assembly branch of the
robot's current configuration, from which the iterations start. Along a path each
sample starts from the previous one, and

.. math::

    \dot q = J^{-1} \dot x,\qquad \ddot q = J^{-1} (\ddot x - \dot J \dot q).

The singularity measures are ratios of extreme singular values: of ``J`` (serial, type 1)
and of the passive columns of the constraint Jacobian (parallel, type 2).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import ClosureError, SingularityError, WorkspaceError

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["IK_STEP", "loop_inverse_kinematics", "loop_measures", "loop_task_path"]

#: Largest motor step [rad] of one inverse-kinematics iteration.
IK_STEP = 0.2


def _ratio(matrix: np.ndarray) -> float:
    sigma = np.linalg.svd(matrix, compute_uv=False)
    return float(sigma[-1] / sigma[0]) if sigma[0] > 0.0 else 0.0


def loop_measures(robot: Robot, q: np.ndarray, jacobian: np.ndarray) -> tuple[float, float]:
    """(type 1, type 2) singularity measures [-] of a general loop at motor angles q."""
    jc = robot.closure_jacobian(robot.full_configuration(q))
    return _ratio(jacobian), _ratio(jc[:, robot.passive_v_idx])


def loop_inverse_kinematics(robot: Robot, x: np.ndarray) -> np.ndarray:
    """Motor angles [rad] that put a general loop's endpoint at x [m] (in its plane).

    Newton iterations from the robot's current configuration (module docstring).

    Raises:
        WorkspaceError: If the iterations leave the loop's assembly or do not converge.
    """
    s = robot.settings
    q = robot.implementation.configuration()[robot.motor_v_idx]
    err = np.full(2, np.inf)
    for _ in range(5 * s.ik_max_iterations):
        try:
            err = x - robot.endpoint(q)
            if float(np.linalg.norm(err)) <= s.ik_tolerance:
                return q
            step = np.linalg.solve(robot.jacobian(q), err)
        except (ClosureError, SingularityError, np.linalg.LinAlgError) as exc:
            raise WorkspaceError(
                f"endpoint {x.tolist()} m is not reachable from the current assembly of the "
                f"loop (inverse kinematics from q = {q.tolist()} rad): {exc}",
                point=x) from exc
        largest = float(np.max(np.abs(step)))
        q = q + (step if largest <= IK_STEP else step * (IK_STEP / largest))
    raise WorkspaceError(
        f"inverse kinematics did not converge for endpoint {x.tolist()} m from the current "
        f"assembly of the loop (error {float(np.linalg.norm(err)):.3g} m)", point=x)


def loop_task_path(robot: Robot, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray,
                   times: np.ndarray, tolerance: float) -> tuple:
    """(q, v, a, type1, type2) along an endpoint path of a general loop.

    Raises:
        WorkspaceError: At the first sample the loop cannot reach (time and point given).
        SingularityError: At the first sample within ``tolerance`` of a singularity.
    """
    n, m = len(x), robot.n_motors
    q, v, a = np.empty((n, m)), np.empty((n, m)), np.empty((n, m))
    type1, type2 = np.empty(n), np.empty(n)
    for k in range(n):
        try:
            q[k] = loop_inverse_kinematics(robot, x[k])
        except WorkspaceError as exc:
            raise WorkspaceError(f"at t = {times[k]:.6g} s: {exc}", point=x[k],
                                 time=float(times[k])) from exc
        jac = robot.jacobian(q[k])
        type1[k], type2[k] = loop_measures(robot, q[k], jac)
        for kind, measure in (("type 1", type1[k]), ("type 2", type2[k])):
            if measure < tolerance:
                raise SingularityError(
                    f"the path comes within {tolerance:g} of a {kind} singularity at "
                    f"t = {times[k]:.6g} s, endpoint {x[k].tolist()} m, q = {q[k].tolist()} "
                    f"rad (measure {measure:.3g}: a ratio of singular values)", q=q[k],
                    kind=kind, measure=float(measure), time=float(times[k]),
                    point=x[k].copy())
        v[k] = np.linalg.solve(jac, xd[k])
        jac_dot = robot.motor_dynamics(q[k], v[k]).jacobian_derivative
        a[k] = np.linalg.solve(jac, xdd[k] - jac_dot @ v[k])
    return q, v, a, type1, type2
