"""A general single closed loop: its constraint, assembly, mobility, plane and effector.

A robot written by others in the Extended-URDF convention (Gepetto's
example-parallel-robots) closes one loop between two frames ``a`` and ``b`` of its tree,
by a ``3d`` point contact (``p_a = p_b``) or a ``6d`` weld (``p_a = p_b`` and
``R_a = R_b``), with any number of passive joints, motors anywhere in the loop and
frames in any orientation. :func:`analyse_loop` reads such a loop off the Pinocchio
model and checks it:

- the constraint residual ``r(q)`` and Jacobian ``J_c(q)`` (:func:`closure_terms`):
  ``r = (p_a - p_b, log3(R_a R_b^T))`` and ``J_c = J_a - J_b`` in
  ``LOCAL_WORLD_ALIGNED`` (3 or 6 rows; on a planar loop a 6D weld has redundant rows);
- an assembled configuration: Levenberg--Marquardt on ``r`` (:func:`solve_loop`) from
  ``q = 0`` (CAD files are written assembled), the motors held, else every joint free;
- the degree of mobility ``nv - rank J_c`` there, which must equal the declared motors,
  each of which must move the loop (its row of the null space of ``J_c`` is not zero),
  and which together must be coordinates of the loop (that row block has full rank);
- the mechanism's plane, found from the motor axes: normal ``n`` the first motor's axis,
  origin midway between the two joints that hang the loop from the base, first axis
  towards the second of them, second axis ``n x e_1``; the endpoint coordinates are
  ``x = E^T (p - o)`` [m] of the effector frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import RobotFileError
from .legs import revolute_axis
from .settings import Settings

__all__ = ["CONTACT_TYPES", "EFFECTOR_NAMES", "LoopModel", "analyse_loop", "closure_terms",
           "solve_loop"]

#: The closure types of the Extended-URDF convention that pinfivebar reads.
CONTACT_TYPES = ("3d", "6d")
#: Frame names taken as the end effector when the sidecar names none (first found).
EFFECTOR_NAMES = ("effector", "end_effector", "tool")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class LoopModel:
    """A checked single loop (see the module docstring).

    Attributes:
        contact: ``"3d"`` or ``"6d"``.
        frame_ids: The two closure frames.
        effector_id: The frame whose in-plane position is the endpoint.
        origin: Origin of the mechanism's plane [m], 3 numbers.
        axes: Its two in-plane unit axes (3 numbers each).
        rank: Rank of the constraint Jacobian at the assembly.
        mobility: Degree of mobility ``nv - rank``.
        length_scale: Largest distance between two joints of the loop [m].
        assembly: The assembled tree configuration found at load [rad].
    """

    contact: str
    frame_ids: tuple[int, int]
    effector_id: int
    origin: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], tuple[float, float, float]]
    rank: int
    mobility: int
    length_scale: float
    assembly: tuple[float, ...]

    @property
    def plane(self) -> np.ndarray:
        """The in-plane axes as the columns of a (3, 2) matrix E."""
        return np.array(self.axes).T

    def to_plane(self, point: np.ndarray) -> np.ndarray:
        """In-plane coordinates ``E^T (p - o)`` [m] of a world point p [m]."""
        return self.plane.T @ (np.asarray(point, dtype=float) - np.array(self.origin))

    def from_plane(self, x: np.ndarray) -> np.ndarray:
        """The world point [m] of in-plane coordinates x [m]."""
        return np.array(self.origin) + self.plane @ np.asarray(x, dtype=float)


def closure_terms(model: pin.Model, data: pin.Data, q: np.ndarray, frame_ids: tuple[int, int],
                  contact: str) -> tuple[np.ndarray, np.ndarray]:
    """Residual r (3 or 6,) [m, rad] and constraint Jacobian J_c (3 or 6, nv) at q."""
    fa, fb = frame_ids
    pin.computeJointJacobians(model, data, q)
    ma = pin.updateFramePlacement(model, data, fa)
    mb = pin.updateFramePlacement(model, data, fb)
    jc = pin.getFrameJacobian(model, data, fa, _LWA) - pin.getFrameJacobian(model, data, fb, _LWA)
    if contact == "3d":
        return ma.translation - mb.translation, jc[:3]
    rotation = pin.log3(ma.rotation @ mb.rotation.T)
    return np.concatenate([ma.translation - mb.translation, rotation]), jc


def solve_loop(model: pin.Model, data: pin.Data, q: np.ndarray, frame_ids: tuple[int, int],
               contact: str, free: np.ndarray, tolerance: float, max_iterations: int
               ) -> tuple[np.ndarray, float, np.ndarray]:
    """Close the loop from q by moving the joints ``free``: Gauss--Newton, damped when needed.

    Each step is the least-squares (minimum-norm) Gauss--Newton step on ``r``; a step that
    does not reduce ``|r|`` is retried with Levenberg--Marquardt damping, raised tenfold
    until it does (and lowered again after), so the solution stays near q: on the
    assembly branch of q.

    Returns:
        The configuration, its residual norm and its constraint Jacobian (the caller
        compares the norm with ``tolerance``).
    """
    q = np.array(q, dtype=float)
    residual, jc = closure_terms(model, data, q, frame_ids, contact)
    norm = float(np.linalg.norm(residual))
    damping = 0.0
    for _ in range(max_iterations):
        if norm <= tolerance or not math.isfinite(norm):
            break
        jf = jc[:, free]
        if damping == 0.0:
            step = np.linalg.lstsq(jf, residual, rcond=None)[0]
        else:
            normal = jf.T @ jf
            step = np.linalg.solve(normal + damping * np.eye(len(free)), jf.T @ residual)
        trial = q.copy()
        trial[free] -= step
        r_trial, j_trial = closure_terms(model, data, trial, frame_ids, contact)
        n_trial = float(np.linalg.norm(r_trial))
        if n_trial < norm:
            q, residual, jc, norm = trial, r_trial, j_trial, n_trial
            damping = damping / 10.0 if damping > 1e-9 else 0.0
        else:
            scale = float(np.max(np.sum(jf * jf, axis=0))) or 1.0
            damping = max(10.0 * damping, 1e-6 * scale)
    return q, norm, jc


def _base_joints(model: pin.Model, frame_ids: tuple[int, int]) -> tuple[list[int], list[int]]:
    """The joints of each chain from the base to a closure frame, base first."""
    chains = []
    for f in frame_ids:
        chains.append([j for j in model.supports[model.frames[f].parentJoint] if j != 0])
    common = set(chains[0]) & set(chains[1])
    return [j for j in chains[0] if j not in common], [j for j in chains[1] if j not in common]


def _effector(model: pin.Model, name: str | None, frame_a: int) -> int:
    if name is not None:
        if not model.existFrame(name):
            raise RobotFileError(
                f"effector frame {name!r} does not exist; available frames: "
                f"{[f.name for f in model.frames]}")
        return model.getFrameId(name)
    for candidate in EFFECTOR_NAMES:
        if model.existFrame(candidate):
            return model.getFrameId(candidate)
    return frame_a


def _assemble(model: pin.Model, frame_ids: tuple[int, int], contact: str,
              motor_idx: tuple[int, ...], settings: Settings, source) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """A closed configuration near q = 0 and its constraint Jacobian."""
    data = model.createData()
    iterations = 10 * settings.closure_max_iterations
    passive = np.array([i for i in range(model.nv) if i not in motor_idx], dtype=int)
    q, norm, jc = solve_loop(model, data, pin.neutral(model), frame_ids, contact, passive,
                             settings.closure_tolerance, iterations)
    if norm > settings.closure_tolerance:
        q, norm, jc = solve_loop(model, data, q, frame_ids, contact,
                                 np.arange(model.nv), settings.closure_tolerance, iterations)
    if norm > settings.closure_tolerance:
        raise RobotFileError(
            f"the loop of {source} does not close: the closure residual stays at {norm:.3g} "
            f"(m, rad) after {2 * iterations} Levenberg-Marquardt iterations from q = 0")
    return q, jc


def analyse_loop(model: pin.Model, motor_joints: tuple[str, ...], frame_ids: tuple[int, int],
                 contact: str, effector: str | None, settings: Settings, source=None
                 ) -> LoopModel:
    """Check a general single loop and read its plane and effector (module docstring).

    Raises:
        RobotFileError: On an unknown contact type or effector frame, a loop that does
            not close, a mobility that differs from the declared motors, a motor that
            cannot move the loop, or motors that are not coordinates of the loop.
    """
    if contact not in CONTACT_TYPES:
        raise RobotFileError(
            f"closure type {contact!r} is not supported; valid types: {list(CONTACT_TYPES)}")
    motor_idx = tuple(int(model.joints[model.getJointId(j)].idx_v) for j in motor_joints)
    q, jc = _assemble(model, frame_ids, contact, motor_idx, settings, source)
    rank = int(np.linalg.matrix_rank(jc, tol=settings.rank_tolerance))
    mobility = model.nv - rank
    if mobility != len(motor_joints):
        raise RobotFileError(
            f"the closure leaves {mobility} free motions ({model.nv} joints minus {rank} "
            f"independent closure equations) but {len(motor_joints)} motors are declared "
            f"({list(motor_joints)}); they must be equal (the degree of mobility of the "
            f"{contact} loop, from the rank of its constraint Jacobian at the assembly)")
    _, sigma, vt = np.linalg.svd(jc)
    null = vt[rank:].T  # (nv, mobility)
    rows = null[list(motor_idx)]
    for name, row in zip(motor_joints, rows, strict=True):
        if float(np.linalg.norm(row)) < settings.rank_tolerance:
            raise RobotFileError(
                f"motor {name!r} cannot move the loop: the {contact} closure locks it (its "
                f"speed is zero in every motion of the loop); valid motors are joints the "
                f"loop moves: {_moving_joints(model, null, settings)}")
    if mobility and np.linalg.matrix_rank(rows, tol=settings.rank_tolerance) < mobility:
        raise RobotFileError(
            f"motors {list(motor_joints)} are not independent coordinates of the loop: "
            "fixing them does not fix the loop (the passive joints keep a free motion)")
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    chain_a, chain_b = _base_joints(model, frame_ids)
    loop_joints = chain_a + chain_b
    first_motor = model.getJointId(motor_joints[0]) if motor_joints else loop_joints[0]
    axis = revolute_axis(model.joints[first_motor])
    normal = (data.oMi[first_motor].rotation @ axis if axis is not None
              else np.array([0.0, 0.0, 1.0]))
    base_a = data.oMi[chain_a[0]].translation
    base_b = data.oMi[chain_b[0]].translation if chain_b else data.oMf[frame_ids[1]].translation
    e1 = base_b - base_a
    e1 = e1 - normal * float(normal @ e1)
    if float(np.linalg.norm(e1)) < 1e-12:
        e1 = np.cross(normal, np.eye(3)[int(np.argmin(np.abs(normal)))])
    e1 = e1 / np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    points = [data.oMi[j].translation for j in loop_joints] + [data.oMf[frame_ids[0]].translation]
    scale = max(float(np.linalg.norm(p - r)) for p in points for r in points)
    return LoopModel(contact, (int(frame_ids[0]), int(frame_ids[1])),
                     _effector(model, effector, frame_ids[0]),
                     _point((base_a + base_b) / 2.0), (_point(e1), _point(e2)), rank, mobility,
                     scale or 1.0, tuple(map(float, q)))


def _moving_joints(model: pin.Model, null: np.ndarray, settings: Settings) -> list[str]:
    """Names of the joints whose speed is not zero in some motion of the loop."""
    return [model.names[j] for j in range(1, model.njoints)
            if float(np.linalg.norm(null[model.joints[j].idx_v])) >= settings.rank_tolerance]


def _point(vector: np.ndarray) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats."""
    return (float(vector[0]), float(vector[1]), float(vector[2]))
