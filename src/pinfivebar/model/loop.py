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
- the degree of mobility ``nv - r``, with ``r`` the loop's generic rank
  (:func:`generic_rank`): the largest rank of ``J_c`` over the assembly and closed
  configurations near it, each closed from a seeded random perturbation of the assembly
  with every joint free. A CAD assembly can sit at a singular pose (pinfivebar's own
  URDFs put ``q = 0`` at the fully stretched five-bar, where ``J_c`` loses a rank), and
  there the rank would count one free motion too many. The mobility must be at least
  the declared motors, each of which must move the loop (its row of the null space of
  ``J_c`` at a generic configuration is not zero), and which together must be
  independent coordinates of the loop (that row block has full rank) at one of the
  generic configurations drawn (a singular assembly can join two branches, such as a
  five-bar whose legs coincide on a common base). A singular assembly is replaced by
  that configuration, so that the robot starts where its motors drive the loop;
- the loop's *free motions* (:func:`free_motions`), when its mobility exceeds its
  motors: the motions left with the motors held. They must be free spins, which move
  no joint of the loop and neither closure frame (every joint origin and both frames
  keep their places: a body turning on its own
  axis, such as the tip body of Gepetto's ``5bar_linkage`` welded between two revolute
  tip joints), must not move the effector (so the endpoint stays a function of the
  motor angles) and must carry inertia (else their speed is undetermined). The *free
  joints* are the passive joints that complete the motors into coordinates of the
  loop, picked greedily in tree (velocity-index) order: a joint is taken when its row
  of the null space of ``J_c`` raises the rank of the rows taken so far;
- the mechanism's plane: normal ``n`` the first motor's axis (world z without a
  revolute motor), origin midway between the two joints that hang the loop from the
  base, first axis ``e_1`` the world x axis projected on the plane (the world y axis if
  the normal is within 45 degrees of x), second axis ``e_2 = n x e_1``. A five-bar
  written by :meth:`~pinfivebar.FiveBarGeometry.write_urdf` therefore has the
  coordinates of its closed-form path, whichever its motors, and one turned into the
  x-z plane (axes along y) has ``e_1 = x``, ``e_2 = -z``. The endpoint coordinates are
  ``x = E^T (p - o)`` [m] of the effector frame.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import RobotFileError
from .legs import revolute_axis
from .settings import Settings

__all__ = ["CONTACT_TYPES", "EFFECTOR_NAMES", "LoopModel", "analyse_loop", "closure_terms",
           "free_motions", "generic_rank", "plane_axes", "solve_loop"]

#: The closure types of the Extended-URDF convention that pinfivebar reads.
CONTACT_TYPES = ("3d", "6d")
#: Frame names taken as the end effector when the sidecar names none (first found).
EFFECTOR_NAMES = ("effector", "end_effector", "tool")
#: Closed configurations tried at most, beyond the assembly, to find the generic rank.
GENERIC_SAMPLES = 4
#: Half-width of the uniform random perturbation of the assembly each starts from [rad]
#: (times the loop's size for a prismatic joint [m]).
GENERIC_PERTURBATION = 0.3
#: ``|J^T r| / (|J| |r|)`` below which the closure solve stops at a stationary point.
STATIONARY = 1e-14
#: Smallest eigenvalue of the free motions' mass matrix, relative to the largest of the
#: loop's chart, below which a free motion carries no inertia (its speed undetermined).
FREE_INERTIA = 1e-9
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
        rank: Generic rank of the constraint Jacobian (:func:`generic_rank`).
        mobility: Degree of mobility ``nv - rank``: the motors plus the free joints.
        length_scale: Largest distance between two joints of the loop [m].
        assembly: The closed tree configuration found at load [rad]: near q = 0, or,
            if J_c is singular there, the generic closed configuration nearby where
            the motors were checked.
        free_joints: Names of the free joints, the passive joints that complete the
            motors into coordinates of the loop when its mobility exceeds its motors
            (its unactuated free spins, see the module docstring), in tree order;
            empty when the motors alone are coordinates.
        free_idx: Their velocity indices in the tree.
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
    free_joints: tuple[str, ...] = ()
    free_idx: tuple[int, ...] = ()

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
    assembly branch of q. It stops early at a stationary point, where ``J^T r`` is zero
    (relative to ``|J| |r|``, :data:`STATIONARY`): every link of a written five-bar on
    one line at q = 0, say, where no step can reduce ``|r|``.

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
        gradient = float(np.linalg.norm(jf.T @ residual))
        if gradient <= STATIONARY * norm * (float(np.linalg.norm(jf)) or 1.0):
            break  # r is normal to every motion: no step reduces |r|, damped or not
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


