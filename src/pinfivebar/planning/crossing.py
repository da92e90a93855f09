r"""Motions through a type 2 singularity, from one assembly mode to the other.

At a type 2 (parallel) singularity of a five-bar the distal links align: the passive
block ``J_p`` of the closure Jacobian ``J_c = [J_a J_p]`` is singular, and the loop can
move along a twist the motors do not control. Written in tree coordinates, the passive
rows of the dynamics ``M a + b = E u + J_c^T \lambda`` read
``M_p a + b_p = J_p^T \lambda``; where ``J_p`` is singular they have a solution only if

.. math::

    n^T (M_p a + b_p) = 0, \qquad n \in \ker J_p,

the dynamic consistency condition of Briot and Arakelian (IJRR 2008): the legs' wrench
does no work along the uncontrollable twist. A motion that breaks it needs unbounded
motor torques as it nears the singularity. :func:`singularity_crossing` plans one that
keeps it, with bounded torques, by direct collocation on the tree's state (as Bordalba,
Porta and Ros do).

**Formulation.** ``K`` uniform knots ``t_k = k h`` carry the tree configuration ``q_k``,
speed ``v_k``, acceleration ``a_k``, motor torques ``u_k`` and the closure force
``\lambda_k`` [N]. At every knot the inverse dynamics hold,
``rnea(q_k, v_k, a_k) + d v_k - E u_k - J_c^T \lambda_k = 0`` (``d``: the joints'
viscous friction), and the loop is closed at position, velocity and acceleration level:
``\phi(q_k) = 0``, ``J_c v_k = 0``, ``J_c a_k + \dot J_c v_k = 0``. Together these make
``(a_k, \lambda_k)`` the constrained dynamics' answer to ``u_k`` (the matrix
``[[M, J_c^T], [J_c, 0]]`` stays invertible at type 2 singularities, where ``J_c`` keeps
rank 2), so the consistency condition holds at every knot. Between knots the
acceleration is linear:

.. math::

    q_{k+1} = q_k + h v_k + \tfrac{h^2}{6} (2 a_k + a_{k+1}) + J_c(q_{k+1})^T \mu^q_{k+1},
    \qquad
    v_{k+1} = v_k + \tfrac{h}{2} (a_k + a_{k+1}) + J_c(q_{k+1})^T \mu^v_{k+1}.

A closed state has fewer degrees of freedom than this integration fixes; the multipliers
``\mu`` (across the loop's tangent space, of the size of the integration error) take up
the difference: the projection method of Bordalba, Schoels, Ros, Porta and Diehl
(T-RO 2023). The middle knot lies on the singularity
(``\sin(\varphi_R - \varphi_L) = 0``, the distal links aligned), so the crossing happens
at a knot, where the dynamics hold exactly. The motion starts and ends at rest
(``v = a = 0``), and ``|u_k| <= \tau_{max}``. The cost is the motors' torque rate
``\int (T \dot u / \tau_{max})^2 dt / T`` (differences between knots): the
feed-forward starts and ends at the rest torques and changes smoothly, with no jump at
the ends (an effort cost ``\int u^2`` would start it with a step).

**Solver.** SciPy's ``trust-constr`` (an SQP with trust regions; an interior point for
the torque bounds) on the sparse Jacobians of every constraint, exact: Pinocchio's RNEA
derivatives (``computeRNEADerivatives``) for the dynamics, and for the closure the
positions and joint axes of Pinocchio's forward kinematics with the closed-form second
and third derivatives of a planar chain of revolute joints. The Lagrangian's Hessian is
the cost's (constant) one, the constraints' curvature left out (a Gauss-Newton SQP):
the bordalba out-and-back converges in about 30 iterations. The variables are scaled by
the motion's duration and the limits, the constraints by the robot's size.

**Initial guess.** A singular configuration near the middle of start and goal (Newton
steps of least norm on the closure and the alignment), the tree-space quadratic through
start, it and goal timed by a minimum-jerk profile, each knot projected on the loop;
speeds and accelerations by finite differences; torques and forces by least squares on
the dynamics. It crosses the singularity but breaks the consistency condition: the
solver repairs it.
"""

