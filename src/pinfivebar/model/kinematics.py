r"""Batch five-bar kinematics: a whole endpoint path to motor references at once.

:meth:`Robot.inverse_kinematics` solves one point with Newton iterations on Pinocchio's
kinematics. A reference path has thousands of points, so this module solves them all at
once with the closed-form leg geometry of :mod:`pinfivebar.model.legs`, on the legs that
:class:`~pinfivebar.Robot` reads off the Pinocchio model (``robot.legs``: motor
positions, link lengths, axis signs). With ``r_i = P - E_i`` the distal link vector of
leg ``i`` and ``E_i`` its elbow, the closure ``|r_i| = l_2`` gives

.. math::

    \dot q_i = \frac{r_i \cdot \dot P}{l_1 s_i (r_i \cdot e_i^\perp)},\qquad
    \ddot q_i = \frac{r_i \cdot \ddot P + l_1 \dot q_i^2 (r_i \cdot e_i)
    + |\dot P - \dot E_i|^2}{l_1 s_i (r_i \cdot e_i^\perp)}

which are ``J^{-1} \dot x`` and ``J^{-1} (\ddot x - \dot J \dot q)`` written per leg.
Tests check every output against the Pinocchio per-point methods.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._validation import as_vector
from ..exceptions import ClosureError, InvalidInputError, SingularityError, WorkspaceError
from .legs import ARRAYS, side
from .loop_kinematics import loop_task_path
from .modes import check_assembly_mode, check_working_mode

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["JointPath", "inverse_kinematics", "solve_jacobian", "task_to_joint"]

#: Default tolerance on the singularity measures (sines of link angles) along a path.
PATH_SINGULARITY_TOLERANCE = 1e-2


class JointPath(NamedTuple):
    """Motor references for an endpoint path, with the singularity measures on the way.

    Attributes:
        q: Motor angles [rad], shape (N, 2), unwrapped along the path.
        v: Motor speeds [rad/s], shape (N, 2).
        a: Motor accelerations [rad/s^2], shape (N, 2).
        type1: Serial measure min over legs of |sin(proximal, distal)|, shape (N,).
        type2: Parallel measure |sin(distal_left, distal_right)|, shape (N,).
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    type1: np.ndarray
    type2: np.ndarray


def _edge_margin(robot: Robot) -> float:
    """Distance [m] from the edge of a leg's reach within which a target is on it."""
    return robot.settings.coincidence_tolerance * robot.legs.length_scale


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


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
        robot: A five-bar robot (its working mode picks the elbows).
        x: Endpoint positions [m], shape (N, 2).
        xd: Endpoint velocities [m/s], shape (N, 2); zeros if None.
        xdd: Endpoint accelerations [m/s^2], shape (N, 2); zeros if None.
        times: Times of the samples [s], used in error messages.
        tolerance: Refuse the path where a singularity measure falls below this.

    Returns:
        The :class:`JointPath`.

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
    n = len(x)
    times = np.arange(n, dtype=float) if times is None else np.asarray(times, dtype=float)
    if robot.loop is not None:  # a general loop: Newton from the current assembly
        return JointPath(*loop_task_path(robot, x, xd, xdd, times, tolerance))
    legs = robot.legs
    point = (x[:, 0], x[:, 1])
    # Raises at the first sample out of a leg's reach, with its time and point.
    q_wrapped, _ = legs.inverse(point, check_working_mode(robot.working_mode), ARRAYS, time=times,
                                margin=_edge_margin(robot))
    q = np.empty((n, 2))
    v = np.empty((n, 2))
    a = np.empty((n, 2))
    elbows = []
    r_unit = []
    type1 = np.full(n, np.inf)
    for k, leg in enumerate(legs):
        elbow = np.column_stack(leg.elbow(q_wrapped[k], ARRAYS))
        e = (elbow - leg.motor) / leg.proximal
        e_perp = np.stack([-e[:, 1], e[:, 0]], axis=1)
        r = x - elbow
        denom = leg.proximal * leg.motor_sign * np.einsum("ij,ij->i", r, e_perp)
        type1 = np.minimum(type1, np.abs(_cross(e, r)) / leg.distal)
        with np.errstate(divide="ignore", invalid="ignore"):
            qd = np.einsum("ij,ij->i", r, xd) / denom
            rel = xd - leg.proximal * (leg.motor_sign * qd)[:, None] * e_perp
            qdd = (np.einsum("ij,ij->i", r, xdd)
                   + leg.proximal * qd**2 * np.einsum("ij,ij->i", r, e)
                   + np.einsum("ij,ij->i", rel, rel)) / denom
        q[:, k] = np.unwrap(q_wrapped[k])  # in (-pi, pi] at the first sample
        v[:, k] = qd
        a[:, k] = qdd
        elbows.append(elbow.T)
        r_unit.append(r / leg.distal)
    type2 = np.abs(_cross(r_unit[0], r_unit[1]))
    # The elbows found must meet in the robot's assembly mode, or full_configuration(q)
    # would put the endpoint at the other intersection of the distal circles.
    sigma = check_assembly_mode(robot.assembly_mode)
    wrong = side(elbows[0], elbows[1], point) * sigma < 0.0
    if np.any(wrong):
        i = int(np.argmax(wrong))
        raise WorkspaceError(
            f"endpoint {x[i].tolist()} m at t = {times[i]:.6g} s is not reachable in working "
            f"mode {robot.working_mode!r} with assembly mode {robot.assembly_mode!r} (its elbows "
            f"meet in the other assembly mode); valid combinations depend on the point",
            point=x[i], time=float(times[i]))
    for kind, measure in (("type 1", type1), ("type 2", type2)):
        near = measure < tolerance
        if np.any(near):
            i = int(np.argmax(near))
            what = ("a leg is stretched or folded" if kind == "type 1"
                    else "the distal links are aligned")
            raise SingularityError(
                f"the path comes within {tolerance:g} of a {kind} singularity at "
                f"t = {times[i]:.6g} s, endpoint {x[i].tolist()} m, q = {q[i].tolist()} rad "
                f"(measure {measure[i]:.3g}: {what})",
                q=q[i], kind=kind, measure=float(measure[i]), time=float(times[i]),
                point=x[i].copy())
    return JointPath(q, v, a, type1, type2)


