"""A robot on Pinocchio: the kinematic tree, its loop closure and motor coordinates.

:class:`Robot` wraps a Pinocchio model of the robot's *tree* (two open chains for a
five-bar) and, when the robot has a loop, the closure constraint ``p_a(q) = p_b(q)``
between two frames. Everything in *motor coordinates* ``q = (q_L, q_R)`` [rad] comes
from Pinocchio:

- the full tree configuration: passive angles solved from the closure by Newton
  iterations on the constraint Jacobian;
- the null-space map ``S = d q_tree / d q_motor`` of the constraint Jacobian
  ``J_c = [J_a, J_p]``, ``S = [I; -J_p^{-1} J_a]``;
- the motor-coordinate mass matrix ``H = S^T M S`` with ``M`` from ``crba`` and the bias
  ``S^T rnea(q, S v, a_0)`` with ``a_0`` the passive accelerations that keep the loop
  closed when the motors do not accelerate, so that ``tau = H a + bias``.

A robot without a loop (a serial URDF with no sidecar) is the plain tree: every joint is
a motor and ``S = I``.

When the compiled engine is available (:mod:`pinfivebar._compiled`), ``mass_matrix``,
``bias_forces``, ``forward_dynamics``, ``inverse_dynamics`` and ``motor_dynamics`` run
the same steps in C++ on Pinocchio's templates; the Python code here is the fallback,
raises the package's errors where the engine fails, and is the engine's test reference.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ._compiled import make_engine
from ._validation import as_vector
from .exceptions import (
    ClosureError,
    InvalidInputError,
    RobotFileError,
    SingularityError,
    WorkspaceError,
)
from .modes import ASSEMBLY_MODES, WORKING_MODES, check_assembly_mode, check_working_mode

__all__ = ["MotorDynamics", "Robot"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Closure residual [m] at which the Newton solve stops.
CLOSURE_TOLERANCE = 1e-13
#: Determinants below this (relative to the link lengths squared) count as singular.
SINGULAR_TOLERANCE = 1e-9
_FLOAT64 = np.dtype(np.float64)


class MotorDynamics(NamedTuple):
    """Dynamics and kinematics terms at one state, in motor coordinates.

    Attributes:
        mass_matrix: H(q), shape (n, n) [kg m^2].
        bias_forces: Coriolis, centrifugal and gravity torques, shape (n,) [N m].
        jacobian: Endpoint Jacobian dx/dq, shape (2, n) [m/rad] (closed robots).
        jacobian_derivative: Its time derivative, shape (2, n) [m/(rad s)].
    """

    mass_matrix: np.ndarray
    bias_forces: np.ndarray
    jacobian: np.ndarray | None
    jacobian_derivative: np.ndarray | None


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    """Z component of the cross product of two planar vectors."""
    return float(a[0] * b[1] - a[1] * b[0])


def _wrap(angle: float) -> float:
    """Wrap an angle to (-pi, pi] [rad]."""
    return math.atan2(math.sin(angle), math.cos(angle))


class _Leg(NamedTuple):
    """Planar parameters of one leg, read off the Pinocchio model at q = 0."""

    motor: np.ndarray  # motor axis position (x, y) [m]
    proximal: float  # motor axis to passive axis [m]
    distal: float  # passive axis to closure frame [m]
    motor_sign: float  # +1 if the motor axis is +z in the world
    passive_sign: float  # +1 if the passive axis is +z in the world
    proximal_offset: float  # angle of (elbow - motor) at q = 0 [rad]
    distal_offset: float  # angle of (tip - elbow) at q = 0 [rad]


class Robot:
    """A robot tree in Pinocchio, with an optional loop closure, in motor coordinates.

    Use :func:`pinfivebar.load_robot` to build one from a URDF and its sidecar.

    Attributes:
        model: Pinocchio model of the tree.
        data: Pinocchio data used by this robot's methods.
        source: File the robot was loaded from, if any.
        motor_joints: Names of the actuated joints, in motor-coordinate order.
        closure_frames: Names of the two frames that coincide, or None for a tree.
        working_mode: Elbow signs used by :meth:`inverse_kinematics` (see
            :mod:`pinfivebar.modes`).
        assembly_mode: Side on which the distal links meet, used by
            :meth:`full_configuration`.
        effort_limit: Motor torque limits from the URDF in [N m], shape (n,).

    The closed tree configuration, S and H of the last motor angles asked for are cached,
    so that several terms at one state cost one closure solve and one ``crba``.
    """

    def __init__(
        self,
        model: pin.Model,
        motor_joints: list[str] | tuple[str, ...],
        closure_frames: tuple[str, str] | None = None,
        *,
        source: str | Path | None = None,
        working_mode: str = "+-",
        assembly_mode: str = "+",
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.source = Path(source) if source is not None else None
        if model.nq != model.nv:
            raise RobotFileError(
                f"pinfivebar needs one-degree-of-freedom joints (nq == nv); got nq={model.nq}, "
                f"nv={model.nv} in {self.source}")
        names = list(model.names)
        for joint in motor_joints:
            if joint not in names:
                raise RobotFileError(
                    f"motor joint {joint!r} does not exist; available joints: {names[1:]}")
        self.motor_joints = tuple(motor_joints)
        self.motor_v_idx = np.array([model.joints[model.getJointId(j)].idx_v
                                     for j in motor_joints], dtype=int)
        self.passive_v_idx = np.array([i for i in range(model.nv) if i not in self.motor_v_idx],
                                      dtype=int)
        self.n_motors = len(motor_joints)
        self.effort_limit = np.array(model.effortLimit)[self.motor_v_idx].copy()
        self.velocity_limit = np.array(model.velocityLimit)[self.motor_v_idx].copy()
        self._zero_nv = np.zeros(model.nv)
        # Work arrays for the tree velocity S v and the accelerations S_dot v (closed robots).
        self._v_tree = np.zeros(model.nv)
        self._a_tree = np.zeros(model.nv)
        self._motor_shape = (self.n_motors,)
        self._clear_cache()
        self.closure_frames = None if closure_frames is None else tuple(closure_frames)
        if self.closure_frames is None:
            if len(self.passive_v_idx):
                raise RobotFileError(
                    f"a robot without a loop closure must actuate every joint; "
                    f"{len(self.passive_v_idx)} joints are not motors")
            self._frame_ids: tuple[int, int] | None = None
            self.endpoint_frame = model.frames[len(model.frames) - 1].name
            self._endpoint_id = model.nframes - 1
        else:
            self._setup_closure()
        self.working_mode = working_mode
        self.assembly_mode = assembly_mode
        check_working_mode(working_mode)
        check_assembly_mode(assembly_mode)
        # The same tree in C++ (pinfivebar._engine), or None: then everything runs here.
        self._engine = make_engine(self)

    # ----------------------------------------------------------------- set-up
    def _setup_closure(self) -> None:
        model = self.model
        frame_names = [f.name for f in model.frames]
        ids = []
        for name in self.closure_frames:
            if not model.existFrame(name):
                raise RobotFileError(
                    f"closure frame {name!r} does not exist; available frames: {frame_names}")
            ids.append(model.getFrameId(name))
        self._frame_ids = (ids[0], ids[1])
        self._endpoint_id = ids[0]
        self.endpoint_frame = self.closure_frames[0]
        ja, jb = (model.frames[i].parentJoint for i in ids)
        common = set(model.supports[ja]) & set(model.supports[jb])
        if common != {0}:
            shared = [model.names[j] for j in sorted(common) if j != 0]
            raise RobotFileError(
                f"closure frames {self.closure_frames[0]!r} and {self.closure_frames[1]!r} are on "
                f"the same chain (they share joints {shared}); a loop closure joins two chains")
        # Degrees of freedom left by the closure: nv - rank(J_c) must equal the motors.
        rng = np.random.default_rng(0)
        q = rng.uniform(-1.0, 1.0, model.nq)
        jc = self._closure_jacobian3(q)
        rank = int(np.linalg.matrix_rank(jc, tol=1e-9))
        free = model.nv - rank
        if free != self.n_motors:
            raise RobotFileError(
                f"the closure leaves {free} free motions ({model.nv} joints minus {rank} "
                f"independent closure equations) but {self.n_motors} motors are declared "
                f"({list(self.motor_joints)}); they must be equal")
        fa, fb = (model.frames[i] for i in ids)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, fa.parentJoint,
                                      fa.placement, fb.parentJoint, fb.placement, _LWA)
        self._constraint_models = pin.StdVec_RigidConstraintModel()
        self._constraint_models.append(cm)
        self._constraint_datas = pin.StdVec_RigidConstraintData()
        self._constraint_datas.append(cm.createData())
        self._constraint_data = self.model.createData()
        pin.initConstraintDynamics(model, self._constraint_data, self._constraint_models,
                                   self._constraint_datas)
        # A 3-D point constraint on a planar loop has a redundant (normal) row: its
        # Delassus matrix is singular, so the proximal solver needs mu > 0.
        self._prox = pin.ProximalSettings(1e-14, 1e-14, 1e-9, 20)
        self._legs = self._read_legs()
        # The same with the motor position as a tuple of floats, for _assembly_guess.
        self._leg_floats = tuple(leg._replace(motor=tuple(leg.motor.tolist()))
                                 for leg in self._legs)
        # Passive velocity indices in leg order (the closure frames' order), which need not
        # be the tree's order: _assembly_guess writes leg k's passive angle at index k.
        self.passive_v_idx = np.array(
            [model.joints[model.frames[f].parentJoint].idx_v for f in self._frame_ids], dtype=int)
        lengths = [leg.proximal for leg in self._legs] + [leg.distal for leg in self._legs]
        self._length_scale = max(lengths)
        self._det_tolerance = SINGULAR_TOLERANCE * self._length_scale**2
        # The four tree indices as ints: motors and passive joints in leg order.
        self._motor_idx = (int(self.motor_v_idx[0]), int(self.motor_v_idx[1]))
        self._passive_idx = (int(self.passive_v_idx[0]), int(self.passive_v_idx[1]))

    def _read_legs(self) -> tuple[_Leg, _Leg] | None:
        """Planar parameters of the two legs, or None if the tree is not a planar five-bar."""
        model, data = self.model, self.model.createData()
        if model.nv != 4 or self.n_motors != 2:
            raise RobotFileError(
                f"a closed robot must be a planar five-bar (4 joints, 2 motors); got "
                f"{model.nv} joints and motors {list(self.motor_joints)}")
        q0 = np.zeros(model.nq)
        pin.forwardKinematics(model, data, q0)
        pin.updateFramePlacements(model, data)
        legs = []
        for fid, motor_name in zip(self._frame_ids, self.motor_joints, strict=True):
            passive = model.frames[fid].parentJoint
            motor = model.getJointId(motor_name)
            if model.parents[passive] != motor or model.parents[motor] != 0:
                raise RobotFileError(
                    f"not a planar five-bar: frame {model.frames[fid].name!r} must hang from a "
                    f"passive joint whose parent is motor {motor_name!r} on the base")
            signs = []
            for j in (motor, passive):
                jm = model.joints[j]
                axis = self._joint_axis(jm)
                if axis is None:
                    raise RobotFileError(
                        f"not a planar five-bar: joint {model.names[j]!r} is not revolute")
                world_axis = data.oMi[j].rotation @ axis
                if abs(abs(world_axis[2]) - 1.0) > 1e-9:
                    raise RobotFileError(
                        f"not a planar five-bar: joint {model.names[j]!r} axis "
                        f"{world_axis.round(6).tolist()} is not normal to the x-y plane")
                signs.append(math.copysign(1.0, world_axis[2]))
            a = data.oMi[motor].translation
            e = data.oMi[passive].translation
            t = data.oMf[fid].translation
            legs.append(_Leg(a[:2].copy(), float(np.hypot(*(e - a)[:2])),
                             float(np.hypot(*(t - e)[:2])), signs[0], signs[1],
                             math.atan2(e[1] - a[1], e[0] - a[0]),
                             math.atan2(t[1] - e[1], t[0] - e[0])))
        za, zb = (data.oMf[f].translation[2] for f in self._frame_ids)
        if abs(za - zb) > 1e-9:
            raise RobotFileError(
                f"not a planar five-bar: closure frames lie at heights {za} and {zb} m")
        return legs[0], legs[1]

    @staticmethod
    def _joint_axis(jm: pin.JointModel) -> np.ndarray | None:
        shortname = jm.shortname()
        fixed = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
                 "JointModelRZ": (0.0, 0.0, 1.0)}
        if shortname in fixed:
            return np.array(fixed[shortname])
        if shortname == "JointModelRevoluteUnaligned":
            return np.array(jm.extract().axis)
        return None

    # ----------------------------------------------------------------- properties
    @property
    def is_closed(self) -> bool:
        """True if the robot has a loop closure."""
        return self.closure_frames is not None

    @property
    def working_modes(self) -> tuple[str, ...]:
        """The valid working modes (inverse kinematics branches)."""
        return WORKING_MODES if self.is_closed else ()

    @property
    def assembly_modes(self) -> tuple[str, ...]:
        """The valid assembly modes (forward kinematics branches)."""
        return ASSEMBLY_MODES if self.is_closed else ()

    def with_modes(self, working_mode: str | None = None,
                   assembly_mode: str | None = None) -> Robot:
        """A copy of this robot in other working and/or assembly modes.

        Args:
            working_mode: One of :attr:`working_modes`; None keeps the current one.
            assembly_mode: One of :attr:`assembly_modes`; None keeps the current one.
        """
        return Robot(self.model, self.motor_joints, self.closure_frames, source=self.source,
                     working_mode=working_mode or self.working_mode,
                     assembly_mode=assembly_mode or self.assembly_mode)

    def __reduce__(self) -> tuple:
        """Pickle as the constructor's arguments (the Pinocchio model pickles itself; the
        constraint objects, caches and compiled engine are rebuilt), e.g. for a spawned
        process pool."""
        return (_rebuild_robot, (self.model, self.motor_joints, self.closure_frames,
                                 self.source, self.working_mode, self.assembly_mode))

    def __repr__(self) -> str:
        kind = "five-bar" if self.is_closed else "tree"
        return (f"Robot({self.model.name!r}, {kind}, motors={list(self.motor_joints)}, "
                f"working_mode={self.working_mode!r}, assembly_mode={self.assembly_mode!r})")

    # ----------------------------------------------------------------- closure
    def _closure_jacobian3(self, q_full: np.ndarray) -> np.ndarray:
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q_full)
        fa, fb = self._frame_ids
        return (pin.getFrameJacobian(model, data, fa, _LWA)[:3]
                - pin.getFrameJacobian(model, data, fb, _LWA)[:3])

    def _closure_terms(self, q_full: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closure residual (3,), its planar Jacobian (2, nv) and the endpoint Jacobian (2, nv).

        Leaves ``self.data`` with joint Jacobians and frame placements at ``q_full``.
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q_full)
        pin.updateFramePlacements(model, data)
        fa, fb = self._frame_ids
        ja = pin.getFrameJacobian(model, data, fa, _LWA)[:2]
        jb = pin.getFrameJacobian(model, data, fb, _LWA)[:2]
        residual = data.oMf[fa].translation - data.oMf[fb].translation
        return residual, ja - jb, ja

    def closure_jacobian(self, q_full: np.ndarray) -> np.ndarray:
        """Planar closure constraint Jacobian d(p_a - p_b)/dq_tree, shape (2, nv) [m/rad].

        Args:
            q_full: Tree configuration [rad], shape (nq,).
        """
        self._require_closed("closure_jacobian")
        q_full = as_vector(q_full, self.model.nq, "q_full")
        return self._closure_terms(q_full)[1]

    def closure_residual(self, q_full: np.ndarray) -> float:
        """Distance between the two closure frames at a tree configuration in [m].

        Args:
            q_full: Tree configuration [rad], shape (nq,).
        """
        if not self.is_closed:
            return 0.0
        q_full = as_vector(q_full, self.model.nq, "q_full")
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q_full)
        fa, fb = self._frame_ids
        pa = pin.updateFramePlacement(model, data, fa).translation
        pb = pin.updateFramePlacement(model, data, fb).translation
        return float(np.linalg.norm(pa - pb))

    def closure_residuals(self, q_full: np.ndarray) -> np.ndarray:
        """Closure residuals [m] of a batch of tree configurations, shape (N, nq) -> (N,)."""
        q_full = np.asarray(q_full, dtype=float)
        if not self.is_closed:
            return np.zeros(len(q_full))
        model, data = self.model, self.data
        fa, fb = self._frame_ids
        out = np.empty(len(q_full))
        for i, q in enumerate(q_full):
            pin.forwardKinematics(model, data, q)
            pa = pin.updateFramePlacement(model, data, fa).translation
            pb = pin.updateFramePlacement(model, data, fb).translation
            out[i] = np.linalg.norm(pa - pb)
        return out

    def _elbows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = []
        for leg, angle in zip(self._legs, q, strict=True):
            theta = leg.motor_sign * angle + leg.proximal_offset
            out.append(leg.motor + leg.proximal * np.array([math.cos(theta), math.sin(theta)]))
        return out[0], out[1]

    def _assembly_guess(self, q: np.ndarray) -> np.ndarray:
        """Tree configuration in this robot's assembly mode from the closed-form geometry.

        In Python floats: on 2-vectors each NumPy call costs more than its arithmetic.
        """
        left, right = self._leg_floats
        q_left, q_right = q.tolist()
        t_left = left.motor_sign * q_left + left.proximal_offset
        t_right = right.motor_sign * q_right + right.proximal_offset
        elx = left.motor[0] + left.proximal * math.cos(t_left)
        ely = left.motor[1] + left.proximal * math.sin(t_left)
        erx = right.motor[0] + right.proximal * math.cos(t_right)
        ery = right.motor[1] + right.proximal * math.sin(t_right)
        dx, dy = erx - elx, ery - ely
        dist = math.hypot(dx, dy)
        r1, r2 = left.distal, right.distal
        tiny = 1e-12 * self._length_scale
        if dist < tiny:
            if abs(r1 - r2) < tiny:
                # Equal distal links on one elbow: the loop closes anywhere on a circle.
                raise SingularityError(
                    f"parallel (type 2) singularity at q = {q.tolist()} rad: det J_p = 0 m^2 "
                    f"(the elbows coincide and the distal links are both {r1:.6g} m long, so "
                    "the endpoint is undetermined)", q=q, kind="type 2", measure=0.0)
            raise ClosureError(
                f"the loop cannot close at q = {q.tolist()} rad: the elbows coincide but the "
                f"distal links ({r1:.6g} m, {r2:.6g} m) meet only between {abs(r1 - r2):.6g} "
                f"and {r1 + r2:.6g} m", q=q, residual=abs(r1 - r2))
        a = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist)
        h2 = r1 * r1 - a * a
        gap = dist - (r1 + r2) if dist > r1 + r2 else abs(r1 - r2) - dist
        if h2 < 0.0 and gap <= tiny:
            h2 = 0.0  # distal links aligned (stretched or folded) up to round-off
        if h2 < 0.0:
            raise ClosureError(
                f"the loop cannot close at q = {q.tolist()} rad: the elbows are {dist:.6g} m "
                f"apart but the distal links ({r1:.6g} m, {r2:.6g} m) meet only between "
                f"{abs(r1 - r2):.6g} and {r1 + r2:.6g} m (off by {gap:.3g} m)",
                q=q, residual=gap)
        sigma = check_assembly_mode(self.assembly_mode)
        ux, uy = dx / dist, dy / dist
        hs = sigma * math.sqrt(h2)
        px = elx + a * ux + hs * -uy
        py = ely + a * uy + hs * ux
        values = [0.0] * self.model.nq
        (m0, m1), (p0, p1) = self._motor_idx, self._passive_idx
        values[m0], values[m1] = q_left, q_right
        for p, leg, ex, ey, angle in ((p0, left, elx, ely, q_left),
                                      (p1, right, erx, ery, q_right)):
            theta = math.atan2(py - ey, px - ex)
            # distal direction angle = motor_sign q + passive_sign p + distal_offset
            values[p] = _wrap(leg.passive_sign * (theta - leg.motor_sign * angle
                                                  - leg.distal_offset))
        return np.array(values)

    # ----------------------------------------------------------------- motor coordinates
    # Everything that depends on the motor angles alone -- the closed tree configuration,
    # the closure Jacobians there, S, J_p^-1 and H -- is cached for the last motor angles
    # (a controller and an integrator stage ask for several terms at one state). The key
    # ``_cache_q`` is the motor angles as a tuple of floats; None empties the cache.
    def _clear_cache(self) -> None:
        """Forget the cached state."""
        self._cache_q: tuple[float, ...] | None = None
        self._cache_full: np.ndarray | None = None
        # Planar closure Jacobian J_c as lists of floats, and the endpoint Jacobian (2, nv).
        self._cache_jacobians: tuple[list[list[float]], np.ndarray] | None = None
        self._cache_s: np.ndarray | None = None
        self._cache_sp: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._cache_jp_inv: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._cache_h: np.ndarray | None = None
        self._cache_h_items: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def _set_cache(self, key: tuple[float, ...], q_full: np.ndarray,
                   jacobians: tuple[list[list[float]], np.ndarray] | None) -> None:
        """Cache a tree configuration (and, if known, its closure Jacobians) for ``key``."""
        self._clear_cache()
        self._cache_full, self._cache_jacobians = q_full, jacobians
        self._cache_q = key

    def _motor_vector(self, value: np.ndarray, name: str) -> tuple[np.ndarray, list[float]]:
        """``as_vector(value, n, name)`` and its items as floats.

        A finite float64 array of the right shape is returned as it is, after a check of
        its items with :func:`math.isfinite` (cheaper than NumPy's on two numbers).
        """
        if (type(value) is np.ndarray and value.dtype is _FLOAT64
                and value.shape == self._motor_shape):
            items = value.tolist()
            if math.isfinite(sum(items)):  # false for inf and nan items (and overflow)
                return value, items
        value = as_vector(value, self.n_motors, name)
        return value, value.tolist()

    def _closed(self, q: np.ndarray, items: list[float]) -> np.ndarray:
        """Cached closed tree configuration at motor angles q (solved on a cache miss)."""
        key = tuple(items)
        if key != self._cache_q:
            q_full, jacobians = self._solve_closure(q)
            self._set_cache(key, q_full, jacobians)
        return self._cache_full

    def _frame_jacobians(self) -> tuple[list[list[float]], np.ndarray]:
        """J_c (as lists) and the endpoint Jacobian (2, nv), after computeJointJacobians."""
        model, data = self.model, self.data
        fa, fb = self._frame_ids
        ja = pin.getFrameJacobian(model, data, fa, _LWA)[:2]
        jb = pin.getFrameJacobian(model, data, fb, _LWA)[:2]
        return (ja - jb).tolist(), ja

    def _solve_closure(self, q: np.ndarray
                       ) -> tuple[np.ndarray, tuple[list[list[float]], np.ndarray]]:
        """Closed tree configuration at motor angles q and the closure Jacobians there.

        Newton iterations on the passive columns of the closure Jacobian, from the
        closed-form assembly.
        """
        model, data = self.model, self.data
        fa, fb = self._frame_ids
        p0, p1 = self._passive_idx
        q_full = self._assembly_guess(q)
        for _ in range(20):
            pin.computeJointJacobians(model, data, q_full)  # and the joint placements
            xa, ya, za = pin.updateFramePlacement(model, data, fa).translation.tolist()
            xb, yb, zb = pin.updateFramePlacement(model, data, fb).translation.tolist()
            rx, ry, rz = xa - xb, ya - yb, za - zb
            jacobians = self._frame_jacobians()
            norm = math.sqrt(rx * rx + ry * ry + rz * rz)
            if norm <= CLOSURE_TOLERANCE:
                return q_full, jacobians
            (j00, j01, j10, j11) = self._passive_block(jacobians[0])
            det = j00 * j11 - j01 * j10
            if abs(det) < self._det_tolerance:
                raise self._type2_error(det, q)
            q_full[p0] -= (j11 * rx - j01 * ry) / det
            q_full[p1] -= (j00 * ry - j10 * rx) / det
        raise ClosureError(
            f"Newton iterations on the closure did not converge at q = {q.tolist()} rad "
            f"(residual {norm:.3g} m)", q=q, residual=norm)

    def _passive_block(self, jc: list[list[float]]) -> tuple[float, float, float, float]:
        """J_p, the passive columns of J_c, row by row."""
        p0, p1 = self._passive_idx
        return jc[0][p0], jc[0][p1], jc[1][p0], jc[1][p1]

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Tree configuration for given motor angles, with the loop closed.

        The passive angles start from the closed-form intersection of the distal links
        in this robot's assembly mode and are refined by Newton iterations on the
        passive columns of the closure Jacobian until the residual is below 1e-13 m.

        Args:
            q: Motor angles [rad], shape (n,).

        Returns:
            Tree configuration [rad], shape (nq,).

        Raises:
            ClosureError: If the loop cannot close at these motor angles.
            SingularityError: If the passive closure Jacobian is singular (type 2).
        """
        q, items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            return q.copy()
        return self._closed(q, items).copy()

    def _type2_error(self, det: float, q: np.ndarray) -> SingularityError:
        """The error for a passive closure Jacobian with determinant ``det`` [m^2] at q."""
        return SingularityError(
            f"parallel (type 2) singularity at q = {q.tolist()} rad: det J_p = {det:.3e} "
            "m^2 (the distal links are aligned and the loop gains an uncontrolled motion)",
            q=q, kind="type 2", measure=det)

    def _check_type2(self, jp: np.ndarray, q: np.ndarray) -> None:
        """Raise a SingularityError if the passive closure Jacobian ``jp`` (2, 2) is singular."""
        (j00, j01), (j10, j11) = np.asarray(jp, dtype=float).tolist()
        det = j00 * j11 - j01 * j10
        if abs(det) < self._det_tolerance:
            raise self._type2_error(det, q)

    def _remember(self, q: np.ndarray, q_full: np.ndarray) -> None:
        """Cache a closed tree configuration for motor angles ``q`` (used by the simulator).

        ``q_full`` is used as it is (not re-solved); S and H follow from it when asked for.
        """
        key = tuple(np.asarray(q, dtype=float).tolist())
        self._set_cache(key, q_full, None)
        if self._engine is not None:
            self._engine.remember(*key, q_full)

    def _cached_null_space(self, q: np.ndarray) -> np.ndarray:
        """S at the cached configuration (of motor angles q), computed once per state.

        Raises:
            SingularityError: If the passive closure Jacobian is singular (type 2).
        """
        s = self._cache_s
        if s is not None:
            return s
        if self._cache_jacobians is None:  # a configuration from _remember
            pin.computeJointJacobians(self.model, self.data, self._cache_full)
            self._cache_jacobians = self._frame_jacobians()
        jc = self._cache_jacobians[0]
        (m0, m1), (p0, p1) = self._motor_idx, self._passive_idx
        j00, j01, j10, j11 = self._passive_block(jc)
        det = j00 * j11 - j01 * j10
        if abs(det) < self._det_tolerance:
            raise self._type2_error(det, q)
        # J_p^-1 = [[j11, -j01], [-j10, j00]] / det; the passive rows of S are -J_p^-1 J_a.
        i00, i01, i10, i11 = j11 / det, -j01 / det, -j10 / det, j00 / det
        a00, a01, a10, a11 = jc[0][m0], jc[0][m1], jc[1][m0], jc[1][m1]
        sp = (-(i00 * a00 + i01 * a10), -(i00 * a01 + i01 * a11),
              -(i10 * a00 + i11 * a10), -(i10 * a01 + i11 * a11))
        rows: list[tuple[float, float]] = [(0.0, 0.0)] * self.model.nv
        rows[m0], rows[m1] = (1.0, 0.0), (0.0, 1.0)
        rows[p0], rows[p1] = sp[:2], sp[2:]
        s = np.array(rows)
        self._cache_sp, self._cache_jp_inv, self._cache_s = sp, (i00, i01, i10, i11), s
        return s

    def _cached_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """H = S^T M S at the cached configuration (of motor angles q), once per state."""
        h = self._cache_h
        if h is None:
            s = self._cached_null_space(q)
            h = s.T @ pin.crba(self.model, self.data, self._cache_full) @ s
            self._cache_h_items = tuple(h.ravel().tolist())
            self._cache_h = h
        return h

    def null_space(self, q: np.ndarray) -> np.ndarray:
        """Map S from motor velocities to tree velocities, shape (nv, n).

        ``v_tree = S v`` keeps the loop closed: ``J_c S = 0``.

        Args:
            q: Motor angles [rad], shape (n,).
        """
        q, items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            return np.eye(self.model.nv)
        self._closed(q, items)
        return self._cached_null_space(q).copy()

    def full_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Tree velocity S(q) v [rad/s] for motor angles q [rad] and speeds v [rad/s]."""
        v = as_vector(v, self.n_motors, "v")
        return self.null_space(q) @ v

    # ----------------------------------------------------------------- dynamics
    def _cached_bias(self, q: np.ndarray, v: list[float]) -> tuple[float, float]:
        """S^T rnea(q_tree, S v, a_0) at the cached configuration (motor speeds v as floats).

        ``a_0 = S_dot v``: zero motor accelerations and the passive ones that keep the
        loop closed, ``-J_p^-1 (J_c_dot v_tree)``. ``J_c_dot v_tree`` is the difference of
        the two closure frames' classical accelerations when the tree accelerations are 0.
        """
        if self._cache_s is None:
            self._cached_null_space(q)
        model, data = self.model, self.data
        fa, fb = self._frame_ids
        (m0, m1), (p0, p1) = self._motor_idx, self._passive_idx
        s00, s01, s10, s11 = self._cache_sp
        q_full, v_full, a_0 = self._cache_full, self._v_tree, self._a_tree
        v0, v1 = v
        v_full[m0], v_full[m1] = v0, v1  # S v
        v_full[p0], v_full[p1] = s00 * v0 + s01 * v1, s10 * v0 + s11 * v1
        pin.forwardKinematics(model, data, q_full, v_full, self._zero_nv)
        dx, dy, _ = (pin.getFrameClassicalAcceleration(model, data, fa, _LWA)
                     - pin.getFrameClassicalAcceleration(model, data, fb, _LWA)).linear.tolist()
        i00, i01, i10, i11 = self._cache_jp_inv
        a_0[p0], a_0[p1] = -(i00 * dx + i01 * dy), -(i10 * dx + i11 * dy)
        t = pin.rnea(model, data, q_full, v_full, a_0).tolist()
        return t[m0] + s00 * t[p0] + s10 * t[p1], t[m1] + s01 * t[p0] + s11 * t[p1]

    def motor_dynamics(self, q: np.ndarray, v: np.ndarray) -> MotorDynamics:
        """Mass matrix, bias forces, endpoint Jacobian and its derivative in one pass.

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).

        Returns:
            The terms at this state (see :class:`MotorDynamics`).
        """
        v, v_items = self._motor_vector(v, "v")
        q, q_items = self._motor_vector(q, "q")
        model, data = self.model, self.data
        if self._frame_ids is None:
            h = pin.crba(model, data, q)
            bias = pin.nonLinearEffects(model, data, q, v).copy()
            return MotorDynamics(h.copy(), bias, None, None)
        if self._engine is not None:
            try:
                return MotorDynamics(*self._engine.motor_dynamics(*q_items, *v_items))
            except RuntimeError:  # the Python path below raises the package's error
                pass
        q_full = self._closed(q, q_items)
        s = self._cached_null_space(q)
        h = self._cached_mass_matrix(q)
        bias = np.array(self._cached_bias(q, v_items))
        # Time variation of the Jacobians gives both J_c_dot (for S_dot) and J_dot.
        pin.computeJointJacobiansTimeVariation(model, data, q_full, s @ v)
        fa, fb = self._frame_ids
        dja = pin.getFrameJacobianTimeVariation(model, data, fa, _LWA)[:2]
        djb = pin.getFrameJacobianTimeVariation(model, data, fb, _LWA)[:2]
        jp_inv = np.array(self._cache_jp_inv).reshape(2, 2)
        s_dot = np.zeros_like(s)
        s_dot[self.passive_v_idx] = -jp_inv @ ((dja - djb) @ s)
        jend = self._cache_jacobians[1]
        return MotorDynamics(h.copy(), bias, jend @ s, dja @ s + jend @ s_dot)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix H(q) in motor coordinates, shape (n, n) [kg m^2].

        .. math:: H = S^T M(q_{tree}) S

        Args:
            q: Motor angles [rad], shape (n,).
        """
        q, items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            return pin.crba(self.model, self.data, q).copy()
        if self._engine is not None:
            try:
                return self._engine.mass_matrix(*items)
            except RuntimeError:  # the Python path below raises the package's error
                pass
        self._closed(q, items)
        return self._cached_mass_matrix(q).copy()

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques in motor coordinates, shape (n,) [N m].

        ``tau = H(q) a + bias_forces(q, v)``.

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
        """
        v, v_items = self._motor_vector(v, "v")
        q, q_items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            return pin.nonLinearEffects(self.model, self.data, q, v).copy()
        if self._engine is not None:
            try:
                return self._engine.bias_forces(*q_items, *v_items)
            except RuntimeError:
                pass
        self._closed(q, q_items)
        return np.array(self._cached_bias(q, v_items))

    def coriolis_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Velocity-dependent part of :meth:`bias_forces` (no gravity), shape (n,) [N m]."""
        return self.bias_forces(q, v) - self.gravity_forces(q)

    def gravity_forces(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques in motor coordinates, shape (n,) [N m].

        Args:
            q: Motor angles [rad], shape (n,).
        """
        q, items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            return pin.computeGeneralizedGravity(self.model, self.data, q).copy()
        q_full = self._closed(q, items)
        s = self._cached_null_space(q)
        return s.T @ pin.computeGeneralizedGravity(self.model, self.data, q_full)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Motor accelerations a = H^-1 (tau - bias) [rad/s^2], shape (n,).

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
            tau: Motor torques [N m], shape (n,).
        """
        tau, tau_items = self._motor_vector(tau, "tau")
        v, v_items = self._motor_vector(v, "v")
        q, q_items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            return pin.aba(self.model, self.data, q, v, tau).copy()
        if self._engine is not None:
            try:
                return self._engine.forward_dynamics(*q_items, *v_items, *tau_items)
            except RuntimeError:
                pass
        self._closed(q, q_items)
        if self._cache_h is None:
            self._cached_mass_matrix(q)
        b0, b1 = self._cached_bias(q, v_items)
        r0, r1 = tau_items[0] - b0, tau_items[1] - b1
        h00, h01, h10, h11 = self._cache_h_items
        det = h00 * h11 - h01 * h10
        if not det > 0.0:  # H is positive definite for links with mass: never here
            return np.linalg.solve(self._cache_h, [r0, r1])
        return np.array([(h11 * r0 - h01 * r1) / det, (h00 * r1 - h10 * r0) / det])

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Motor torques tau = H a + bias [N m], shape (n,).

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
            a: Motor accelerations [rad/s^2], shape (n,).
        """
        a, a_items = self._motor_vector(a, "a")
        v, v_items = self._motor_vector(v, "v")
        q, q_items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            return pin.rnea(self.model, self.data, q, v, a).copy()
        if self._engine is not None:
            try:
                return self._engine.inverse_dynamics(*q_items, *v_items, *a_items)
            except RuntimeError:
                pass
        self._closed(q, q_items)
        if self._cache_h is None:
            self._cached_mass_matrix(q)
        b0, b1 = self._cached_bias(q, v_items)
        a0, a1 = a_items
        h00, h01, h10, h11 = self._cache_h_items
        return np.array([h00 * a0 + h01 * a1 + b0, h10 * a0 + h11 * a1 + b1])

    # ----------------------------------------------------------------- kinematics
    def endpoint(self, q: np.ndarray) -> np.ndarray:
        """Endpoint position (x, y) [m] for motor angles q [rad].

        For a five-bar the endpoint is the first closure frame (``tip_left``).
        """
        q_full = self.full_configuration(q)
        pin.forwardKinematics(self.model, self.data, q_full)
        return pin.updateFramePlacement(self.model, self.data,
                                        self._endpoint_id).translation[:2].copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Endpoint Jacobian dx/dq in motor coordinates, shape (2, n) [m/rad].

        Args:
            q: Motor angles [rad], shape (n,).
        """
        q, items = self._motor_vector(q, "q")
        if self._frame_ids is None:
            pin.computeJointJacobians(self.model, self.data, q)
            return pin.getFrameJacobian(self.model, self.data, self._endpoint_id, _LWA)[:2].copy()
        self._closed(q, items)
        s = self._cached_null_space(q)
        return self._cache_jacobians[1] @ s

    def jacobian_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Time derivative of the endpoint Jacobian, shape (2, n) [m/(rad s)].

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
        """
        self._require_closed("jacobian_derivative")
        return self.motor_dynamics(q, v).jacobian_derivative

    def solve_jacobian(self, q: np.ndarray, rhs: np.ndarray, jacobian: np.ndarray | None = None
                       ) -> np.ndarray:
        """Solve J(q) z = rhs, raising a clear error at a serial (type 1) singularity.

        Args:
            q: Motor angles [rad], shape (n,).
            rhs: Right-hand side, shape (2,) or (2, k).
            jacobian: J(q) if already known.

        Raises:
            SingularityError: If |det J| is below the tolerance.
        """
        q = as_vector(q, self.n_motors, "q")
        rhs = np.asarray(rhs, dtype=float) if np.ndim(rhs) == 2 else as_vector(rhs, 2, "rhs")
        if rhs.shape[0] != 2 or not np.all(np.isfinite(rhs)):
            raise InvalidInputError(
                f"rhs must be finite with shape (2,) or (2, k), got {rhs.tolist()}")
        j = self.jacobian(q) if jacobian is None else jacobian
        det = float(np.linalg.det(j))
        if abs(det) < SINGULAR_TOLERANCE * self._length_scale**2:
            raise SingularityError(
                f"serial (type 1) singularity at q = {q.tolist()} rad: det J = "
                f"{det:.3e} m^2 (a leg is stretched or folded)", q=q, kind="type 1", measure=det)
        return np.linalg.solve(j, rhs)

    def inverse_kinematics(self, x: np.ndarray) -> np.ndarray:
        """Motor angles [rad] that put the endpoint at x [m], in this robot's working mode.

        Closed-form elbow triangles give the start, Newton iterations on Pinocchio's
        endpoint and Jacobian refine it to 1e-13 m.

        Args:
            x: Endpoint position (x, y) [m].

        Raises:
            WorkspaceError: If x is outside the workspace of this working mode.
        """
        self._require_closed("inverse_kinematics")
        x = as_vector(x, 2, "x")
        signs = check_working_mode(self.working_mode)
        q = np.empty(2)
        elbows = []
        for k, (leg, sign) in enumerate(zip(self._legs, signs, strict=True)):
            d = x - leg.motor
            rho = float(np.hypot(*d))
            lo, hi = abs(leg.proximal - leg.distal), leg.proximal + leg.distal
            if not lo < rho < hi:
                side = ("left", "right")[k]
                raise WorkspaceError(
                    f"endpoint {x.tolist()} m is outside the workspace: it is {rho:.6g} m from "
                    f"the {side} motor at {leg.motor.tolist()} m, which reaches only between "
                    f"{lo:.6g} and {hi:.6g} m", point=x)
            cos_c = (leg.proximal**2 + rho**2 - leg.distal**2) / (2.0 * leg.proximal * rho)
            theta = math.atan2(d[1], d[0]) + sign * math.acos(min(1.0, max(-1.0, cos_c)))
            q[k] = leg.motor_sign * _wrap(theta - leg.proximal_offset)
            elbows.append(leg.motor + leg.proximal * np.array([math.cos(theta), math.sin(theta)]))
        # The working mode fixes the elbows, and with them the side of the elbow line on
        # which x lies: the assembly mode. In the other assembly mode x is unreachable.
        side = _cross2(elbows[1] - elbows[0], x - elbows[0])
        if side * check_assembly_mode(self.assembly_mode) < 0.0:
            other = "-" if self.assembly_mode == "+" else "+"
            raise WorkspaceError(
                f"endpoint {x.tolist()} m is outside the workspace of working mode "
                f"{self.working_mode!r} and assembly mode {self.assembly_mode!r}: in this "
                f"working mode it is reached only in assembly mode {other!r} "
                f"(use robot.with_modes(assembly_mode={other!r}))", point=x)
        el, er = self._elbows(q)
        if _cross2(x - el, x - er) * check_assembly_mode(self.assembly_mode) < 0.0:
            raise WorkspaceError(
                f"endpoint {x.tolist()} m is not reachable in working mode {self.working_mode!r} "
                f"with assembly mode {self.assembly_mode!r}: its elbows meet in the other "
                f"assembly mode; valid modes: working {list(WORKING_MODES)}, assembly "
                f"{list(ASSEMBLY_MODES)}", point=x)
        for _ in range(20):
            try:
                err = x - self.endpoint(q)
            except ClosureError as exc:
                raise WorkspaceError(
                    f"endpoint {x.tolist()} m is outside the workspace of working mode "
                    f"{self.working_mode!r} and assembly mode {self.assembly_mode!r}: {exc}",
                    point=x) from exc
            if float(np.linalg.norm(err)) <= CLOSURE_TOLERANCE:
                return q
            q = q + self.solve_jacobian(q, err)
        raise WorkspaceError(
            f"inverse kinematics did not converge for endpoint {x.tolist()} m in working mode "
            f"{self.working_mode!r} and assembly mode {self.assembly_mode!r} (error "
            f"{float(np.linalg.norm(err)):.3g} m)", point=x)

    def _require_closed(self, what: str) -> None:
        if not self.is_closed:
            raise InvalidInputError(
                f"{what} needs a robot with a loop closure; {self.model.name!r} is a serial tree")


def _rebuild_robot(model: pin.Model, motor_joints: tuple[str, ...],
                   closure_frames: tuple[str, str] | None, source: Path | None,
                   working_mode: str, assembly_mode: str) -> Robot:
    """Unpickle a :class:`Robot` (see :meth:`Robot.__reduce__`)."""
    return Robot(model, motor_joints, closure_frames, source=source, working_mode=working_mode,
                 assembly_mode=assembly_mode)