from __future__ import annotations

import time as _time
import warnings
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin
from scipy import sparse
from scipy.optimize import Bounds, NonlinearConstraint, minimize

from .._validation import as_finite_float
from ..exceptions import InvalidInputError, PlanningError
from .limits import as_limit
from .tree_trajectory import TreeTrajectory

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["DEFAULT_KNOTS", "CrossingReport", "singularity_crossing"]

#: Knots of the collocation by default (odd: the middle one is the crossing).
DEFAULT_KNOTS = 41
#: Largest closure residual [m] of the given start and goal configurations.
ON_LOOP = 1e-9
#: Largest constraint violation of the scaled problem accepted from the solver [-].
FEASIBILITY = 1e-9
#: Newton iterations at most to put a configuration on the loop (or the singularity).
_NEWTON = 50
#: Largest deviation of a joint axis from the plane's normal (z) [-].
_PLANAR = 1e-9

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class CrossingReport(NamedTuple):
    """How a crossing was planned (:func:`singularity_crossing`).

    Attributes:
        solve_time: Wall time of the whole planning [s].
        iterations: Iterations of the solver (trust-constr).
        constraint_violation: Largest violation of the collocation's scaled constraints at
            the solution [-]: dynamics per torque limit, closure per the robot's length
            scale (times T, T^2 for speed and acceleration), integration [rad] (speeds
            times T), alignment sine.
        consistency_residual: ``|n^T (M_p a + b_p)|`` at the crossing knot [N m], ``n`` the
            unit vector spanning ker J_p there.
        consistency_scale: ``|M_p a| + |b_p|`` there [N m], to read the residual against.
        crossing_time: Time of the crossing knot [s] (from the start).
        peak_torque: Largest |u| of the plan at the knots [N m].
        cost: Torque rate of the plan, ``int (T du/dt / limit)^2 dt / T`` [-].
        message: The solver's message.
    """

    solve_time: float
    iterations: int
    constraint_violation: float
    consistency_residual: float
    consistency_scale: float
    crossing_time: float
    peak_torque: float
    cost: float
    message: str