def _rank(jc: np.ndarray, tolerance: float) -> int:
    """Rank of J_c: its singular values above ``tolerance`` times the largest."""
    sigma = np.linalg.svd(jc, compute_uv=False)
    if sigma.size == 0 or sigma[0] == 0.0:
        return 0
    return int(np.sum(sigma > tolerance * sigma[0]))


class _Sample(NamedTuple):
    """A closed configuration [rad], its constraint Jacobian and that Jacobian's rank."""

    q: np.ndarray
    jc: np.ndarray
    rank: int


def _perturbations(model: pin.Model, scale: float) -> Iterator[np.ndarray]:
    """Seeded uniform perturbations of a configuration, :data:`GENERIC_PERTURBATION` wide."""
    rng = np.random.default_rng(0)
    width = np.array([GENERIC_PERTURBATION if revolute_axis(model.joints[j]) is not None
                      else GENERIC_PERTURBATION * scale for j in range(1, model.njoints)])
    for _ in range(GENERIC_SAMPLES):
        yield rng.uniform(-1.0, 1.0, model.nv) * width


def _closed_samples(model: pin.Model, data: pin.Data, q: np.ndarray, jc: np.ndarray,
                    frame_ids: tuple[int, int], contact: str, settings: Settings,
                    scale: float) -> Iterator[_Sample]:
    """The closed q, then configurations closed from seeded perturbations of it."""
    yield _Sample(np.array(q, dtype=float), jc, _rank(jc, settings.rank_tolerance))
    free = np.arange(model.nv)
    for delta in _perturbations(model, scale):
        sample, norm, jc_sample = solve_loop(model, data, q + delta, frame_ids, contact, free,
                                             settings.closure_tolerance,
                                             settings.closure_max_iterations)
        if norm <= settings.closure_tolerance:
            yield _Sample(sample, jc_sample, _rank(jc_sample, settings.rank_tolerance))


def generic_rank(samples: Iterator[_Sample]) -> tuple[int, list[_Sample]]:
    """The loop's generic rank: the largest rank of J_c over closed configurations.

    The rank at one closed configuration can be lower than the loop's (at a singular
    pose such as a stretched leg): this takes the largest rank over the assembly and
    configurations closed (every joint free, :func:`solve_loop`) from it plus a uniform
    perturbation of :data:`GENERIC_PERTURBATION` rad, seeded so that loading is
    deterministic. It stops at the first sample whose rank does not exceed the largest
    found before it (a singular pose is not met twice by chance), so a loop whose
    assembly is generic costs one closure. A rank counts the singular values of J_c
    above ``settings.rank_tolerance`` times the largest (``_closed_samples``).

    Args:
        samples: Closed configurations, the assembly first (``_closed_samples``).

    Returns:
        The generic rank and the samples drawn that have it.
    """
    drawn = [next(samples)]
    for sample in samples:
        confirmed = sample.rank <= max(s.rank for s in drawn)
        drawn.append(sample)
        if confirmed:
            break
    rank = max(s.rank for s in drawn)
    return rank, [s for s in drawn if s.rank == rank]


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
    """A closed configuration near q = 0 and its constraint Jacobian.

    From q = 0 the passive joints are moved first (the motors held at 0), then every
    joint. A start where every link lies on one line (a written five-bar's q = 0) stops
    both solves at once: the residual along that line is normal to every motion. Then
    the same is tried from seeded perturbations of the passive joints (the passive solve
    for ``settings.closure_max_iterations`` only: the motors at 0 need not close the
    loop), until one closes. The motor angles stay 0 when the loop closes there.
    """
    data = model.createData()
    iterations = 10 * settings.closure_max_iterations
    tolerance = settings.closure_tolerance
    passive = np.array([i for i in range(model.nv) if i not in motor_idx], dtype=int)
    every = np.arange(model.nv)
    neutral = pin.neutral(model)
    q, norm, jc = solve_loop(model, data, neutral, frame_ids, contact, passive, tolerance,
                             iterations)
    if norm > tolerance:
        q, norm, jc = solve_loop(model, data, q, frame_ids, contact, every, tolerance,
                                 iterations)
    restarts = 0
    for delta in _perturbations(model, 1.0):
        if norm <= tolerance:
            break
        restarts += 1
        start = neutral.copy()
        start[passive] += delta[passive]  # the motors still at 0
        q, norm, jc = solve_loop(model, data, start, frame_ids, contact, passive, tolerance,
                                 settings.closure_max_iterations)
        if norm > tolerance:
            q, norm, jc = solve_loop(model, data, q, frame_ids, contact, every, tolerance,
                                     iterations)
    if norm > tolerance:
        raise RobotFileError(
            f"the loop of {source} does not close: the closure residual stays at {norm:.3g} "
            f"(m, rad) after Levenberg-Marquardt iterations from q = 0 and from {restarts} "
            f"random perturbations of it")
    return q, jc


