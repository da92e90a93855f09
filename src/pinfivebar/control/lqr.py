r"""A time-varying LQR on the tangent space of the loop's state manifold.

After Bordalba, Porta and Ros, "A Singularity-Robust LQR Controller for Parallel Robots"
(IROS 2018). The state is the *tree* state ``x = (q, v)`` (every joint, passive ones
included [rad, rad/s]); a closed robot's states lie on the manifold

.. math::

    h(x) = \begin{bmatrix} e(q) \\ J_c(q)\, v \end{bmatrix} = 0,

with ``e`` the planar gap between the two closure frames and ``J_c = de/dq`` (2 x nv).
At a type 2 singularity the passive block of ``J_c`` is singular but ``J_c`` keeps rank
2, so the manifold, its tangent space and the constrained dynamics stay regular there;
motor coordinates (and ``H``, ``J_p^-1``) are never used.

Along the reference, sampled on the simulation grid ``t_k``:

- **Basis.** ``T_k`` (2 nv x 2 mobility) is an orthonormal basis of the tangent space
  ``ker dh/dx``, ``dh/dx = [[J_c, 0], [J_c_dot, J_c]]`` (``d(J_c v)/dq = J_c_dot(q, v)``).
  ``T_0`` comes from an SVD; each next basis is the previous one projected on the new
  tangent space and re-orthonormalised by its polar factor (the closest orthonormal
  basis), so ``T`` turns smoothly; ``T_dot`` is its central difference on the grid.
- **Linearisation.** ``A = df/dx`` and ``B = df/du`` of ``x_dot = f(x, u) = (v, a)``,
  ``a`` the constrained acceleration under tree torques ``E u`` (motor torques placed at
  the motor indices), from Pinocchio's analytic derivatives: ``computeRNEADerivatives``
  and the closure frames' kinematic derivatives (``computeForwardKinematicsDerivatives``,
  taken in ``LOCAL`` and rotated to world axes, and ``getFrameJacobianTimeVariation``)
  in the differentiated KKT system

  .. math::

      \begin{bmatrix} M & -J_c^T \\ J_c & 0 \end{bmatrix}
      \begin{bmatrix} \delta a \\ \delta\lambda \end{bmatrix} =
      \begin{bmatrix} \delta\tau - \partial_q \mathrm{rnea}\,\delta q
          - \partial_v \mathrm{rnea}\,\delta v + \partial_q (J_c^T \lambda)\,\delta q \\
          -\partial_q c\,\delta q - \partial_v c\,\delta v \end{bmatrix},

  ``c = J_c a + J_c_dot v`` the frames' relative classical acceleration (regular at the
  singularity, where ``J_c`` keeps its rank). Reduced: ``A_z = T^T A T + T_dot^T T``,
  ``B_z = T^T B``, for ``z = T^T (x - x_ref)`` (revolute joints: plain differences).
- **Riccati.** The discrete-time Riccati recursion of the zero-order hold at the grid
  step ``h`` (exact for a command held over each step, as ``simulate`` holds it):
  ``A_d = exp(A_z h)``, ``B_d = int_0^h exp(A_z s) ds B_z`` (one matrix exponential),
  stage cost ``h (z^T Q_z z + u^T R u)`` with ``Q_z = T^T Q T``, run backwards from the
  terminal cost ``P_N``: the steady-state (DARE) cost of the last point's frozen
  linearisation, or ``Q_z`` where that has no stabilising solution. The gain
  ``K_k = (R h + B_d^T P_{k+1} B_d)^-1 B_d^T P_{k+1} A_d`` tends to the continuous
  ``R^-1 B_z^T P`` as ``h -> 0``.
- **Law.** ``u = u_ref(t) - K(t) T(t)^T (x - x_ref(t))``, not clipped (``simulate``
  saturates). ``u_ref`` is the reference's ``feedforward(t)`` when it carries torques
  (a :class:`~pinfivebar.planning.TreeTrajectory` with ``torque``), else the constrained
  inverse dynamics ``[E, J_c^T] [u; lambda] = M a_ref + b`` by least squares (regular at
  the singularity for a consistent reference).
"""

from __future__ import annotations