class _PlanarClosure:
    r"""Closure kinematics of a planar loop of revolute joints, with its derivatives.

    ``phi(q) = p_a - p_b`` (x, y) [m] of the two closure frames. Pinocchio's forward
    kinematics gives the joint origins ``o_j`` and axes ``w_j = +-z``; for a point ``p``
    carried by a chain of such joints (in the chain's order, ``i <= j <= l``)

    .. math::

        \partial_i p = w_i R (p - o_i), \quad
        \partial_{ij} p = -w_i w_j (p - o_j), \quad
        \partial_{ijl} p = -w_i w_j w_l R (p - o_l),

    ``R`` the rotation by +90 degrees (the derivative of a rotation), symmetric in the
    indices (the deepest joint's origin enters).
    """

    def __init__(self, model: pin.Model, frame_ids: tuple[int, int]) -> None:
        self.model = model
        self.data = model.createData()
        self.frames = frame_ids
        # Per frame: (tree velocity indices of its supporting joints, in chain order, their
        # joint ids).
        self.chains = []
        for fid in frame_ids:
            parent = model.frames[fid].parentJoint
            joints = [j for j in model.supports[parent] if j > 0]
            self.chains.append(([model.joints[j].idx_v for j in joints], joints))

    def terms(self, q: np.ndarray, order: int = 3) -> tuple[np.ndarray, ...]:
        """The residual phi (2,) [m], J (2, nv), H (2, nv, nv) and T (2, nv, nv, nv) at q.

        T (the third derivatives) only if ``order >= 3``.
        """
        model, data = self.model, self.data
        nv = model.nv
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        phi = np.zeros(2)
        jac = np.zeros((2, nv))
        hess = np.zeros((2, nv, nv))
        third = np.zeros((2, nv, nv, nv)) if order >= 3 else np.empty(0)
        for sign, fid, (idx, joints) in zip((1.0, -1.0), self.frames, self.chains,
                                            strict=True):
            p = data.oMf[fid].translation[:2]
            phi += sign * p
            w = [float(data.J[5, i]) for i in idx]
            r = [p - data.oMi[j].translation[:2] for j in joints]
            for a, (ia, wa) in enumerate(zip(idx, w, strict=True)):
                jac[:, ia] += sign * wa * _rot(r[a])
                for b, (ib, wb) in enumerate(zip(idx, w, strict=True)):
                    hess[:, ia, ib] -= sign * wa * wb * r[max(a, b)]
                    if order >= 3:
                        for c, (ic, wc) in enumerate(zip(idx, w, strict=True)):
                            third[:, ia, ib, ic] -= sign * wa * wb * wc * _rot(r[max(a, b, c)])
        return phi, jac, hess, third

    def check_planar(self, q: np.ndarray) -> None:
        """Raise InvalidInputError unless every joint of the loop turns about +-z."""
        pin.computeJointJacobians(self.model, self.data, q)
        for idx, joints in self.chains:
            for i, j in zip(idx, joints, strict=True):
                column = self.data.J[:, i]  # (linear at the origin, angular), world axes
                if np.max(np.abs(column[[2, 3, 4]])) > _PLANAR \
                        or abs(abs(column[5]) - 1.0) > _PLANAR:
                    raise InvalidInputError(
                        f"singularity_crossing needs a planar five-bar (revolute joints "
                        f"turning about z), but joint {self.model.names[j]!r} turns about "
                        f"{np.round(column[3:], 6).tolist()}")


def _rot(r: np.ndarray) -> np.ndarray:
    """The planar vector r turned by +90 degrees."""
    return np.array([-r[1], r[0]])


