r"""Motor references along an endpoint path, for a robot (five-bar or general loop).

:func:`task_to_joint` gives the motor angles, speeds and accelerations along a whole
endpoint path. A five-bar's path is solved at once in closed form
(:func:`~pinfivebar.model.kinematics.five_bar_path`, on the robot's legs and modes); a
general loop (:mod:`pinfivebar.model.loop`) has no closed-form legs, and each sample is
solved by the robot's inverse kinematics from the previous one (Newton's method from
the robot's state, :mod:`pinfivebar.robot.kinematics`), with

.. math::

    \dot q = J^{-1} \dot x,\qquad \ddot q = J^{-1} (\ddot x - \dot J \dot q).

A general loop's singularity measures are ratios of extreme singular values: of ``J``
(serial, type 1) and of the passive columns of the constraint Jacobian (parallel,
type 2).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInputError, SingularityError, WorkspaceError
from ..model.kinematics import PATH_SINGULARITY_TOLERANCE, JointPath, five_bar_path
from .facade import Robot

__all__ = ["loop_measures", "task_to_joint"]


def _ratio(matrix: np.ndarray) -> float:
    sigma = np.linalg.svd(matrix, compute_uv=False)
    return float(sigma[-1] / sigma[0]) if sigma[0] > 0.0 else 0.0


def loop_measures(robot: Robot, q: np.ndarray, jacobian: np.ndarray) -> tuple[float, float]:
    """(type 1, type 2) singularity measures [-] of a general loop at motor angles q."""
    jc = robot.closure_jacobian(robot.full_configuration(q))
    return _ratio(jacobian), _ratio(jc[:, robot.passive_v_idx])


def _loop_task_path(robot: Robot, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray,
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
            q[k] = robot.inverse_kinematics(x[k])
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


def task_to_joint(
    robot: Robot,
    x: np.ndarray,
    xd: np.ndarray | None = None,
    xdd: np.ndarray | None = None,
    *,
    times: np.ndarray | None = None,
    tolerance: float = PATH_SINGULARITY_TOLERANCE,
) -> JointPath:
    """Motor angles, speeds and accelerations along an endpoint path.

    Args:
        robot: A robot with a loop closure (a five-bar's working mode picks the elbows).
        x: Endpoint positions [m], shape (N, 2).
        xd: Endpoint velocities [m/s], shape (N, 2); zeros if None.
        xdd: Endpoint accelerations [m/s^2], shape (N, 2); zeros if None.
        times: Times of the samples [s], used in error messages.
        tolerance: Refuse the path where a singularity measure falls below this.

    Returns:
        The :class:`~pinfivebar.model.kinematics.JointPath`.

    Raises:
        InvalidInputError: If the robot has no loop closure.
        WorkspaceError: At the first sample outside the workspace (time and point given).
        SingularityError: At the first sample within ``tolerance`` of a singularity.
    """
    if not robot.is_closed:
        raise InvalidInputError(f"task_to_joint needs a robot with a loop closure; "
                                f"{robot.model.name!r} is a serial tree")
    x = np.atleast_2d(np.asarray(x, dtype=float))
    xd = np.zeros_like(x) if xd is None else np.atleast_2d(np.asarray(xd, dtype=float))
    xdd = np.zeros_like(x) if xdd is None else np.atleast_2d(np.asarray(xdd, dtype=float))
    times = (np.arange(len(x), dtype=float) if times is None
             else np.asarray(times, dtype=float))
    legs = robot.legs
    if legs is None:  # a general loop: Newton from the current assembly
        return JointPath(*_loop_task_path(robot, x, xd, xdd, times, tolerance))
    margin = robot.settings.coincidence_tolerance * legs.length_scale
    return five_bar_path(legs, robot.working_mode, robot.assembly_mode, x, xd, xdd, times,
                         tolerance, margin)