def analyse_loop(model: pin.Model, motor_joints: tuple[str, ...], frame_ids: tuple[int, int],
                 contact: str, effector: str | None, settings: Settings, source=None
                 ) -> LoopModel:
    """Check a general single loop and read its plane and effector (module docstring).

    Raises:
        RobotFileError: On an unknown contact type or effector frame, a loop that does
            not close, a mobility below the declared motors, a motor that cannot move the
            loop, motors that are not independent coordinates of the loop, or extra free
            motions that are not free spins, move the effector or carry no inertia
            (:func:`free_motions`).
    """
    if contact not in CONTACT_TYPES:
        raise RobotFileError(
            f"closure type {contact!r} is not supported; valid types: {list(CONTACT_TYPES)}")
    effector_id = _effector(model, effector, frame_ids[0])
    motor_idx = tuple(int(model.joints[model.getJointId(j)].idx_v) for j in motor_joints)
    q, jc = _assemble(model, frame_ids, contact, motor_idx, settings, source)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    chain_a, chain_b = _base_joints(model, frame_ids)
    loop_joints = chain_a + chain_b
    points = [data.oMi[j].translation for j in loop_joints] + [data.oMf[frame_ids[0]].translation]
    scale = max(float(np.linalg.norm(p - r)) for p in points for r in points) or 1.0
    base_a = data.oMi[chain_a[0]].translation
    base_b = data.oMi[chain_b[0]].translation if chain_b else data.oMf[frame_ids[1]].translation
    first_motor = model.getJointId(motor_joints[0]) if motor_joints else loop_joints[0]
    axis = revolute_axis(model.joints[first_motor])
    normal = (data.oMi[first_motor].rotation @ axis if axis is not None
              else np.array([0.0, 0.0, 1.0]))
    e1, e2 = plane_axes(normal)
    samples = _closed_samples(model, data, q, jc, frame_ids, contact, settings, scale)
    rank, generic = generic_rank(samples)
    mobility = model.nv - rank
    if mobility < len(motor_joints):
        raise RobotFileError(_mobility_message(model, motor_joints, mobility, rank, contact))
    # The motors must be coordinates of the loop on some branch through the assembly (a
    # singular assembly can join branches, e.g. coincident legs on a common base).
    errors = []
    for sample in itertools.chain(generic, (s for s in samples if s.rank == rank)):
        error = _motor_error(model, motor_joints, motor_idx, sample.jc, rank, contact, settings)
        if error is None:
            break
        errors.append(error)
    else:
        raise errors[0]
    free_idx: tuple[int, ...] = ()
    if mobility > len(motor_joints):
        free_idx = free_motions(model, data, sample.q, sample.jc, rank, motor_idx,
                                frame_ids, effector_id, settings, scale,
                                _mobility_message(model, motor_joints, mobility, rank, contact))
    if rank > _rank(jc, settings.rank_tolerance):  # a singular assembly: start generic
        q = sample.q
    free_names = tuple(model.names[_joint_of(model, i)] for i in free_idx)
    return LoopModel(contact, (int(frame_ids[0]), int(frame_ids[1])), effector_id,
                     _point((base_a + base_b) / 2.0), (_point(e1), _point(e2)), rank, mobility,
                     scale, tuple(map(float, q)), free_names, free_idx)