def solve_jacobian(robot: Robot, q: np.ndarray, rhs: np.ndarray,
               jacobian: np.ndarray | None = None) -> np.ndarray:
    """Solve J(q) z = rhs, raising a clear error at a serial (type 1) singularity.

    Args:
        robot: The robot.
        q: Motor angles [rad], shape (n,).
        rhs: Right-hand side, shape (2,) or (2, k).
        jacobian: J(q) if already known.

    Raises:
        SingularityError: If ``|det J| / (l1_L l1_R)`` is below
            ``settings.singular_tolerance`` (a leg stretched or folded).
    """
    q = as_vector(q, robot.n_motors, "q")
    rhs = np.asarray(rhs, dtype=float) if np.ndim(rhs) == 2 else as_vector(rhs, 2, "rhs")
    if rhs.shape[0] != 2 or not np.all(np.isfinite(rhs)):
        raise InvalidInputError(
            f"rhs must be finite with shape (2,) or (2, k), got {rhs.tolist()}")
    j = robot.jacobian(q) if jacobian is None else jacobian
    det = float(np.linalg.det(j))
    legs = robot.legs  # det J = l1_L l1_R sin(elbow_L) sin(elbow_R) / sin(distal angle)
    tolerance = 0.0 if legs is None else (
        robot.settings.singular_tolerance * legs.left.proximal * legs.right.proximal)
    if abs(det) < tolerance:
        raise SingularityError(
            f"serial (type 1) singularity at q = {q.tolist()} rad: det J = "
            f"{det:.3e} m^2 (a leg is stretched or folded)", q=q, kind="type 1", measure=det)
    return np.linalg.solve(j, rhs)


def inverse_kinematics(robot: Robot, x: np.ndarray) -> np.ndarray:
    """Motor angles [rad] that put the endpoint at x [m], in this robot's working mode.

    The closed-form legs give the start, Newton iterations on Pinocchio's endpoint
    and Jacobian refine it to ``settings.ik_tolerance``.

    Args:
        robot: A five-bar.
        x: Endpoint position (x, y) [m], checked.

    Raises:
        WorkspaceError: If x is outside the workspace of this working and assembly mode.
    """
    legs = robot.legs
    (q_left, q_right), _ = legs.inverse(x, check_working_mode(robot.working_mode),
                                        margin=_edge_margin(robot))
    q = np.array([q_left, q_right])
    elbows = legs.elbows(q)
    if side(*elbows, x) * check_assembly_mode(robot.assembly_mode) < 0.0:
        other = "-" if robot.assembly_mode == "+" else "+"
        raise WorkspaceError(
            f"endpoint {x.tolist()} m is outside the workspace of working mode "
            f"{robot.working_mode!r} and assembly mode {robot.assembly_mode!r}: in this "
            f"working mode it is reached only in assembly mode {other!r} "
            f"(use robot.with_modes(assembly_mode={other!r}))", point=x)
    s = robot.settings
    for _ in range(s.ik_max_iterations):
        try:
            err = x - robot.endpoint(q)
        except ClosureError as exc:
            raise WorkspaceError(
                f"endpoint {x.tolist()} m is outside the workspace of working mode "
                f"{robot.working_mode!r} and assembly mode {robot.assembly_mode!r}: {exc}",
                point=x) from exc
        if float(np.linalg.norm(err)) <= s.ik_tolerance:
            return q
        q = q + robot.solve_jacobian(q, err)
    raise WorkspaceError(
        f"inverse kinematics did not converge for endpoint {x.tolist()} m in working mode "
        f"{robot.working_mode!r} and assembly mode {robot.assembly_mode!r} (error "
        f"{float(np.linalg.norm(err)):.3g} m)", point=x)
