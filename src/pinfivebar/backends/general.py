"""The Python backend for a general single loop (:mod:`pinfivebar.model.loop`).

The same protocol, stepper and integrators as :class:`~.python.PythonBackend`, whose
five-bar pieces are replaced by their general forms. The tree's joints are the motors
``m``, the loop's free joints ``f`` (its unactuated free spins, when its mobility
exceeds its motors: :func:`~pinfivebar.model.loop.free_motions`; often none) and the
dependent joints ``d``, the other passive ones, which the closure solves:

- the closure is solved numerically (:func:`~pinfivebar.model.loop.solve_loop`: Gauss--
  Newton, damped when needed) on the dependent joints, the motors and free joints held,
  from the previous closed configuration, walking the motors to their target in steps
  of at most :data:`MOTOR_STEP` so that the loop stays on the current assembly branch
  (if that walk fails, e.g. across a singularity, the walk is made from the assembly
  found at load);
- the loop's chart is ``(q_m, q_f)``, with ``S_c = d q_tree / d(q_m, q_f) = [I; -J_d^+
  J_mf]`` (nv, mobility), ``J_d^+`` the pseudo-inverse of the dependent columns of the
  (3- or 6-row, possibly redundant) constraint Jacobian, from its SVD; the ratio of its
  extreme singular values is the type 2 singularity measure. ``S = S_m``, its motor
  columns, is the map of :meth:`~GeneralBackend.null_space` (the free joints held) and
  ``S_f`` its free columns; the tree speed is ``S_m v + S_f v_f``, with the free speeds
  ``v_f`` the state's (:meth:`~GeneralBackend.set_velocity`);
- the motor terms are those of the motors with the free joints unactuated, exact: with
  ``H_c = S_c^T M S_c`` in blocks ``(m, f)`` and ``K = H_ff^-1 H_fm``, the free
  accelerations that a zero free-joint torque gives are eliminated through the
  dynamically consistent map ``S_red = S_m - S_f K``: ``H = S_red^T M S_red = H_mm -
  H_mf K``, ``bias = S_red^T rnea(q, v_tree, a_0)`` with ``a_0 = -J_d^+ J_c_dot v_tree``
  on the dependent joints (the closure frames' classical accelerations, linear and for
  a weld angular) and the friction ``S_red^T (b_f v_tree + c_f sign(v_tree))``, so that
  ``tau = H a + bias (+ friction)`` holds for the true motion (the free spin's inertia
  coupling and its speed's Coriolis terms included). Without free joints ``S_red = S``
  and these are the usual ``S^T M S`` and ``S^T rnea``;
- stepping on ``pinocchio.constraintDynamics`` in tree coordinates with a
  ``CONTACT_3D`` or ``CONTACT_6D`` constraint: the motor torques act on the motor
  joints, the free joints get none (only their friction); the proximal solver
  (``Settings.prox_*``, ``mu > 0``, at least :data:`WELD_MU` for a weld) handles the
  redundant rows of a 6D weld on a planar loop. The drift projection solves the
  dependent joints, keeping the motors' and the free joints' angles, the motors' speeds
  and the free joints' generalized momenta ``S_f^T M v`` (no impulse on a free spin);
- the endpoint Jacobian and its derivative are those of the effector frame in the
  mechanism's plane (the free spin does not move the effector: checked at load).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..exceptions import BackendError, SingularityError
from ..model.loop import LoopModel, closure_terms, solve_loop
from ..model.motors import coulomb_sign
from ..model.settings import Settings
from .protocol import Topology, closure_failure
from .python import PythonBackend, motor_speed_map

__all__ = ["MOTOR_STEP", "WELD_MU", "GeneralBackend", "loop_singularity"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Largest motor change [rad] of one closure solve; larger changes are walked in steps.
MOTOR_STEP = 0.1
#: Smallest proximal parameter of a 6D weld's solve: its redundant rows (three on a
#: planar loop) make the Delassus matrix singular, and below ~1e-11 the regularised
#: factorisation loses its pivots (NaN); at 1e-10 two iterations give the exact
#: accelerations (to ~1e-15 relative, checked against an SVD-reduced KKT solve).
WELD_MU = 1e-10


def loop_singularity(q: np.ndarray, measure: float) -> SingularityError:
    """The error for a rank-deficient passive closure Jacobian at motor angles q."""
    q = np.asarray(q, dtype=float)
    return SingularityError(
        f"parallel (type 2) singularity at q = {q.tolist()} rad: the passive joints' "
        f"closure Jacobian J_p is rank-deficient (smallest / largest singular value "
        f"{measure:.3e}); the loop gains an uncontrolled motion", q=q, kind="type 2",
        measure=float(measure))


class GeneralBackend(PythonBackend):
    """The Python backend of a general single loop (see the module docstring).

    Args:
        model: Pinocchio model of the tree (read, never changed).
        topology: Motors, passive joints and the loop (``topology.loop`` set).
        settings: Tolerances and iteration counts.

    Raises:
        BackendError: If the topology has no general loop (a serial tree or a planar
            five-bar: :class:`~.python.PythonBackend` runs those).
    """

    name = "python"

    def __init__(self, model: pin.Model, topology: Topology, settings: Settings) -> None:
        loop = topology.loop
        if loop is None or topology.frame_ids is None:
            kind = "planar five-bar" if topology.closed else "serial tree"
            raise BackendError(
                f"GeneralBackend runs a general single loop (topology.loop set); this "
                f"topology is a {kind}: use PythonBackend")
        super().__init__(model, topology, settings)
        self._loop: LoopModel = loop
        if loop.contact == "6d":  # the weld, in the first frame (its own convention)
            fa, fb = (model.frames[i] for i in self._frame_ids)
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, fa.parentJoint,
                                          fa.placement, fb.parentJoint, fb.placement,
                                          pin.ReferenceFrame.LOCAL)
            self._cms = pin.StdVec_RigidConstraintModel()
            self._cds = pin.StdVec_RigidConstraintData()
            self._cms.append(cm)
            self._cds.append(cm.createData())
            pin.initConstraintDynamics(model, self._cdata, self._cms, self._cds)
            self._prox = pin.ProximalSettings(settings.prox_absolute_accuracy,
                                              settings.prox_relative_accuracy,
                                              max(settings.prox_mu, WELD_MU),
                                              settings.prox_max_iterations)
        self._anchor = np.array(loop.assembly)
        self._q = self._anchor.copy()  # before any solve: the assembly found at load
        self._plane = loop.plane
        self._iterations = 5 * settings.closure_max_iterations
        # Free joints f (held by the closure, like the motors) and dependent joints d.
        self._f = np.array(loop.free_idx, dtype=int)
        free = set(loop.free_idx)
        self._d = np.array([i for i in topology.passive_idx if i not in free], dtype=int)
        self._chart = np.concatenate([self._m, self._f])  # the loop's chart (q_m, q_f)
        self._v_free = np.zeros(len(self._f))  # the free joints' speeds [rad/s]
        self._sc: np.ndarray | None = None  # S_c at the current configuration
        self._s_red: np.ndarray | None = None  # S_red = S_m - S_f K (free joints only)

    # ----------------------------------------------------------------- closure
    def _closure_terms(self, q_full: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual (3 or 6,) and constraint Jacobian (3 or 6, nv) at q_full."""
        return closure_terms(self._model, self._data, q_full, self._frame_ids,
                             self._loop.contact)

    def _solve(self, q: np.ndarray, tolerance: float, iterations: int
               ) -> tuple[np.ndarray, float, np.ndarray]:
        return solve_loop(self._model, self._data, q, self._frame_ids,
                          self._loop.contact, self._d, tolerance, iterations)

    def _forget(self) -> None:
        super()._forget()
        self._sc = self._s_red = None

    def close(self, guess: np.ndarray) -> None:
        """Close the loop at the motor angles of ``guess`` from the previous closed state.

        Raises:
            ClosureError: If the iterations do not converge.
            SingularityError: If the closed configuration is singular (type 2).
        """
        self.key = None
        self._forget()
        target = np.asarray(guess, dtype=float)[self._m]
        found = self._walk(self._anchor, target)
        if isinstance(found, float):  # the load-time assembly's branch, then
            found = self._walk(np.array(self._loop.assembly), target)
        if isinstance(found, float):
            raise closure_failure(target, found)
        q, jc = found
        self._q = q
        self._jc = jc
        self.null_space()  # raises at a type 2 singularity
        self._anchor = q.copy()
        self.key = tuple(target.tolist())

    def _walk(self, start_q: np.ndarray, target: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray] | float:
        """Close the loop at motor angles ``target`` walking from ``start_q``.

        Returns the closed configuration and its constraint Jacobian, or the residual
        norm where the walk stopped.
        """
        q = start_q.copy()
        start = q[self._m].copy()
        jump = float(np.max(np.abs(target - start))) if self._n else 0.0
        steps = max(1, math.ceil(jump / MOTOR_STEP))
        tolerance = self._settings.closure_tolerance
        for k in range(1, steps + 1):
            q[self._m] = target if k == steps else start + (target - start) * (k / steps)
            q, norm, jc = self._solve(q, tolerance, self._iterations)
            if not norm <= tolerance:
                return norm
        return q, jc

    def set_configuration(self, q_full: np.ndarray) -> None:
        """Take ``q_full`` [rad] as the closed configuration (and the next solves' start)."""
        super().set_configuration(q_full)
        self._anchor = self._q.copy()

    def configuration(self) -> np.ndarray:
        """The current tree configuration [rad] (before any solve: the assembly at load)."""
        return self._q.copy()

    def set_velocity(self, v_tree: np.ndarray) -> None:
        """Take the free joints' speeds [rad/s] from the tree speeds ``v_tree`` (nv,).

        The motor terms at motor speeds v read the tree speed ``S_m v + S_f v_f``; a loop
        without free joints reads nothing here.
        """
        if len(self._f):
            self._v_free = np.array(np.asarray(v_tree, dtype=float)[self._f])

    def _passive_inverse(self, jc: np.ndarray, q: np.ndarray, check: bool) -> np.ndarray:
        """Pseudo-inverse of J_d from its SVD; a type 2 singularity raises if ``check``."""
        u, sigma, vt = np.linalg.svd(jc[:, self._d], full_matrices=False)
        if check and sigma[-1] < self._topology.det_tolerance * sigma[0]:
            raise loop_singularity(q[self._m], sigma[-1] / sigma[0])
        return (vt.T / sigma) @ u.T

    def null_space(self) -> np.ndarray:
        """S = S_m = d q_tree / d q_m (the free joints held) at the current configuration.

        Shape (nv, n); ``J_c S = 0``.

        Raises:
            SingularityError: If J_d is rank-deficient (type 2).
        """
        if self._s is None:
            if self._jc is None:
                self._jc = self._closure_terms(self._q)[1]
            self._jp_inv = self._passive_inverse(self._jc, self._q, True)
            self._sc = motor_speed_map(self._model.nv, self._chart, self._d, self._jc,
                                       self._jp_inv)
            self._s = self._sc[:, :self._n]
        return self._s

    def chart_map(self) -> np.ndarray:
        """``S_c = d q_tree / d(q_m, q_f)`` (nv, mobility): motors first, then free joints.

        Raises:
            SingularityError: If J_d is rank-deficient (type 2).
        """
        self.null_space()
        assert self._sc is not None
        return self._sc

    def free_speed_map(self) -> np.ndarray:
        """``S_f = d q_tree / d q_f`` (nv, n_free), the chart's free columns."""
        return self.chart_map()[:, self._n:]

    def _reduced_map(self) -> np.ndarray:
        """``S_red = S_m - S_f H_ff^-1 H_fm`` (nv, n): the motors, the free joints unactuated."""
        if self._s_red is None:
            s = self.null_space()
            if not len(self._f):
                self._s_red = s
            else:
                sc, n = self.chart_map(), self._n
                h_c = sc.T @ self._tree_mass() @ sc
                gain = np.linalg.solve(h_c[n:, n:], h_c[n:, :n])
                self._s_red = s - sc[:, n:] @ gain
        return self._s_red

    def mass_matrix(self) -> np.ndarray:
        """H = S_red^T M S_red [kg m^2], shape (n, n) (``S^T M S`` without free joints)."""
        if self._h is None:
            s_red = self._reduced_map()
            self._h = s_red.T @ self._tree_mass() @ s_red
        return self._h.copy()

    def _tree_velocity(self, v: np.ndarray) -> np.ndarray:
        """The tree speed S_m v + S_f v_f [rad/s] at motor speeds v [rad/s]."""
        v_tree = self.null_space() @ v
        if len(self._f):
            v_tree = v_tree + self.free_speed_map() @ self._v_free
        return v_tree

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """The joints' friction ``S_red^T (b_f v_tree + c_f sign(v_tree))`` [N m]."""
        v_tree = self._tree_velocity(v)
        model = self._model
        return self._reduced_map().T @ (np.asarray(model.damping) * v_tree
                                        + np.asarray(model.friction) * coulomb_sign(v_tree))

    def _null_space_at(self, q_full: np.ndarray) -> np.ndarray:
        """S_c at a tree configuration other than the current one (no caching).

        Shape (nv, mobility): the chart's map, which the Coulomb friction step reads.
        """
        jc = self._closure_terms(q_full)[1]
        return motor_speed_map(self._model.nv, self._chart, self._d, jc,
                               self._passive_inverse(jc, q_full, False))

    def _drift(self, q: np.ndarray, v_tree: np.ndarray, a_tree: np.ndarray) -> np.ndarray:
        """``J_c a + J_c_dot v`` from the closure frames' classical accelerations."""
        model, data = self._model, self._data
        fa, fb = self._frame_ids
        pin.forwardKinematics(model, data, q, v_tree, a_tree)
        acc_a = pin.getFrameClassicalAcceleration(model, data, fa, _LWA)
        acc_b = pin.getFrameClassicalAcceleration(model, data, fb, _LWA)
        linear = acc_a.linear - acc_b.linear
        if self._loop.contact == "3d":
            return linear
        return np.concatenate([linear, acc_a.angular - acc_b.angular])

    def _bias(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bias torques (n,) [N m], the tree velocity S v and S (nv, n)."""
        s = self.null_space()
        v_tree = self._tree_velocity(v)
        a_0 = np.zeros(self._model.nv)
        a_0[self._d] = -self._jp_inv @ self._drift(self._q, v_tree, a_0)
        tau = pin.rnea(self._model, self._data, self._q, v_tree, a_0)
        return self._reduced_map().T @ tau, v_tree, s

    def motor_dynamics(self, v: np.ndarray) -> tuple:
        """(H, bias, J, J_dot): J, J_dot of the effector in the mechanism's plane."""
        h = self.mass_matrix()
        bias, v_tree, s = self._bias(v)
        model, data = self._model, self._data
        fa, fb = self._frame_ids
        rows = 3 if self._loop.contact == "3d" else 6
        pin.computeJointJacobiansTimeVariation(model, data, self._q, v_tree)
        eff = self._loop.effector_id
        je = pin.getFrameJacobian(model, data, eff, _LWA)[:3]
        dje = pin.getFrameJacobianTimeVariation(model, data, eff, _LWA)[:3]
        djc = (pin.getFrameJacobianTimeVariation(model, data, fa, _LWA)
               - pin.getFrameJacobianTimeVariation(model, data, fb, _LWA))[:rows]
        s_dot = np.zeros_like(s)
        s_dot[self._d] = -self._jp_inv @ (djc @ s)
        plane = self._plane.T
        return h, bias, plane @ je @ s, plane @ (dje @ s + je @ s_dot)

    # ----------------------------------------------------------------- stepping
    def _project(self, y: np.ndarray) -> bool:
        """Project a drifting state y = (q, v) back onto the loop in place (own branch).

        The dependent joints are solved, the motors' and free joints' angles kept. The
        speeds keep the motors' and the free joints' generalized momenta ``S_f^T M v``
        (the free speeds the kinetic metric puts nearest, so that the projection gives
        the free spin no impulse: its momentum, and the energy to first order, are kept);
        the dependent speeds then close the loop.
        """
        nv, c, d = self._model.nv, self._chart, self._d
        s = self._settings
        q, norm, jc = self._solve(y[:nv], s.projection_tolerance, s.projection_max_iterations)
        if not (math.isfinite(norm) and norm <= s.projection_tolerance):
            return False
        y[:nv] = q
        jd_inv = self._passive_inverse(jc, q, False)
        if len(self._f):
            v, n = y[nv:].copy(), self._n
            sc = motor_speed_map(nv, c, d, jc, jd_inv)
            mass = pin.crba(self._model, self._data, q)
            s_m, s_f = sc[:, :n], sc[:, n:]
            moved = s_m @ v[self._m]
            free = np.linalg.solve(s_f.T @ mass @ s_f, s_f.T @ mass @ (v - moved))
            y[nv:] = moved + s_f @ free
        else:
            y[nv + d] = -jd_inv @ (jc[:, c] @ y[nv + c])
        return True
