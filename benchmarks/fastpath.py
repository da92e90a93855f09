"""Prototype of a lean motor-coordinate path for ``Robot`` (a comparison, not package code).

``Robot`` spent most of its time in Python around Pinocchio (see benchmarks/README.md for
the profile): argument checks with ``np.all``, ``np.linalg.solve`` and ``np.linalg.det``
on 2x2 matrices (about 10 us each, mostly NumPy's Python wrapper and ``errstate``), the
closure Jacobian computed twice (once in ``full_configuration``'s Newton check, again for
the null space) and, for the bias, a second-order pass
(``computeJointJacobiansTimeVariation`` + ``rnea``). ``Robot`` now follows this prototype
for the cache, the closure and the 2x2 algebra (and caches H as well); it keeps
``forward_dynamics = H^-1 (tau - bias)`` with the bias from one ``rnea``, where this
prototype calls ``constraintDynamics``.

This class does the same job with:

- one cached closed configuration *and* its null-space map ``S``, keyed on the motor
  angles (repeated calls at one state, as a controller makes, skip all kinematics);
- the closed-form assembly of ``Robot._assembly_guess`` in Python floats (the same
  floating-point operations), checked with one ``computeJointJacobians`` and the two
  closure frames' ``updateFramePlacement`` (cheaper from Python than indexing
  ``data.oMf``); the same Jacobians give ``S``
  (Newton refinement only as a fallback, through ``Robot.full_configuration``);
- 2x2 solves and determinants written out;
- forward dynamics as the motor rows of ``pin.constraintDynamics(q_tree, S v, tau)``
  (no mass matrix, no bias, no ``S_dot``), and the bias as ``-H a(tau = 0)``.

:func:`check` compares every output with the ``Robot`` methods.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pinfivebar import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class FastMotorDynamics:
    """Lean ``mass_matrix`` / ``bias_forces`` / ``forward_dynamics`` of a closed five-bar.

    Args:
        robot: A closed (five-bar) :class:`pinfivebar.Robot`.
    """

    def __init__(self, robot: Robot) -> None:
        if not robot.is_closed:
            raise ValueError("the fast path is for closed robots")
        self.robot = robot
        model = robot.model
        self.model = model
        self.data = model.createData()
        self.cdata = model.createData()
        self.cmodels = robot._constraint_models
        self.cdatas = pin.StdVec_RigidConstraintData()
        self.cdatas.append(self.cmodels[0].createData())
        pin.initConstraintDynamics(model, self.cdata, self.cmodels, self.cdatas)
        self.prox = pin.ProximalSettings(robot._prox.absolute_accuracy,
                                         robot._prox.relative_accuracy, robot._prox.mu,
                                         robot._prox.max_iter)
        self.fa, self.fb = robot._frame_ids
        self.m0, self.m1 = (int(i) for i in robot.motor_v_idx)
        self.p0, self.p1 = (int(i) for i in robot.passive_v_idx)
        self.nq = model.nq
        self.sigma = 1.0 if robot.assembly_mode == "+" else -1.0
        self.det_tol = 1e-9 * robot._length_scale ** 2  # robot.SINGULAR_TOLERANCE * L^2
        self.legs = robot._legs
        self._key: tuple[float, float] | None = None
        self._q_full = self._s = None
        self._tau_full = np.zeros(model.nv)

    # ------------------------------------------------------------------ closure
    def _guess(self, q0: float, q1: float) -> np.ndarray | None:
        """Robot._assembly_guess in floats; None where it would raise (use the fallback)."""
        left, right = self.legs
        t0 = left.motor_sign * q0 + left.proximal_offset
        t1 = right.motor_sign * q1 + right.proximal_offset
        elx = left.motor[0] + left.proximal * math.cos(t0)
        ely = left.motor[1] + left.proximal * math.sin(t0)
        erx = right.motor[0] + right.proximal * math.cos(t1)
        ery = right.motor[1] + right.proximal * math.sin(t1)
        dx, dy = erx - elx, ery - ely
        dist = math.hypot(dx, dy)
        r1, r2 = left.distal, right.distal
        if dist < 1e-12 * self.robot._length_scale:
            return None
        a = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist)
        h2 = r1 * r1 - a * a
        if h2 < 0.0:
            return None
        ux, uy = dx / dist, dy / dist
        hs = self.sigma * math.sqrt(h2)
        px = elx + a * ux + hs * -uy
        py = ely + a * uy + hs * ux
        q_full = np.zeros(self.nq)
        q_full[self.m0] = q0
        q_full[self.m1] = q1
        for k, (leg, ex, ey, qk) in enumerate(((left, elx, ely, q0), (right, erx, ery, q1))):
            theta = math.atan2(py - ey, px - ex)
            passive = leg.passive_sign * (theta - leg.motor_sign * qk - leg.distal_offset)
            q_full[self.p0 if k == 0 else self.p1] = math.atan2(math.sin(passive),
                                                               math.cos(passive))
        return q_full

    def closed(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closed tree configuration (nq,) and null-space map S (nv, 2) at motor angles q."""
        q0, q1 = float(q[0]), float(q[1])
        if self._key is not None and self._key == (q0, q1):
            return self._q_full, self._s
        if not (math.isfinite(q0) and math.isfinite(q1)):
            raise ValueError(f"q must be finite, got {[q0, q1]}")
        model, data = self.model, self.data
        q_full = self._guess(q0, q1)
        for attempt in range(2):
            if q_full is None:  # the robot's own Newton solve raises the right error
                q_full = self.robot.full_configuration(np.array([q0, q1]))
            pin.computeJointJacobians(model, data, q_full)  # also forward kinematics
            r = (pin.updateFramePlacement(model, data, self.fa).translation
                 - pin.updateFramePlacement(model, data, self.fb).translation)
            if attempt or r.dot(r) <= 1e-26:  # robot.CLOSURE_TOLERANCE ** 2
                break
            q_full = None
        ja = pin.getFrameJacobian(model, data, self.fa, _LWA)
        jb = pin.getFrameJacobian(model, data, self.fb, _LWA)
        jc = (ja[:2] - jb[:2]).tolist()
        m0, m1, p0, p1 = self.m0, self.m1, self.p0, self.p1
        a, b, c, d = jc[0][p0], jc[0][p1], jc[1][p0], jc[1][p1]  # J_p
        e, f, g, h = jc[0][m0], jc[0][m1], jc[1][m0], jc[1][m1]  # J_a
        det = a * d - b * c
        if abs(det) < self.det_tol:
            self.robot._check_type2(np.array([[a, b], [c, d]]), np.array([q0, q1]))
        # S = [I; -J_p^{-1} J_a] with J_p^{-1} = [[d, -b], [-c, a]] / det
        rows = [None] * self.nq
        rows[m0], rows[m1] = (1.0, 0.0), (0.0, 1.0)
        rows[p0] = ((b * g - d * e) / det, (b * h - d * f) / det)
        rows[p1] = ((c * e - a * g) / det, (c * f - a * h) / det)
        s = np.array(rows)
        self._key, self._q_full, self._s = (q0, q1), q_full, s
        return q_full, s

    # ------------------------------------------------------------------ dynamics
    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Closed tree configuration [rad], shape (nq,)."""
        return self.closed(q)[0].copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """H = S^T M S [kg m^2], shape (2, 2)."""
        q_full, s = self.closed(q)
        return s.T @ pin.crba(self.model, self.data, q_full) @ s

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Motor accelerations [rad/s^2]: the motor rows of constraintDynamics on the tree."""
        q_full, s = self.closed(q)
        tau_full = self._tau_full
        tau_full[self.m0] = tau[0]
        tau_full[self.m1] = tau[1]
        a = pin.constraintDynamics(self.model, self.cdata, q_full, s @ v, tau_full,
                                   self.cmodels, self.cdatas, self.prox)
        return a[[self.m0, self.m1]]

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """tau = H a + bias, so bias = -H a(tau = 0) [N m]."""
        return -self.mass_matrix(q) @ self.forward_dynamics(q, v, (0.0, 0.0))


def check(robot: Robot, states: np.ndarray, speeds: np.ndarray, torques: np.ndarray
          ) -> dict[str, float]:
    """Largest differences between the prototype and the Robot methods on given states."""
    fast = FastMotorDynamics(robot)
    worst = {"mass_matrix": 0.0, "bias_forces": 0.0, "forward_dynamics": 0.0,
             "full_configuration": 0.0}
    for q, v, tau in zip(states, speeds, torques, strict=True):
        fast._key = None
        worst["full_configuration"] = max(worst["full_configuration"], float(np.max(np.abs(
            fast.closed(q)[0] - robot.full_configuration(q)))))
        for name in ("mass_matrix", "bias_forces", "forward_dynamics"):
            args = {"mass_matrix": (q,), "bias_forces": (q, v),
                    "forward_dynamics": (q, v, tau)}[name]
            ref = getattr(robot, name)(*args)
            got = getattr(fast, name)(*args)
            scale = max(1.0, float(np.max(np.abs(ref))))
            worst[name] = max(worst[name], float(np.max(np.abs(got - ref))) / scale)
    return worst