import time
from bisect import bisect_right
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInputError
from ..model.kinematics import PATH_SINGULARITY_TOLERANCE
from .controllers import Controller
from .reference import Reference

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["LQRController", "constrained_linearisation", "tangent_basis"]

_LOCAL = pin.ReferenceFrame.LOCAL
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Default weights: 1 / (1 mrad)^2 on every joint angle, 1 / (0.1 rad/s)^2 on every speed,
#: 1 / (1 N m)^2 on every motor torque (Bryson's rule).
DEFAULT_Q_ANGLE, DEFAULT_Q_SPEED, DEFAULT_R = 1e6, 1e2, 1.0


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class _Loop:
    """A planar loop's closure terms and constrained dynamics with their derivatives."""

    def __init__(self, robot: Robot) -> None:
        model = robot.model
        self.model, self.data = model, model.createData()
        self.cdata = model.createData()
        self.frames: tuple[int, int] = robot.topology.frame_ids  # type: ignore[assignment]
        fa, fb = (model.frames[i] for i in self.frames)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, fa.parentJoint,
                                      fa.placement, fb.parentJoint, fb.placement, _LWA)
        self.cms = pin.StdVec_RigidConstraintModel()
        self.cms.append(cm)
        self.cds = pin.StdVec_RigidConstraintData()
        self.cds.append(cm.createData())
        pin.initConstraintDynamics(model, self.cdata, self.cms, self.cds)
        self.prox = robot.settings.proximal()
        self.motors = np.asarray(robot.motor_v_idx, dtype=int)
        self.damping = np.asarray(model.damping, dtype=float)

    def jacobians(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J_c (2, nv) and J_c_dot(q, v) (2, nv) of the planar gap p_a - p_b."""
        model, data = self.model, self.data
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacements(model, data)
        fa, fb = self.frames
        jc = (pin.getFrameJacobian(model, data, fa, _LWA)[:2]
              - pin.getFrameJacobian(model, data, fb, _LWA)[:2])
        jd = (pin.getFrameJacobianTimeVariation(model, data, fa, _LWA)[:2]
              - pin.getFrameJacobianTimeVariation(model, data, fb, _LWA)[:2])
        return jc, jd

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The constrained acceleration [rad/s^2] under tree torques tau [N m]."""
        return pin.constraintDynamics(self.model, self.cdata, q, v, tau - self.damping * v,
                                      self.cms, self.cds, self.prox).copy()

    def _classical_derivatives(self, q: np.ndarray, v: np.ndarray, a: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
        """The derivatives dc/dq and dc/dv (2, nv) of the frames' relative classical acceleration c.

        Taken in each frame's LOCAL axes (Pinocchio's LOCAL derivatives) and rotated to the
        world: ``d(R x)/dq_j = R (dx/dq_j + omega_j x x)``, omega_j the local angular
        Jacobian's column j.
        """
        model, data = self.model, self.data
        pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        out_q, out_v = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        for sign, f in zip((1.0, -1.0), self.frames, strict=True):
            dvq, dvv = pin.getFrameVelocityDerivatives(model, data, f, _LOCAL)
            _, daq, dav, _ = pin.getFrameAccelerationDerivatives(model, data, f, _LOCAL)
            vel = pin.getFrameVelocity(model, data, f, _LOCAL)
            acc = pin.getFrameAcceleration(model, data, f, _LOCAL)
            w, vl = vel.angular, vel.linear
            x = acc.linear + np.cross(w, vl)
            dxq = daq[:3] + _skew(w) @ dvq[:3] - _skew(vl) @ dvq[3:]
            dxv = dav[:3] + _skew(w) @ dvv[:3] - _skew(vl) @ dvv[3:]
            rot = data.oMf[f].rotation
            j_ang = pin.getFrameJacobian(model, data, f, _LOCAL)[3:]
            out_q += sign * rot @ (dxq - _skew(x) @ j_ang)
            out_v += sign * rot @ dxv
        return out_q[:2], out_v[:2]

    def linearisation(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A (2 nv, 2 nv), B (2 nv, n), a (nv,)) of x_dot = (v, a(q, v, tau + E u))."""
        model, data = self.model, self.data
        nv = model.nv
        a = self.acceleration(q, v, tau)
        jc, _ = self.jacobians(q, v)
        d_rnea_q, d_rnea_v, mass = (np.array(x) for x in pin.computeRNEADerivatives(
            model, data, q, v, a))
        mass = np.triu(mass) + np.triu(mass, 1).T
        # The loop's force: J_c^T lambda = rnea(q, v, a) + D v - tau (least squares, exact
        # for the solution of the constrained dynamics).
        residual = pin.rnea(model, data, q, v, a) + self.damping * v - tau
        lam = np.linalg.lstsq(jc.T, residual, rcond=None)[0]
        # d(J_c^T lambda)/dq: column j is (dJ_c/dq_j)^T lambda, dJ_c/dq_j = J_c_dot(q, e_j).
        unit = np.eye(nv)
        g = np.column_stack([self.jacobians(q, unit[j])[1].T @ lam for j in range(nv)])
        dcq, dcv = self._classical_derivatives(q, v, a)
        kkt = np.zeros((nv + 2, nv + 2))
        kkt[:nv, :nv], kkt[:nv, nv:], kkt[nv:, :nv] = mass, -jc.T, jc
        rhs = np.zeros((nv + 2, 2 * nv + len(self.motors)))
        rhs[:nv, :nv] = g - d_rnea_q
        rhs[:nv, nv:2 * nv] = -d_rnea_v - np.diag(self.damping)
        rhs[self.motors, 2 * nv + np.arange(len(self.motors))] = 1.0
        rhs[nv:, :nv], rhs[nv:, nv:2 * nv] = -dcq, -dcv
        da = np.linalg.solve(kkt, rhs)[:nv]
        big_a = np.zeros((2 * nv, 2 * nv))
        big_a[:nv, nv:] = np.eye(nv)
        big_a[nv:] = da[:, :2 * nv]
        big_b = np.zeros((2 * nv, len(self.motors)))
        big_b[nv:] = da[:, 2 * nv:]
        return big_a, big_b, a

    def constraint_jacobian(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """dh/dx = [[J_c, 0], [J_c_dot, J_c]] (4, 2 nv) of h = (e(q), J_c v)."""
        jc, jd = self.jacobians(q, v)
        nv = self.model.nv
        out = np.zeros((4, 2 * nv))
        out[:2, :nv], out[2:, :nv], out[2:, nv:] = jc, jd, jc
        return out

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Motor torques u [N m] from [E, J_c^T] [u; lambda] = M a + b + D v (least squares)."""
        jc, _ = self.jacobians(q, v)
        n = len(self.motors)
        e = np.zeros((self.model.nv, n))
        e[self.motors, np.arange(n)] = 1.0
        rhs = pin.rnea(self.model, self.data, q, v, a) + self.damping * v
        return np.linalg.lstsq(np.hstack([e, jc.T]), rhs, rcond=None)[0][:n]


def _robot_loop(robot: Robot) -> _Loop:
    """The loop terms of a planar five-bar (the robots this controller is written for)."""
    if not robot.is_closed or robot.topology.frame_ids is None or robot.topology.loop is not None:
        raise InvalidInputError(
            f"LQRController needs a planar five-bar (a loop closed by a point contact of two "
            f"frames); {robot.model.name!r} is "
            f"{'a serial tree' if not robot.is_closed else 'a general loop'}")
    return _Loop(robot)


def constrained_linearisation(robot: Robot, q_tree: np.ndarray, v_tree: np.ndarray,
                              tau_tree: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The loop's dynamics ``x_dot = (v, a)`` linearised at a tree state and torque.

    Args:
        robot: A planar five-bar.
        q_tree: Tree configuration [rad], shape (nq,).
        v_tree: Tree speeds [rad/s], shape (nv,).
        tau_tree: Tree torques [N m], shape (nv,).

    Returns:
        ``(A, B)``: ``df/dx`` (2 nv, 2 nv) and ``df/du`` (2 nv, n) for motor torques u
        [N m] added at the motor indices.

    Raises:
        InvalidInputError: If the robot is not a planar five-bar.
    """
    loop = _robot_loop(robot)
    big_a, big_b, _ = loop.linearisation(*(np.asarray(x, dtype=float)
                                           for x in (q_tree, v_tree, tau_tree)))
    return big_a, big_b


def tangent_basis(robot: Robot, q_tree: np.ndarray, v_tree: np.ndarray,
                  previous: np.ndarray | None = None) -> np.ndarray:
    """An orthonormal basis (2 nv, 2 nv - 4) of the state manifold's tangent space at (q, v).

    Args:
        robot: A planar five-bar.
        q_tree: Tree configuration [rad], shape (nq,).
        v_tree: Tree speeds [rad/s], shape (nv,).
        previous: A basis to follow (the one of the previous point): it is projected on
            this tangent space and re-orthonormalised (its polar factor). None: from an SVD.

    Raises:
        InvalidInputError: If the robot is not a planar five-bar.
    """
    loop = _robot_loop(robot)
    return _basis(loop.constraint_jacobian(np.asarray(q_tree, float),
                                           np.asarray(v_tree, float)), previous)


def _basis(dh: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """Orthonormal basis of ker dh, following ``previous`` (see :func:`tangent_basis`)."""
    _, s, vt = np.linalg.svd(dh)
    rank = int(np.sum(s > s[0] * 1e-10))
    kernel = vt[rank:].T
    if previous is None:
        return kernel
    u, _, wt = np.linalg.svd(kernel.T @ previous, full_matrices=False)
    return kernel @ (u @ wt)


def _weights(value: object, size: int, name: str, default_diag: np.ndarray,
             definite: bool) -> np.ndarray:
    """A weight matrix (size, size) from a scalar, a diagonal (size,) or a matrix."""
    if value is None:
        return np.diag(default_diag)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.eye(size) * float(arr)
    elif arr.shape == (size,):
        arr = np.diag(arr)
    elif arr.shape != (size, size):
        raise InvalidInputError(
            f"{name} must be a scalar, a diagonal of shape ({size},) or a matrix of shape "
            f"({size}, {size}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.allclose(arr, arr.T):
        raise InvalidInputError(f"{name} must be finite and symmetric, got {arr.tolist()}")
    eig = np.linalg.eigvalsh(0.5 * (arr + arr.T))
    if (definite and eig.min() <= 0.0) or eig.min() < -1e-12 * max(1.0, abs(eig.max())):
        raise InvalidInputError(
            f"{name} must be positive {'definite' if definite else 'semi-definite'}, "
            f"got eigenvalues {eig.tolist()}")
    return 0.5 * (arr + arr.T)


class LQRController(Controller):
    r"""Time-varying LQR on the loop's tangent space (see the module docstring).

    It feeds back the whole tree state (:attr:`reads_tree_state`), so it stays defined
    through type 2 singularities, where computed torque cannot invert ``H``.

    Args:
        reference: A tree-space reference (``space == "tree"``), e.g. a
            :class:`~pinfivebar.planning.TreeTrajectory`; its ``feedforward(t)`` [N m] is
            the feed-forward if it carries torques.
        Q: Weights on the tree state error (q [rad], v [rad/s]): a scalar, a diagonal
            (2 nv,) or a matrix (2 nv, 2 nv), positive semi-definite; projected as
            ``T^T Q T``. Default: 1e6 [1/rad^2] on angles, 1e2 [s^2/rad^2] on speeds.
        R: Weights on the motor torques [1/(N m)^2]: a scalar, (n,) or (n, n), positive
            definite. Default 1.

    Raises:
        InvalidInputError: If the reference is not in tree space, or Q or R is malformed
            (Q and R are checked against the robot's sizes in :meth:`bind`; a scalar,
            vector or matrix, finite and symmetric, here).
    """

    name = "lqr"
    uses_model = False
    reads_tree_state = True

    def __init__(self, reference: Reference, Q: float | np.ndarray | None = None,
                 R: float | np.ndarray | None = None) -> None:
        super().__init__(reference, 0.0, 0.0)
        if reference.space != "tree":
            raise InvalidInputError(
                f"LQRController needs a tree-space reference (space 'tree', e.g. a "
                f"planning.TreeTrajectory: every joint's angle, passive ones included), got "
                f"space {reference.space!r}; valid: 'tree'")
        for name, value in (("Q", Q), ("R", R)):
            if value is not None:
                arr = np.asarray(value, dtype=float) if _numeric(value) else None
                if arr is None or arr.ndim > 2 or (arr.ndim == 2 and arr.shape[0] != arr.shape[1]):
                    raise InvalidInputError(
                        f"{name} must be a scalar, a diagonal vector or a square matrix, got "
                        f"{value!r}"[:300])
        if R is not None:
            _weights(R, max(1, np.size(R) if np.ndim(R) < 2 else np.shape(R)[0]), "R",
                     np.ones(1), definite=True)
        self._q_input, self._r_input = Q, R
        #: Run time of the last Riccati pass [s] (linearisations and recursion), set by bind.
        self.riccati_time = float("nan")

    def describe(self) -> str:  # noqa: D102
        return "LQR on the loop's tangent space"

    def bind(self, robot: Robot, times: np.ndarray | None = None,
             tolerance: float = PATH_SINGULARITY_TOLERANCE) -> None:
        """Attach the robot, sample the reference and compute the gains on the grid.

        Args:
            robot: A planar five-bar.
            times: The simulation grid [s] (increasing); the gains are computed there.
            tolerance: Singularity tolerance [-], unused by a tree-space reference (kept
                for the signature).

        Raises:
            InvalidInputError: If the robot is not a planar five-bar, or Q or R does not
                fit its sizes.
        """
        loop = _robot_loop(robot)
        super().bind(robot, times, tolerance)
        samples = self.samples
        assert samples is not None
        nv, n = robot.model.nv, robot.n_motors
        q_weight = _weights(self._q_input, 2 * nv, "Q", np.r_[np.full(nv, DEFAULT_Q_ANGLE),
                                                              np.full(nv, DEFAULT_Q_SPEED)],
                            definite=False)
        r_weight = _weights(self._r_input, n, "R", np.full(n, DEFAULT_R), definite=True)
        start = time.perf_counter()
        t = samples.t
        x_ref = np.hstack([samples.q_tree, samples.v_tree])
        u_ref = self._feedforward(loop, t, samples)
        count = len(t)
        m = loop.motors
        bases, a_mats, b_mats = [], [], []
        previous = None
        for k in range(count):
            q, v = samples.q_tree[k], samples.v_tree[k]
            previous = _basis(loop.constraint_jacobian(q, v), previous)
            bases.append(previous)
            tau = np.zeros(nv)
            tau[m] = u_ref[k]
            big_a, big_b, _ = loop.linearisation(q, v, tau)
            a_mats.append(big_a)
            b_mats.append(big_b)
        basis = np.array(bases)
        gains = np.zeros((count, n, basis.shape[2]))
        if count > 1:
            basis_dot = np.gradient(basis, t, axis=0)
            gains = _riccati(basis, basis_dot, np.array(a_mats), np.array(b_mats), q_weight,
                             r_weight, np.diff(t))
        self.riccati_time = time.perf_counter() - start
        self._basis_k, self._gains, self._x_ref, self._u_ref = basis, gains, x_ref, u_ref
        # Feedback on the tree state directly: u = u_ref - G_k (x - x_ref), G_k = K_k T_k^T.
        self._tree_gains = np.einsum("kij,klj->kil", gains, basis)
        self._grid = t.tolist()
        self.Q, self.R = q_weight, r_weight

    def _feedforward(self, loop: _Loop, t: np.ndarray, samples) -> np.ndarray:
        """u_ref on the grid: the reference's torques, else constrained inverse dynamics."""
        feedforward = getattr(self.reference, "feedforward", None)
        if callable(feedforward) and getattr(self.reference, "torque", True) is not None:
            try:
                out = np.asarray(feedforward(t), dtype=float)
            except InvalidInputError:
                out = None
            if out is not None:
                if out.shape != (len(t), len(loop.motors)):
                    raise InvalidInputError(
                        f"reference.feedforward(times) must return shape ({len(t)}, "
                        f"{len(loop.motors)}) [N m], got {out.shape}")
                return out
        return np.array([loop.inverse_dynamics(samples.q_tree[k], samples.v_tree[k],
                                               samples.a_tree[k]) for k in range(len(t))])

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The tree-state gains G_k = K_k T_k^T (N, n, 2 nv) and the bases T_k (N, 2 nv, d).

        Raises:
            InvalidInputError: Before :meth:`bind`.
        """
        if self.robot is None:
            raise InvalidInputError("the controller is not bound to a robot yet")
        return self._tree_gains, self._basis_k

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Refused: the law needs the tree state (see :meth:`tree_torque`).

        Raises:
            InvalidInputError: Always.
        """
        raise InvalidInputError(
            "LQRController feeds back the whole tree state (passive joints included), which "
            "motor angles and speeds do not determine near a type 2 singularity: call "
            "tree_torque(t, q_tree, v_tree) (simulate does, reads_tree_state is True)")

    def tree_torque(self, t: float, q_tree: np.ndarray, v_tree: np.ndarray) -> np.ndarray:
        """Motor torques [N m] at t [s] from the tree state (q_tree [rad], v_tree [rad/s]).

        On the grid, ``u_ref[k] - K_k T_k^T (x - x_ref[k])``; off the grid, the gain,
        basis and feed-forward of the nearest previous grid point with the reference's
        own state at t.

        Raises:
            InvalidInputError: Before :meth:`bind`.
        """
        c = self._grid_index(t)
        x = np.concatenate([q_tree, v_tree])
        if c >= 0:
            return self._u_ref[c] - self._tree_gains[c] @ (x - self._x_ref[c])
        k = max(0, bisect_right(self._grid, t) - 1)
        s = self.reference.sample(float(t))
        x_ref = np.concatenate([s.position, s.velocity])
        return self._u_ref[k] - self._tree_gains[k] @ (x - x_ref)


def _numeric(value: object) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _expm(blocks: np.ndarray) -> np.ndarray:
    """The exponential of each matrix of ``blocks`` (K, m, m): scaling, squaring, Taylor 18.

    Batched in NumPy (the blocks of a grid at once): with the norms scaled below 1/2 the
    series' remainder is below 1e-22 relative, far under the linearisation's own error.
    """
    norm = float(np.abs(blocks).sum(axis=2).max(initial=0.0))
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = blocks / 2.0**squarings
    out = np.broadcast_to(np.eye(blocks.shape[1]), blocks.shape).copy()
    term = out.copy()
    for j in range(1, 19):
        term = term @ scaled / j
        out += term
    for _ in range(squarings):
        out = out @ out
    return out


def _riccati(basis: np.ndarray, basis_dot: np.ndarray, a_mats: np.ndarray, b_mats: np.ndarray,
             q_weight: np.ndarray, r_weight: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Discrete-time Riccati recursion of the ZOH on the grid; gains K_k (N, n, d).

    Step k holds the command over [t_k, t_k+1] (length ``steps[k]``; the last point uses
    the last step) with the reduced dynamics of point k.
    """
    from scipy.linalg import solve_discrete_are

    count, _, d = basis.shape
    n = b_mats.shape[2]
    h = np.r_[steps, steps[-1]][:, None, None]
    t_t = np.swapaxes(basis, 1, 2)
    a_z = t_t @ a_mats @ basis + np.swapaxes(basis_dot, 1, 2) @ basis
    b_z = t_t @ b_mats
    q_z = t_t @ q_weight @ basis
    block = np.zeros((count, d + n, d + n))
    block[:, :d, :d], block[:, :d, d:] = a_z * h, b_z * h
    zoh = _expm(block)
    a_d, b_d = zoh[:, :d, :d], zoh[:, :d, d:]
    q_d, r_d = q_z * h, r_weight[None] * h
    gains = np.zeros((count, n, d))
    last = count - 1
    try:  # the terminal cost: the last point's steady state, held
        p = solve_discrete_are(a_d[last], b_d[last], q_d[last] + 1e-12 * np.eye(d), r_d[last])
    except (np.linalg.LinAlgError, ValueError):
        p = q_z[last]
    for k in range(last, -1, -1):
        bp = b_d[k].T @ p
        gain = np.linalg.solve(r_d[k] + bp @ b_d[k], bp @ a_d[k])
        p = q_d[k] + a_d[k].T @ p @ (a_d[k] - b_d[k] @ gain)
        p = 0.5 * (p + p.T)
        gains[k] = gain
    return gains