def _mobility_message(model: pin.Model, motor_joints: tuple[str, ...], mobility: int,
                      rank: int, contact: str) -> str:
    """Why the loop's mobility and its motors do not fit (the count, with its joints)."""
    return (f"the closure leaves {mobility} free motions ({model.nv} joints minus {rank} "
            f"independent closure equations) but {len(motor_joints)} motors are declared "
            f"({list(motor_joints)}); they must be equal (the degree of mobility of the "
            f"{contact} loop of joints {list(model.names[1:])}, from the rank of its "
            f"constraint Jacobian at generic closed configurations)")


def _joint_of(model: pin.Model, idx_v: int) -> int:
    """The joint whose velocity index is ``idx_v``."""
    return next(j for j in range(1, model.njoints) if model.joints[j].idx_v == idx_v)


def free_motions(model: pin.Model, data: pin.Data, q: np.ndarray, jc: np.ndarray, rank: int,
                 motor_idx: tuple[int, ...], frame_ids: tuple[int, int], effector_id: int,
                 settings: Settings, scale: float, count_message: str = ""
                 ) -> tuple[int, ...]:
    """The free joints of a loop whose mobility exceeds its motors (module docstring).

    At a generic closed configuration q, with N a unit basis of the null space of J_c:
    the motions left with the motors held (the null space of ``[J_c; E_motors]``) must
    move no joint origin, neither closure frame and not the effector, and must carry
    inertia; the free joints
    are the passive joints, in tree order, each taken when its row of N raises the rank
    of the motors' rows and those taken before.

    Args:
        model: Pinocchio model of the tree.
        data: Its data (scratch).
        q: A generic closed configuration [rad].
        jc: The constraint Jacobian there.
        rank: Its (generic) rank.
        motor_idx: Velocity indices of the motors (independent coordinates: checked).
        frame_ids: The two closure frames.
        effector_id: The effector frame.
        settings: ``rank_tolerance``.
        scale: The loop's length scale [m].
        count_message: The mobility count, first sentence of the error that the motions
            are not free spins.

    Returns:
        The free joints' velocity indices, in tree order.

    Raises:
        RobotFileError: If the motions left with the motors held move a joint of the
            loop, a closure frame or the effector, or carry no inertia.
    """
    nv, tol = model.nv, settings.rank_tolerance
    held = np.vstack([jc, np.eye(nv)[list(motor_idx)]])
    u, sigma, vt = np.linalg.svd(held)
    kept = int(np.sum(sigma > tol * sigma[0]))
    spins = vt[kept:].T  # (nv, mobility - motors), orthonormal
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    points = [(f"joint {model.names[j]!r}", pin.getJointJacobian(model, data, j, _LWA))
              for j in range(1, model.njoints)]
    points += [(f"closure frame {model.frames[k].name!r}",
                pin.getFrameJacobian(model, data, k, _LWA)) for k in frame_ids]
    for what, jacobian in points:
        if float(np.max(np.abs(jacobian[:3] @ spins))) > tol * scale:
            raise RobotFileError(
                f"{count_message}; a loop with more free motions than motors loads only if "
                f"the extra ones are free spins, which move no joint of the loop and not "
                f"its closure frames with the motors held (a tip body turning on its own "
                f"axis), but with the motors held the loop still moves {what}")
    moving = [f.name for k, f in enumerate(model.frames)
              if float(np.max(np.abs(pin.getFrameJacobian(model, data, k, _LWA)[:3] @ spins)))
              > tol * scale]
    if model.frames[effector_id].name in moving:
        still = [f.name for f in model.frames if f.name not in moving][1:]
        raise RobotFileError(
            f"effector frame {model.frames[effector_id].name!r} moves with the loop's free "
            f"spin (it is off the spinning body's axis), so the endpoint is not a function "
            f"of the motor angles; name an effector the free spin does not move in the "
            f"sidecar (effector: ...); valid frames: {still}")
    null = np.linalg.svd(jc)[2][rank:].T  # (nv, mobility)
    chosen = list(motor_idx)
    free: list[int] = []
    for i in range(nv):
        if i in chosen or len(chosen) == null.shape[1]:
            continue
        if np.linalg.matrix_rank(null[chosen + [i]], tol=tol) > len(chosen):
            chosen.append(i)
            free.append(i)
    mass = pin.crba(model, data, q)
    s = _chart_map(nv, np.array(chosen), jc)
    h = s.T @ mass @ s
    n = len(motor_idx)
    h_free = np.linalg.eigvalsh(h[n:, n:])
    largest = float(np.max(np.linalg.eigvalsh(h)))
    if h_free[0] <= FREE_INERTIA * largest:
        names = [model.names[_joint_of(model, i)] for i in free]
        raise RobotFileError(
            f"the free spin of joints {names} carries no inertia (smallest eigenvalue of its "
            f"mass matrix {h_free[0]:.3g} kg m^2, below {FREE_INERTIA:g} times the loop's "
            f"largest, {largest:.3g} kg m^2): its speed is undetermined; give the spinning "
            f"body a rotational inertia about its axis, or declare the joint a motor")
    return tuple(free)


