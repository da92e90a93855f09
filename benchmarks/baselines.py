"""Hand-written baselines and reference solutions for the benchmark.

All of them apply the same sampled PD law as ``PDController`` with measured speeds,
held over each step (zero-order hold)::

    tau_i = clip(kp (q_d,i - q_i) + kd (v_d,i - v_i), -limit, limit)

from a joint reference ``q_d, v_d`` precomputed by the caller (outside any timed region).

- :func:`analytic_rk4_numpy` and :func:`analytic_rk4_floats`: RK4 on the tutorial's
  alpha/beta/gamma model (:class:`pinfivebar.tutorial.analytic.TutorialModel`), the first
  calling ``TutorialModel.forward_dynamics`` (NumPy), the second with the same formulas
  inlined in Python floats (the cheapest a minimal-coordinate model can be from Python).
- :class:`TreeRK4`: ``pin.constraintDynamics`` on the tree, RK4 written out plainly —
  what a user would write with Pinocchio alone.
- :func:`reference_analytic` / :func:`reference_reduced`: tight-tolerance ``solve_ivp``
  (DOP853) solutions, one call per control interval, on the analytic model and on
  ``Robot.forward_dynamics`` respectively, for any law (:func:`pd_law`,
  :func:`controller_law`): sampled and held (the engines' law), or evaluated
  continuously within each interval (MuJoCo's in-model PD).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from pinfivebar import Controller, Robot
from pinfivebar.model.description import CLOSURE_FRAMES, MOTOR_JOINTS
from pinfivebar.tutorial.analytic import TutorialModel


def _pd(kp: float, kd: float, qd: np.ndarray, vd: np.ndarray, q: np.ndarray, v: np.ndarray,
        limit: float) -> np.ndarray:
    return np.clip(kp * (qd - q) + kd * (vd - v), -limit, limit)


def analytic_rk4_numpy(model: TutorialModel, q0: np.ndarray, v0: np.ndarray,
                       q_des: np.ndarray, v_des: np.ndarray, kp: float, kd: float, h: float,
                       limit: float) -> np.ndarray:
    """RK4 on ``TutorialModel.forward_dynamics``; returns motor angles (N, 2) [rad]."""
    fd = model.forward_dynamics
    n = len(q_des)
    out = np.empty((n, 2))
    q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
    out[0] = q
    for i in range(n - 1):
        tau = _pd(kp, kd, q_des[i], v_des[i], q, v, limit)
        a1 = fd(q, v, tau)
        v2 = v + 0.5 * h * a1
        a2 = fd(q + 0.5 * h * v, v2, tau)
        v3 = v + 0.5 * h * a2
        a3 = fd(q + 0.5 * h * v2, v3, tau)
        v4 = v + h * a3
        a4 = fd(q + h * v3, v4, tau)
        q = q + h / 6.0 * (v + 2.0 * (v2 + v3) + v4)
        v = v + h / 6.0 * (a1 + 2.0 * (a2 + a3) + a4)
        out[i + 1] = q
    return out


def analytic_rk4_floats(model: TutorialModel, q0: np.ndarray, v0: np.ndarray,
                        q_des: np.ndarray, v_des: np.ndarray, kp: float, kd: float, h: float,
                        limit: float) -> np.ndarray:
    """The same RK4 with alpha/beta/gamma inlined in Python floats; motor angles (N, 2)."""
    alpha = model.alpha
    c = 2.0 * model.mass * model.length * model.com_distance  # beta = c cos, gamma = c sin
    cos, sin = math.cos, math.sin

    def acc(ql: float, qr: float, vl: float, vr: float, tl: float, tr: float
            ) -> tuple[float, float]:
        d = qr - ql
        beta, gamma = c * cos(d), c * sin(d)
        rl = tl + gamma * vr * vr  # tau - V, V = (-gamma vR^2, gamma vL^2)
        rr = tr - gamma * vl * vl
        det = alpha * alpha - beta * beta
        return (alpha * rl - beta * rr) / det, (alpha * rr - beta * rl) / det

    n = len(q_des)
    qd_l, qd_r = q_des[:, 0].tolist(), q_des[:, 1].tolist()
    vd_l, vd_r = v_des[:, 0].tolist(), v_des[:, 1].tolist()
    ql, qr = float(q0[0]), float(q0[1])
    vl, vr = float(v0[0]), float(v0[1])
    hl, h2, h6 = h, 0.5 * h, h / 6.0
    out_l = [ql]
    out_r = [qr]
    for i in range(n - 1):
        tl = min(max(kp * (qd_l[i] - ql) + kd * (vd_l[i] - vl), -limit), limit)
        tr = min(max(kp * (qd_r[i] - qr) + kd * (vd_r[i] - vr), -limit), limit)
        a1l, a1r = acc(ql, qr, vl, vr, tl, tr)
        v2l, v2r = vl + h2 * a1l, vr + h2 * a1r
        a2l, a2r = acc(ql + h2 * vl, qr + h2 * vr, v2l, v2r, tl, tr)
        v3l, v3r = vl + h2 * a2l, vr + h2 * a2r
        a3l, a3r = acc(ql + h2 * v2l, qr + h2 * v2r, v3l, v3r, tl, tr)
        v4l, v4r = vl + hl * a3l, vr + hl * a3r
        a4l, a4r = acc(ql + hl * v3l, qr + hl * v3r, v4l, v4r, tl, tr)
        ql += h6 * (vl + 2.0 * (v2l + v3l) + v4l)
        qr += h6 * (vr + 2.0 * (v2r + v3r) + v4r)
        vl += h6 * (a1l + 2.0 * (a2l + a3l) + a4l)
        vr += h6 * (a1r + 2.0 * (a2r + a3r) + a4r)
        out_l.append(ql)
        out_r.append(qr)
    return np.column_stack([out_l, out_r])


class TreeRK4:
    """``pin.constraintDynamics`` on the tree with a plain RK4 loop (no pinfivebar Robot).

    The model is read from the URDF with Pinocchio directly; the loop closure is a 3-D
    point constraint between the ``tip_left`` and ``tip_right`` frames. The proximal
    solver uses the same settings as pinfivebar (accuracy 1e-14, mu = 1e-9, at most 20
    iterations; mu > 0 because the 3-D constraint of a planar loop has a redundant row).
    No drift correction: the closure residual is what RK4 alone leaves.

    Args:
        urdf: Path of the tree's URDF.
        gravity: Gravity [m/s^2].
    """

    def __init__(self, urdf: str | Path, gravity: tuple[float, float, float]) -> None:
        model = pin.buildModelFromUrdf(str(urdf))
        model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
        fa, fb = (model.frames[model.getFrameId(n)] for n in CLOSURE_FRAMES)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, fa.parentJoint,
                                      fa.placement, fb.parentJoint, fb.placement,
                                      pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        self.model = model
        self.data = model.createData()
        self.cmodels = pin.StdVec_RigidConstraintModel()
        self.cmodels.append(cm)
        self.cdatas = pin.StdVec_RigidConstraintData()
        self.cdatas.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.cmodels, self.cdatas)
        self.prox = pin.ProximalSettings(1e-14, 1e-14, 1e-9, 20)
        self.motor_index = np.array([model.joints[model.getJointId(m)].idx_v
                                     for m in MOTOR_JOINTS])
        self.frame_ids = tuple(model.getFrameId(n) for n in CLOSURE_FRAMES)

    def run_pd(self, q0: np.ndarray, v0: np.ndarray, q_des: np.ndarray, v_des: np.ndarray,
               kp: float, kd: float, h: float, limit: float) -> np.ndarray:
        """Integrate from tree state (q0, v0); returns tree configurations (N, nq) [rad]."""
        model, data, cm, cd, prox = self.model, self.data, self.cmodels, self.cdatas, self.prox
        fd = pin.constraintDynamics
        mot = self.motor_index
        n = len(q_des)
        out = np.empty((n, model.nq))
        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        tau = np.zeros(model.nv)
        out[0] = q
        for i in range(n - 1):
            tau[mot] = _pd(kp, kd, q_des[i], v_des[i], q[mot], v[mot], limit)
            a1 = fd(model, data, q, v, tau, cm, cd, prox)
            v2 = v + 0.5 * h * a1
            a2 = fd(model, data, q + 0.5 * h * v, v2, tau, cm, cd, prox)
            v3 = v + 0.5 * h * a2
            a3 = fd(model, data, q + 0.5 * h * v2, v3, tau, cm, cd, prox)
            v4 = v + h * a3
            a4 = fd(model, data, q + h * v3, v4, tau, cm, cd, prox)
            q = q + h / 6.0 * (v + 2.0 * (v2 + v3) + v4)
            v = v + h / 6.0 * (a1 + 2.0 * (a2 + a3) + a4)
            out[i + 1] = q
        return out

    def closure_residuals(self, q_hist: np.ndarray) -> np.ndarray:
        """Distance between the closure frames at each tree configuration [m]."""
        model, data = self.model, self.model.createData()
        fa, fb = self.frame_ids
        out = np.empty(len(q_hist))
        for i, q in enumerate(q_hist):
            pin.forwardKinematics(model, data, q)
            pa = pin.updateFramePlacement(model, data, fa).translation
            pb = pin.updateFramePlacement(model, data, fb).translation
            out[i] = np.linalg.norm(pa - pb)
        return out


#: A control law at tick i: ``law(i, q, v)`` -> motor torques [N m].
Law = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


def pd_law(kp: float, kd: float, q_des: np.ndarray, v_des: np.ndarray, limit: float) -> Law:
    """The clipped PD on the reference sample of tick i (the engines' law)."""
    return lambda i, q, v: _pd(kp, kd, q_des[i], v_des[i], q, v, limit)


def controller_law(controller: Controller, times: np.ndarray, limit: float) -> Law:
    """A bound controller's ``torque(times[i], q, v)``, clipped to the effort limit.

    The controller must be bound to ``times``; ticks are visited in order.
    """
    controller.reset()
    return lambda i, q, v: np.clip(controller.torque(float(times[i]), q, v), -limit, limit)


def _reference(accel: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
               q0: np.ndarray, v0: np.ndarray, law: Law, n: int, h: float, rtol: float,
               atol: float, continuous: bool) -> np.ndarray:
    """DOP853 over each step separately; motor angles at the n samples.

    ``continuous=False``: the torque of tick i is evaluated at the start of step i and
    held over it (zero-order hold, the sampled-data system of ``simulate``).
    ``continuous=True``: the law of tick i (its reference sample held) is evaluated at
    every state inside step i (what a PD inside a MuJoCo model does, its actuators being
    evaluated at each RK4 stage).
    """
    out = np.empty((n, 2))
    y = np.concatenate([q0, v0]).astype(float)
    out[0] = y[:2]
    for i in range(n - 1):
        if continuous:
            def rhs(_t: float, s: np.ndarray, i: int = i) -> np.ndarray:
                return np.concatenate([s[2:], accel(s[:2], s[2:], law(i, s[:2], s[2:]))])
        else:
            tau = law(i, y[:2], y[2:])

            def rhs(_t: float, s: np.ndarray, tau: np.ndarray = tau) -> np.ndarray:
                return np.concatenate([s[2:], accel(s[:2], s[2:], tau)])

        sol = solve_ivp(rhs, (0.0, h), y, method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"reference solution failed on interval {i}: {sol.message}")
        y = sol.y[:, -1]
        out[i + 1] = y[:2]
    return out


def reference_analytic(model: TutorialModel, q0: np.ndarray, v0: np.ndarray, law: Law,
                       n: int, h: float, tol: float = 1e-12,
                       continuous: bool = False) -> np.ndarray:
    """Reference motor angles (n, 2) on the analytic model, rtol = atol = ``tol``."""
    return _reference(model.forward_dynamics, q0, v0, law, n, h, tol, tol, continuous)


def reference_reduced(robot: Robot, q0: np.ndarray, v0: np.ndarray, law: Law, n: int,
                      h: float, tol: float = 1e-11, continuous: bool = False) -> np.ndarray:
    """Reference motor angles (n, 2) on ``robot.forward_dynamics`` (motor coordinates)."""
    return _reference(robot.forward_dynamics, q0, v0, law, n, h, tol, tol, continuous)