class _Problem:
    """The collocation: variables, constraints and their Jacobians (see the module)."""

    # Blocks of a knot's variables: q, v, a (nv each), u (n), lambda (2), mu (4: position, speed).
    def __init__(self, robot: Robot, start: np.ndarray, goal: np.ndarray, duration: float,
                 knots: int, limit: np.ndarray) -> None:
        model = robot.model
        self.model, self.data = model, model.createData()
        frame_ids = robot.topology.frame_ids
        assert frame_ids is not None  # a loop's
        self.closure = _PlanarClosure(model, frame_ids)
        nv, n = model.nv, robot.n_motors
        self.nv, self.n, self.K = nv, n, knots
        self.h = duration / (knots - 1)
        self.T = duration
        self.mid = (knots - 1) // 2
        self.limit = limit
        self.damping = np.asarray(model.damping, dtype=float).copy()
        self.E = np.zeros((nv, n))
        self.E[np.asarray(robot.motor_v_idx), np.arange(n)] = 1.0
        legs = robot.legs
        assert legs is not None  # a five-bar's
        self.align = np.zeros(nv)
        (ml, mr), (pl, pr) = robot.motor_v_idx, robot.passive_v_idx
        self.align[[ml, pl, mr, pr]] = (-legs.left.motor_sign, -legs.left.passive_sign,
                                        legs.right.motor_sign, legs.right.passive_sign)
        self.align_offset = legs.right.distal_offset - legs.left.distal_offset
        self.passive = np.asarray(robot.passive_v_idx)
        # Layout of one knot's variables and the physical scale of each.
        length = robot.length_scale
        force = float(np.max(limit)) / length
        sizes = {"q": nv, "v": nv, "a": nv, "u": n, "lam": 2, "mu": 4}
        scales = {"q": 1.0, "v": 1.0 / duration, "a": 1.0 / duration**2,
                  "u": float(np.max(limit)), "lam": force, "mu": 1.0}
        self.slices, offset = {}, 0
        for name, size in sizes.items():
            self.slices[name] = slice(offset, offset + size)
            offset += size
        self.width = offset
        self.scale = np.tile(np.concatenate([np.full(sizes[k], scales[k]) for k in sizes]),
                             knots)
        # Fixed variables: q, v, a at both ends, mu at the first knot.
        fixed = np.zeros((knots, self.width), dtype=bool)
        for k in (0, knots - 1):
            for name in ("q", "v", "a"):
                fixed[k, self.slices[name]] = True
        fixed[0, self.slices["mu"]] = True
        self.free = np.flatnonzero(~fixed.ravel())
        self.template = np.zeros((knots, self.width))
        self.template[0, self.slices["q"]] = start
        self.template[-1, self.slices["q"]] = goal
        # Constraint rows are scaled too: dynamics by the torque limit, closure by the
        # robot's size (and the duration's powers), integration of v by the duration.
        self.row_dyn = 1.0 / float(np.max(limit))
        self.row_pos = 1.0 / length
        self.row_vel = duration / length
        self.row_acc = duration**2 / length
        self.row_iv = duration

    # ----------------------------------------------------------------- variables
    def unpack(self, z: np.ndarray) -> np.ndarray:
        """Knot variables (K, width) in physical units from the scaled free variables z."""
        x = self.template.ravel().copy()
        x[self.free] = z * self.scale[self.free]
        return x.reshape(self.K, self.width)

    def pack(self, x: np.ndarray) -> np.ndarray:
        """Scaled free variables from knot variables (K, width)."""
        return x.ravel()[self.free] / self.scale[self.free]

    def part(self, x: np.ndarray, name: str) -> np.ndarray:
        """One block of every knot, shape (K, size)."""
        return x[:, self.slices[name]]

    # ----------------------------------------------------------------- cost
    def cost(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Torque rate int (T du/dt / limit)^2 dt / T and its gradient in z.

        With du/dt = (u_{k+1} - u_k) / h between knots: ``(T / h) sum (du / limit)^2``.
        """
        x = self.unpack(z)
        u = self.part(x, "u") / self.limit
        du = np.diff(u, axis=0)
        weight = self.T / self.h
        grad_u = np.zeros_like(u)
        grad_u[1:] += 2.0 * weight * du
        grad_u[:-1] -= 2.0 * weight * du
        grad = np.zeros((self.K, self.width))
        grad[:, self.slices["u"]] = grad_u / self.limit
        return float(weight * np.sum(du * du)), (grad.ravel() * self.scale)[self.free]

    def cost_hessian(self) -> sparse.csr_matrix:
        """The cost's (constant) Hessian in z."""
        K, n = self.K, self.n
        diff = sparse.diags([-np.ones(K - 1), np.ones(K - 1)], [0, 1], shape=(K - 1, K))
        laplace = (diff.T @ diff).tocoo()
        r_idx, c_idx, vals = [], [], []
        for j in range(n):
            col = self.slices["u"].start + j
            r_idx.append(laplace.row * self.width + col)
            c_idx.append(laplace.col * self.width + col)
            vals.append(laplace.data * 2.0 * self.T / self.h / self.limit[j] ** 2)
        rows, cols = np.concatenate(r_idx), np.concatenate(c_idx)
        full = sparse.coo_matrix((np.concatenate(vals) * self.scale[rows] * self.scale[cols],
                                  (rows, cols)), shape=(K * self.width,) * 2).tocsr()
        return full[self.free][:, self.free].tocsr()

    # ----------------------------------------------------------------- constraints
    def constraints(self, z: np.ndarray, jacobian: bool = True
                    ) -> tuple[np.ndarray, sparse.csr_matrix | None]:
        """All equality constraints (scaled) and their Jacobian in z."""
        x = self.unpack(z)
        nv, K, h = self.nv, self.K, self.h
        sl = self.slices
        rows: list[np.ndarray] = []
        blocks: list[tuple[int, int, slice, np.ndarray]] = []  # (row, knot, var slice, block)
        row = 0
        terms = []
        for k in range(K):
            q, v, a = x[k, sl["q"]], x[k, sl["v"]], x[k, sl["a"]]
            u, lam = x[k, sl["u"]], x[k, sl["lam"]]
            order = 3 if 0 < k < K - 1 else 2
            phi, jc, hess, third = self.closure.terms(q, order)
            terms.append((jc, hess))
            # Inverse dynamics.
            model, data = self.model, self.data
            if jacobian:
                dq, dv, mass = pin.computeRNEADerivatives(model, data, q, v, a)
                tau = data.tau.copy()
            else:
                tau = pin.rnea(model, data, q, v, a)
            res = tau + self.damping * v - self.E @ u - jc.T @ lam
            rows.append(res * self.row_dyn)
            if jacobian:
                g_lam = np.einsum("cij,c->ij", hess, lam)
                s = self.row_dyn
                blocks += [(row, k, sl["q"], s * (dq - g_lam)),
                           (row, k, sl["v"], s * (dv + np.diag(self.damping))),
                           (row, k, sl["a"], s * np.asarray(mass)),
                           (row, k, sl["u"], -s * self.E), (row, k, sl["lam"], -s * jc.T)]
            row += nv
            if 0 < k < K - 1:  # closure at the interior knots (the ends are given closed)
                hv = np.einsum("cij,j->ci", hess, v)
                acc = jc @ a + hv @ v
                rows += [phi * self.row_pos, jc @ v * self.row_vel, acc * self.row_acc]
                if jacobian:
                    blocks += [
                        (row, k, sl["q"], self.row_pos * jc),
                        (row + 2, k, sl["q"], self.row_vel * hv),
                        (row + 2, k, sl["v"], self.row_vel * jc),
                        (row + 4, k, sl["q"], self.row_acc * (
                            np.einsum("cij,i->cj", hess, a)
                            + np.einsum("cijl,i,j->cl", third, v, v))),
                        (row + 4, k, sl["v"], self.row_acc * 2.0 * hv),
                        (row + 4, k, sl["a"], self.row_acc * jc)]
                row += 6
        eye = np.eye(nv)
        for k in range(K - 1):
            q0, v0, a0 = x[k, sl["q"]], x[k, sl["v"]], x[k, sl["a"]]
            q1, v1, a1 = x[k + 1, sl["q"]], x[k + 1, sl["v"]], x[k + 1, sl["a"]]
            mu = x[k + 1, sl["mu"]]
            jc1, hess1 = terms[k + 1]
            mq, mv = mu[:2], mu[2:]
            rq = q1 - q0 - h * v0 - h * h / 6.0 * (2.0 * a0 + a1) - jc1.T @ mq
            rv = (v1 - v0 - 0.5 * h * (a0 + a1) - jc1.T @ mv) * self.row_iv
            rows += [rq, rv]
            if jacobian:
                s = self.row_iv
                blocks += [
                    (row, k + 1, sl["q"], eye - np.einsum("cij,c->ij", hess1, mq)),
                    (row, k, sl["q"], -eye), (row, k, sl["v"], -h * eye),
                    (row, k, sl["a"], -h * h / 3.0 * eye),
                    (row, k + 1, sl["a"], -h * h / 6.0 * eye),
                    (row, k + 1, slice(sl["mu"].start, sl["mu"].start + 2), -jc1.T),
                    (row + nv, k + 1, sl["v"], s * eye),
                    (row + nv, k + 1, sl["q"], -s * np.einsum("cij,c->ij", hess1, mv)),
                    (row + nv, k, sl["v"], -s * eye),
                    (row + nv, k, sl["a"], -0.5 * s * h * eye),
                    (row + nv, k + 1, sl["a"], -0.5 * s * h * eye),
                    (row + nv, k + 1, slice(sl["mu"].start + 2, sl["mu"].stop), -s * jc1.T)]
            row += 2 * nv
        # The middle knot on the singularity: the distal links aligned.
        angle = float(self.align @ x[self.mid, sl["q"]]) + self.align_offset
        rows.append(np.array([np.sin(angle)]))
        if jacobian:
            blocks.append((row, self.mid, sl["q"], np.cos(angle) * self.align[None, :]))
        row += 1
        values = np.concatenate(rows)
        if not jacobian:
            return values, None
        return values, self._assemble(blocks, row)

    def _assemble(self, blocks: list[tuple[int, int, slice, np.ndarray]], rows: int
                  ) -> sparse.csr_matrix:
        """The sparse Jacobian in the scaled free variables from its dense blocks."""
        r_idx, c_idx, vals = [], [], []
        for r0, k, s_, block in blocks:
            rr, cc = np.indices(block.shape)
            r_idx.append((rr + r0).ravel())
            c_idx.append((cc + k * self.width + s_.start).ravel())
            vals.append(block.ravel())
        cols = np.concatenate(c_idx)
        full = sparse.coo_matrix((np.concatenate(vals) * self.scale[cols],
                                  (np.concatenate(r_idx), cols)),
                                 shape=(rows, self.K * self.width)).tocsc()
        return full[:, self.free].tocsr()

    # ----------------------------------------------------------------- diagnostics
    def consistency(self, x: np.ndarray) -> tuple[float, float]:
        """|n^T (M_p a + b_p)| and |M_p a| + |b_p| at the crossing knot [N m]."""
        sl = self.slices
        q, v, a = x[self.mid, sl["q"]], x[self.mid, sl["v"]], x[self.mid, sl["a"]]
        _, jc, _, _ = self.closure.terms(q, 2)
        model, data = self.model, self.data
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.rnea(model, data, q, v, np.zeros(self.nv)) + self.damping * v
        p = self.passive
        jp = jc[:, p]
        n = np.linalg.svd(jp)[2][-1]
        mpa, bp = (mass @ a)[p], bias[p]
        return float(abs(n @ (mpa + bp))), float(np.linalg.norm(mpa) + np.linalg.norm(bp))


def singularity_crossing(robot: Robot, start: np.ndarray, goal: np.ndarray,
                         duration: float, *, torque_limit=None, knots: int = DEFAULT_KNOTS,
                         max_iterations: int = 200, start_time: float = 0.0
                         ) -> TreeTrajectory:
    r"""A rest-to-rest motion from one assembly mode to the other, through a type 2 singularity.

    Planned by direct collocation on the tree's state with the loop closure as a
    constraint; see the module docstring for the formulation, solver and initial guess.
    The motion satisfies the dynamic consistency condition at the crossing, so its
    inverse-dynamics torques stay bounded through it.

    Args:
        robot: A five-bar (closed-form legs); its assembly mode does not matter.
        start: Closed tree configuration at the start [rad], shape (nq,), at rest.
        goal: Closed tree configuration at the goal [rad], shape (nq,), at rest, in the
            other assembly mode than ``start``.
        duration: Length of the motion [s], > 0.
        torque_limit: Per-motor torque limits [N m] (scalar or (n,)); default the
            robot's ``effort_limit``. Must be finite.
        knots: Knots of the collocation, odd, >= 9 (the middle one is the crossing).
        max_iterations: Iterations of the solver at most.
        start_time: Time of the first knot [s].

    Returns:
        A :class:`~pinfivebar.planning.TreeTrajectory` through the knots (closed to
        :data:`FEASIBILITY`), with the plan's motor torques at the knots (``torque``) and
        the :class:`CrossingReport` as ``report``.

    Raises:
        InvalidInputError: If the robot is not a planar five-bar, a configuration is not
            closed (to :data:`ON_LOOP` m) or of the wrong shape, start and goal are in one
            assembly mode, or an argument is out of range (the value and the valid range
            named).
        PlanningError: If the solver fails (its message and the constraint violation).
    """
    started = _time.perf_counter()
    legs = robot.legs
    if legs is None or not robot.is_closed:
        raise InvalidInputError(
            f"singularity_crossing needs a five-bar (a loop with closed-form legs); "
            f"{robot.model.name!r} is "
            f"{'a general loop' if robot.is_closed else 'a serial tree'}")
    model = robot.model
    if model.nq != model.nv:
        raise InvalidInputError(
            f"singularity_crossing needs revolute joints with one coordinate each "
            f"(nq == nv), got nq={model.nq}, nv={model.nv}")
    T = as_finite_float(duration, "duration [s]")
    if T <= 0.0:
        raise InvalidInputError(f"duration must be > 0 [s], got {duration!r}")
    t0 = as_finite_float(start_time, "start_time [s]")
    if isinstance(knots, bool) or not isinstance(knots, int | np.integer) or knots < 9 \
            or knots % 2 == 0:
        raise InvalidInputError(
            f"knots must be an odd integer >= 9 (the middle knot is the crossing), got "
            f"{knots!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int | np.integer) \
            or max_iterations < 1:
        raise InvalidInputError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    limit = as_limit(torque_limit, robot.n_motors, "torque_limit", "N m", robot.effort_limit)
    if not np.all(np.isfinite(limit)):
        raise InvalidInputError(
            f"singularity_crossing needs finite torque limits (the cost is scaled by them), "
            f"got {limit.tolist()} N m; pass torque_limit=...")
    if np.any(np.asarray(model.friction) != 0.0):
        raise InvalidInputError(
            f"singularity_crossing models viscous friction only; this robot's joints have "
            f"Coulomb friction {np.asarray(model.friction).tolist()} N m")
    configurations = []
    for name, value in (("start", start), ("goal", goal)):
        try:
            q = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"{name} must be a tree configuration [rad] of shape ({model.nq},), got "
                f"{value!r}") from exc
        if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(
                f"{name} must be a finite tree configuration [rad] of shape ({model.nq},), "
                f"got shape {q.shape}")
        residual = robot.closure_residual(q)
        if residual > ON_LOOP:
            raise InvalidInputError(
                f"{name} is not on the loop: its closure frames are {residual:.3g} m apart "
                f"(at most {ON_LOOP:g} m); make it with robot.full_configuration(q_motor)")
        configurations.append(q)
    start_q, goal_q = configurations
    problem = _Problem(robot, start_q, goal_q, T, int(knots), limit)
    problem.closure.check_planar(start_q)
    sides = [problem.align @ q + problem.align_offset for q in configurations]
    signs = [float(np.sign(np.sin(s))) for s in sides]
    if signs[0] == signs[1] or 0.0 in signs:
        modes = ["+" if s > 0 else "-" if s < 0 else "singular" for s in signs]
        raise InvalidInputError(
            f"start and goal must be in different assembly modes (one '+', one '-'), got "
            f"start {modes[0]!r} and goal {modes[1]!r}; for a motion within one mode use "
            f"pinfivebar.minimum_jerk or planning.time_optimal")
    x0 = _initial_guess(problem, start_q, goal_q)
    z0 = problem.pack(x0)
    lower = np.full((problem.K, problem.width), -np.inf)
    upper = np.full((problem.K, problem.width), np.inf)
    lower[:, problem.slices["u"]] = -limit
    upper[:, problem.slices["u"]] = limit
    lower, upper = ((b.ravel() / problem.scale)[problem.free] for b in (lower, upper))
    z0 = np.clip(z0, lower, upper)
    hessian = problem.cost_hessian()
    n_free = len(z0)
    closure = NonlinearConstraint(
        lambda z: problem.constraints(z, False)[0], 0.0, 0.0,
        jac=lambda z: problem.constraints(z, True)[1],
        # Gauss-Newton: the constraints' curvature left out of the Lagrangian's Hessian.
        hess=lambda z, multipliers: sparse.csr_matrix((n_free, n_free)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "delta_grad == 0.0" of quadratics
        solution = minimize(
            problem.cost, z0, jac=True, hess=lambda z: hessian, method="trust-constr",
            bounds=Bounds(lower, upper), constraints=[closure],
            options={"maxiter": int(max_iterations), "gtol": 1e-8, "xtol": 1e-12})
    x = problem.unpack(solution.x)
    violation = float(np.max(np.abs(problem.constraints(solution.x, False)[0])))
    if solution.status not in (1, 2) or violation > FEASIBILITY:
        raise PlanningError(
            f"singularity_crossing: the solver (trust-constr) failed after {solution.nit} "
            f"iterations: {solution.message} (largest constraint violation {violation:.3g}, "
            f"at most {FEASIBILITY:g}); try a longer duration, more knots or a higher "
            f"torque_limit", message=str(solution.message), violation=violation)
    residual, scale = problem.consistency(x)
    u = problem.part(x, "u")
    times = t0 + problem.h * np.arange(problem.K)
    report = CrossingReport(
        solve_time=_time.perf_counter() - started, iterations=int(solution.nit),
        constraint_violation=violation, consistency_residual=residual,
        consistency_scale=scale, crossing_time=problem.mid * problem.h,
        peak_torque=float(np.max(np.abs(u))), cost=float(solution.fun),
        message=str(solution.message))
    return TreeTrajectory(times, problem.part(x, "q"), problem.part(x, "v"),
                          problem.part(x, "a"), torque=u, report=report)


def _newton(closure: _PlanarClosure, q: np.ndarray, length: float,
            align: tuple[np.ndarray, float] | None = None) -> np.ndarray:
    """Least-norm Newton steps from q onto the loop (and onto the alignment if given)."""
    q = q.copy()
    for _ in range(_NEWTON):
        phi, jc, _, _ = closure.terms(q, 1)
        res, jac = phi / length, jc / length
        if align is not None:
            c, offset = align
            angle = float(c @ q) + offset
            res = np.append(res, np.sin(angle))
            jac = np.vstack([jac, np.cos(angle) * c])
        if np.max(np.abs(res)) < 1e-14:
            break
        q -= np.linalg.lstsq(jac, res, rcond=None)[0]
    return q


def _initial_guess(problem: _Problem, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Knot variables of the initial guess (see the module docstring)."""
    closure, K, h = problem.closure, problem.K, problem.h
    length = 1.0 / problem.row_pos
    singular = _newton(closure, 0.5 * (start + goal), length,
                       (problem.align, problem.align_offset))
    # Quadratic through start (s = 0), singular (s = 1/2) and goal (s = 1), timed by a
    # minimum-jerk s(t); the middle knot at s = 1/2.
    tau = np.arange(K) / (K - 1)
    s = (10.0 * tau**3 - 15.0 * tau**4 + 6.0 * tau**5)[:, None]
    path = (start * (2.0 * s - 1.0) * (s - 1.0) - singular * 4.0 * s * (s - 1.0)
            + goal * s * (2.0 * s - 1.0))
    q = np.array([_newton(closure, p, length) for p in path])
    q[0], q[-1], q[problem.mid] = start, goal, singular
    v = np.gradient(q, h, axis=0, edge_order=2)
    a = np.gradient(v, h, axis=0, edge_order=2)
    v[[0, -1]] = 0.0
    a[[0, -1]] = 0.0
    x = problem.template.copy()
    sl = problem.slices
    model, data = problem.model, problem.data
    for k in range(K):
        _, jc, _, _ = closure.terms(q[k], 1)
        # The speed on the loop's tangent (J_c v = 0).
        v[k] -= np.linalg.pinv(jc) @ (jc @ v[k])
        rhs = pin.rnea(model, data, q[k], v[k], a[k]) + problem.damping * v[k]
        ul = np.linalg.lstsq(np.hstack([problem.E, jc.T]), rhs, rcond=None)[0]
        x[k, sl["q"]], x[k, sl["v"]], x[k, sl["a"]] = q[k], v[k], a[k]
        x[k, sl["u"]], x[k, sl["lam"]] = ul[:problem.n], ul[problem.n:]
    return x