def _chart_map(nv: int, chart: np.ndarray, jc: np.ndarray) -> np.ndarray:
    """``S = d q_tree / d q_chart`` (nv, len(chart)): the chart's joints free, the rest solved."""
    rest = np.array([i for i in range(nv) if i not in set(chart.tolist())], dtype=int)
    s = np.zeros((nv, len(chart)))
    s[chart, np.arange(len(chart))] = 1.0
    s[rest] = -np.linalg.pinv(jc[:, rest]) @ jc[:, chart]
    return s


def plane_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The plane's in-plane unit axes ``(e_1, e_2)`` for a normal n (module docstring).

    ``e_1`` is the world x axis projected on the plane, or the world y axis if n is
    within 45 degrees of x (a fixed rule: the axes depend on the normal only, never on
    where the joints happen to be), and ``e_2 = n x e_1``.
    """
    normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    reference = np.eye(3)[0] if abs(float(normal[0])) < math.sqrt(0.5) else np.eye(3)[1]
    e1 = reference - normal * float(normal @ reference)
    e1 = e1 / np.linalg.norm(e1)
    return e1, np.cross(normal, e1)


def _motor_error(model: pin.Model, motor_joints: tuple[str, ...], motor_idx: tuple[int, ...],
                 jc: np.ndarray, rank: int, contact: str, settings: Settings
                 ) -> RobotFileError | None:
    """Why the motors are not coordinates of the loop at a pose of J_c, or None if they are.

    Each motor must move the loop and together they must be independent coordinates
    of it (with free joints, :func:`free_motions`, they fix all but the free spins).
    """
    null = np.linalg.svd(jc)[2][rank:].T  # (nv, mobility)
    rows = null[list(motor_idx)]
    for name, row in zip(motor_joints, rows, strict=True):
        if float(np.linalg.norm(row)) < settings.rank_tolerance:
            return RobotFileError(
                f"motor {name!r} cannot move the loop: the {contact} closure locks it (its "
                f"speed is zero in every motion of the loop); valid motors are joints the "
                f"loop moves: {_moving_joints(model, null, settings)}")
    if motor_idx and np.linalg.matrix_rank(rows, tol=settings.rank_tolerance) < len(motor_idx):
        return RobotFileError(
            f"motors {list(motor_joints)} are not independent coordinates of the loop: "
            "fixing them does not fix the loop (the passive joints keep a free motion)")
    return None


def _moving_joints(model: pin.Model, null: np.ndarray, settings: Settings) -> list[str]:
    """Names of the joints whose speed is not zero in some motion of the loop."""
    return [model.names[j] for j in range(1, model.njoints)
            if float(np.linalg.norm(null[model.joints[j].idx_v])) >= settings.rank_tolerance]


def _point(vector: np.ndarray) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats."""
    return (float(vector[0]), float(vector[1]), float(vector[2]))
