"""The Python backend: the reference implementation of :class:`~.protocol.Backend`.

Everything runs on Pinocchio's Python bindings. In motor coordinates, at the current
closed tree configuration ``q_tree``:

- ``S = d q_tree / d q_motor = [I; -J_p^-1 J_a]`` (the null space of the planar closure
  Jacobian ``J_c = [J_a, J_p]``, rows placed by the motor and passive indices);
- ``H = S^T M S`` with ``M`` from ``crba``;
- ``bias = S^T rnea(q_tree, S v, a_0)`` with ``a_0 = S_dot v``: zero motor accelerations
  and the passive ones that keep the loop closed, ``-J_p^-1 (J_c_dot S v)``, where
  ``J_c_dot S v`` is the difference of the closure frames' classical accelerations;
- ``tau = H a + bias``.

A serial tree has no passive joints: ``S = I`` and ``a_0 = 0``, through the same code.

The stepper integrates ``y = (q_tree, v_tree)`` on ``constraintDynamics`` with classical
RK4 (or explicit or semi-implicit Euler, :data:`~.protocol.INTEGRATORS`). The stages live
in one buffer whose row ``j`` is ``(q_j, v_j, a_j)``, so the stage state and its
derivative are two overlapping views and each stage is one dynamics call plus two
in-place NumPy operations.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pinocchio as pin

from ..exceptions import SingularityError
from ..model.motors import friction_torque
from ..model.settings import Settings
from .coulomb import coulomb_speeds
from .laws import check_law_run, law_torque
from .protocol import (
    LAWS,
    LawRun,
    Status,
    Topology,
    closure_failure,
    mass_matrix_error,
    type2_singularity,
)

__all__ = ["PythonBackend"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_TINY = sys.float_info.min
# NumPy's C functions past the __array_function__ dispatcher (~0.2 us a call).
_dot = getattr(np.dot, "__wrapped__", np.dot)
_copy = getattr(np.copyto, "__wrapped__", np.copyto)


def _det2(jp: np.ndarray) -> float:
    """Determinant of the 2 x 2 passive closure Jacobian (a closed loop has 2 passive joints)."""
    (a, b), (c, d) = jp.tolist()
    return a * d - b * c


def _positive_definite(h: np.ndarray) -> bool:
    """True if the mass matrix ``h`` is positive definite."""
    try:
        np.linalg.cholesky(h)
    except np.linalg.LinAlgError:
        return False
    return True


class PythonBackend:
    """The reference backend on Pinocchio's Python bindings.

    Args:
        model: Pinocchio model of the tree (read, never changed).
        topology: Motors, passive joints and closure frames.
        settings: Tolerances and iteration counts.
    """

    name = "python"
    available = True  # runs wherever Pinocchio's Python bindings do

    def __init__(self, model: pin.Model, topology: Topology, settings: Settings) -> None:
        self._model = model
        self._topology = topology
        self._settings = settings
        self._data = model.createData()
        self._cdata = model.createData()
        self._m = np.array(topology.motor_idx, dtype=int)
        self._p = np.array(topology.passive_idx, dtype=int)
        self._n = len(self._m)
        # The joints of the chart whose speeds the Coulomb friction step solves: the
        # motors (a general loop adds its free joints, :mod:`.general`).
        self._chart = self._m
        self._cms = pin.StdVec_RigidConstraintModel()
        self._cds = pin.StdVec_RigidConstraintData()
        frame_ids = topology.frame_ids
        if frame_ids is not None:
            # The closure frames, set on a loop only: a serial tree has none, and the
            # closure methods that read them run only on a loop.
            self._frame_ids: tuple[int, int] = frame_ids
            fa, fb = (model.frames[i] for i in frame_ids)
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, fa.parentJoint,
                                          fa.placement, fb.parentJoint, fb.placement, _LWA)
            self._cms.append(cm)
            self._cds.append(cm.createData())
        pin.initConstraintDynamics(model, self._cdata, self._cms, self._cds)
        self._prox = settings.proximal()
        self._buffers = _stage_buffers(model.nq)
        # Friction of the tree's joints (model.damping, model.friction: see model.motors).
        damping, coulomb = (np.array(x, dtype=float) for x in (model.damping, model.friction))
        self._damping = damping if np.any(damping != 0.0) else None
        self._coulomb_idx = np.flatnonzero(coulomb != 0.0)
        self._coulomb = coulomb[self._coulomb_idx]
        self.key: tuple[float, ...] | None = None
        # The current tree configuration: empty until close() or set_configuration().
        self._q: np.ndarray = np.empty(0)
        # Terms at the current configuration, each computed when first asked (None: not yet).
        self._jc: np.ndarray | None = None
        self._s: np.ndarray | None = None
        self._mass: np.ndarray | None = None
        self._h: np.ndarray | None = None
        # J_p^-1 of a loop, set by null_space() with ``_s`` and read only after it.
        self._jp_inv: np.ndarray = np.empty((0, 0))

    def _forget(self) -> None:
        """Drop the terms computed at the current configuration."""
        self._jc = self._s = self._mass = self._h = None

    # ----------------------------------------------------------------- closure
    def _closure_terms(self, q_full: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual p_a - p_b (3,) [m] and planar closure Jacobian (2, nv) at q_full."""
        model, data = self._model, self._data
        fa, fb = self._frame_ids
        pin.computeJointJacobians(model, data, q_full)
        pa = pin.updateFramePlacement(model, data, fa).translation
        pb = pin.updateFramePlacement(model, data, fb).translation
        jc = (pin.getFrameJacobian(model, data, fa, _LWA)[:2]
              - pin.getFrameJacobian(model, data, fb, _LWA)[:2])
        return pa - pb, jc

    def close(self, guess: np.ndarray) -> None:
        """Solve the passive angles by Newton from ``guess`` (tree configuration [rad]).

        Raises:
            SingularityError: If J_p is singular on the way (type 2).
            ClosureError: If the iterations do not converge.
        """
        q = np.array(guess, dtype=float)
        self.key = None
        self._forget()
        topo, s = self._topology, self._settings
        if topo.closed:
            p = self._p
            for _ in range(s.closure_max_iterations):
                residual, jc = self._closure_terms(q)
                norm = float(np.linalg.norm(residual))
                if norm <= s.closure_tolerance:
                    break
                jp = jc[:, p]
                det = _det2(jp)
                if abs(det) < topo.det_tolerance:
                    raise type2_singularity(q[self._m], det)
                q[p] -= np.linalg.solve(jp, residual[:2])
            else:
                raise closure_failure(q[self._m], norm)
            self._jc = jc
        self._q = q
        self.key = tuple(q[self._m].tolist())

    def set_configuration(self, q_full: np.ndarray) -> None:
        """Take ``q_full`` [rad] as the closed configuration, as it is."""
        self._forget()
        self._q = np.array(q_full, dtype=float)
        self.key = tuple(self._q[self._m].tolist())

    def set_velocity(self, v_tree: np.ndarray) -> None:
        """Take the tree speeds a chart reads beyond the motors' (a loop's free joints).

        A five-bar or a serial tree reads none: its motor speeds fix the tree's.
        """

    def configuration(self) -> np.ndarray:
        """The current tree configuration [rad], shape (nq,).

        Raises:
            RuntimeError: Before the first :meth:`close` or :meth:`set_configuration`
                (as the compiled engine does).
        """
        if not self._q.size:
            raise RuntimeError("no current configuration: call close() or set_configuration()")
        return self._q.copy()

    def null_space(self) -> np.ndarray:
        """S at the current configuration, shape (nv, n).

        Raises:
            SingularityError: If J_p is singular (type 2).
        """
        if self._s is None:
            closed = self._topology.closed
            if closed:
                if self._jc is None:
                    self._jc = self._closure_terms(self._q)[1]
                jp = self._jc[:, self._p]
                det = _det2(jp)
                if abs(det) < self._topology.det_tolerance:
                    raise type2_singularity(self._q[self._m], det)
                self._jp_inv = np.array([[jp[1, 1], -jp[0, 1]], [-jp[1, 0], jp[0, 0]]]) / det
            self._s = motor_speed_map(self._model.nv, self._m, self._p,
                                      self._jc if closed else None, self._jp_inv)
        return self._s

    def _tree_mass(self) -> np.ndarray:
        if self._mass is None:  # the binding returns the full symmetric matrix
            self._mass = pin.crba(self._model, self._data, self._q)
        return self._mass

    def mass_matrix(self) -> np.ndarray:
        """H = S^T M S [kg m^2], shape (n, n)."""
        if self._h is None:
            s = self.null_space()
            self._h = s.T @ self._tree_mass() @ s
        return self._h.copy()

    def _bias(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bias torques (n,) [N m], the tree velocity S v and S (nv, n)."""
        model, data = self._model, self._data
        s = self.null_space()
        v_tree = s @ v
        a_0 = np.zeros(model.nv)
        if self._topology.closed:
            fa, fb = self._frame_ids
            pin.forwardKinematics(model, data, self._q, v_tree, a_0)
            d = (pin.getFrameClassicalAcceleration(model, data, fa, _LWA).linear
                 - pin.getFrameClassicalAcceleration(model, data, fb, _LWA).linear)
            a_0[self._p] = -self._jp_inv @ d[:2]
        return s.T @ pin.rnea(model, data, self._q, v_tree, a_0), v_tree, s

    def bias_forces(self, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques [N m] at motor speeds v [rad/s]."""
        return self._bias(v)[0]

    def forward_dynamics(self, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Motor accelerations a = H^-1 (tau - bias) [rad/s^2]."""
        h = self.mass_matrix()
        if not _positive_definite(h):
            raise mass_matrix_error(self._q[self._m])
        return np.linalg.solve(h, tau - self.bias_forces(v))

    def inverse_dynamics(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Motor torques tau = H a + bias [N m]."""
        return self.mass_matrix() @ a + self.bias_forces(v)

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """The joints' friction S^T (b_f S v + c_f sign(S v)) [N m] at motor speeds v [rad/s]."""
        return friction_torque(self._model, self.null_space(), v)

    def motor_dynamics(self, v: np.ndarray) -> tuple:
        """(H, bias, J, J_dot) with J and J_dot of the endpoint (None for a serial tree)."""
        h = self.mass_matrix()
        bias, v_tree, s = self._bias(v)
        if not self._topology.closed:
            return h, bias, None, None
        model, data = self._model, self._data
        fa, fb = self._frame_ids
        pin.computeJointJacobiansTimeVariation(model, data, self._q, v_tree)
        ja = pin.getFrameJacobian(model, data, fa, _LWA)[:2]
        dja = pin.getFrameJacobianTimeVariation(model, data, fa, _LWA)[:2]
        djb = pin.getFrameJacobianTimeVariation(model, data, fb, _LWA)[:2]
        s_dot = np.zeros_like(s)
        s_dot[self._p] = -self._jp_inv @ ((dja - djb) @ s)
        return h, bias, ja @ s, dja @ s + ja @ s_dot

    def path_terms(self, guess: np.ndarray, q: np.ndarray, dq: np.ndarray,
                   ddq: np.ndarray) -> tuple:
        """The terms of tau = a s_ddot + b s_dot^2 + c along a path (see protocol.Backend)."""
        rows, n = q.shape
        nv = self._model.nv
        trees, s_all = np.empty((rows, nv)), np.empty((rows, nv, n))
        a, b, c = np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n))
        g = np.array(guess, dtype=float)
        still = np.zeros(n)
        for i in range(rows):
            g[self._m] = q[i]
            self.close(g)
            g = self._q.copy()
            h = self.mass_matrix()
            c[i] = self.bias_forces(still)
            a[i] = h @ dq[i]
            b[i] = h @ ddq[i] + self.bias_forces(dq[i]) - c[i]
            trees[i] = g
            s_all[i] = self.null_space()
        return trees, a, b, c, s_all

    def _null_space_at(self, q_full: np.ndarray) -> np.ndarray:
        """S at a tree configuration other than the current one (not cached), (nv, n)."""
        jc = self._closure_terms(q_full)[1] if self._topology.closed else None
        return motor_speed_map(self._model.nv, self._m, self._p, jc)

    # ----------------------------------------------------------------- stepping
    def _project(self, y: np.ndarray) -> bool:
        """Project a drifting state y = (q, v) back onto the loop in place.

        Newton steps on the passive angles from the current ones (so the state stays on
        its own branch of the loop), then the passive speeds that close the loop. Near a
        type 2 singularity (|det J_p| below ``topology.det_tolerance``), where the passive
        angles alone cannot close the loop, the step is the minimum-norm one over every
        joint, ``J_c^T (J_c J_c^T)^-1 r`` (J_c keeps its rank there), and so is the speed
        correction.
        """
        nv, m, p = self._model.nv, self._m, self._p
        s = self._settings
        det_tolerance = self._topology.det_tolerance
        q = y[:nv].copy()
        for _ in range(s.projection_max_iterations):
            residual, jc = self._closure_terms(q)
            jp = jc[:, p]
            det = _det2(jp)
            norm = float(np.linalg.norm(residual))
            if not math.isfinite(norm):
                return False
            if norm <= s.projection_tolerance:
                break
            if abs(det) >= det_tolerance:
                q[p] -= np.linalg.solve(jp, residual[:2])
            else:
                step = _min_norm_step(jc, residual[:2])
                if step is None:
                    return False
                q -= step
        else:
            return False
        y[:nv] = q
        if abs(det) >= det_tolerance:
            y[nv + p] = -np.linalg.solve(jp, jc[:, m] @ y[nv + m])
        else:
            step = _min_norm_step(jc, jc @ y[nv:])
            if step is None:
                return False
            y[nv:] -= step
        return True

    def hold(self, states: np.ndarray, tips: np.ndarray, start: int, n_steps: int,
             tau: np.ndarray, h: float, max_speed2: float, method: int = 0
             ) -> tuple[Status, int]:
        """Integrate ``n_steps`` steps from ``states[start]`` with tree torques ``tau`` held."""
        return self._integrate(states, tips, start, start + n_steps, np.asarray(tau, float),
                               None, None, None, 1, h, max_speed2, method)

    def run_law(self, states: np.ndarray, tips: np.ndarray, start: int, stop: int,
                offsets: np.ndarray, gain: np.ndarray, lim: np.ndarray, every: int,
                h: float, max_speed2: float, method: int = 0) -> tuple[Status, int]:
        """Integrate steps start..stop-1 under an affine law of the tree state.

        ``tau_i = clip(offsets[i] - gain y_i, -lim, lim)`` (tree torques [N m]) is sampled
        every ``every`` steps from ``start`` and held in between.
        """
        return self._integrate(states, tips, start, stop, np.zeros(self._model.nv), offsets,
                               gain, np.asarray(lim, float), every, h, max_speed2, method)

    def run_model_law(self, states: np.ndarray, tips: np.ndarray, commands: np.ndarray,
                      start: int, stop: int, run: LawRun) -> tuple[Status, int]:
        """Integrate steps start..stop-1 under a model-based law (a :class:`~.laws.LawRun`).

        Each tick's torques (:func:`~.laws.law_torque`) go to ``commands[i]``; the one applied,
        clipped and held to the next tick, is that of ``run.delay`` ticks before (zero until
        the first). A singular state: ``Status.CONTROLLER``; wrong shapes: the engine's errors.
        """
        nq, nv, m, law, lim = self._model.nq, self._model.nv, self._m, run.law, run.lim
        check_law_run(run, states, tips, commands, start, stop, nv, self._n, self._topology.closed)
        tau_tree, zero, steps = np.zeros(nv), np.zeros(self._n), (run.h, run.max_speed2, run.method)
        kp, kd, pd_off, ref = law.kp, law.kd, law.pd_offset, law.reference
        if law.code == LAWS["pd"] and run.delay == 0:  # affine in the state: one pass
            offsets, gain = _tree_pd_law(nv, m, pd_off, kp, kd)
            return self._integrate(states, tips, start, stop, tau_tree, offsets, gain, lim,
                                   run.every, *steps, commands)
        sent: list[np.ndarray] = []  # the commands so far (a delayed law applies older ones)
        for i in range(start, stop, run.every):
            q, v = states[i, m], states[i, nq + m]
            self.set_configuration(states[i, :nq])
            self.set_velocity(states[i, nq:])
            try:
                tau = law_torque(law.code, self, q, v, pd_off[i] - kp * q - kd * v,
                                 ref[i] if len(ref) else ref, law.jacobian_tolerance,
                                 law.friction)
            except SingularityError:
                self.key = None
                return Status.CONTROLLER, i + 1
            commands[i] = tau
            sent.append(tau)
            tau_tree[m] = sent[-1 - run.delay] if len(sent) > run.delay else zero
            np.minimum(np.maximum(tau_tree, -lim), lim, out=tau_tree)
            status, valid = self._integrate(states, tips, i, min(i + run.every, stop), tau_tree,
                                            None, None, None, 1, *steps)
            if status != Status.OK:
                return status, valid
        if stop == start:  # no step ran: the last sample's closure frames still placed
            return self.hold(states, tips, start, 0, tau_tree, *steps)
        return Status.OK, stop

    def _integrate(self, states, tips, start, stop, tau, offsets, gain, lim, every, h,
                   max_speed2, method, commands=None) -> tuple[Status, int]:
        """The hot loop (see the module docstring); returns (status, valid samples).

        ``commands``: each tick's motor torques of an affine law (``gain``), before clipping.
        A run that ends at the last row of ``states`` places its closure frames there too.
        """
        self.key = None
        self._forget()
        model, cdata, cms, cds, prox = self._model, self._cdata, self._cms, self._cds, self._prox
        nq = model.nq
        fd = pin.constraintDynamics
        closed = self._topology.closed
        if closed:  # live views of the closure frames, placed by every dynamics call
            tip_a, tip_b = cds[0].oMc1.translation, cds[0].oMc2.translation
        threshold2 = self._settings.projection_threshold ** 2
        (stages, y0, y1, y2, y3, q0, q1, q2, q3, v0, v1, v2, v3, a0, a1, a2, a3, k_rows,
         yk0, yk1, yk2, tmp) = self._buffers
        h6 = h / 6.0
        weights = np.array([h6, 2.0 * h6, 2.0 * h6, h6])
        c_half, c_full = np.array([1.0, 0.5 * h]), np.array([1.0, h])
        if lim is not None:
            lo, lim_hi = -lim, float(np.min(lim))
        damping, coulomb = self._damping, len(self._coulomb_idx) > 0
        friction = damping is not None or coulomb
        if friction:  # the stage torque: the step's torque minus viscous friction
            tau_step = np.zeros(model.nv)
            if damping is None:
                damping = np.zeros(model.nv)

            def ft(v):
                return tau_step - damping * v
        y0[:] = states[start]
        for i in range(start, stop):
            if gain is not None and (i - start) % every == 0:
                np.subtract(offsets[i], _dot(gain, y0), out=tau)
                if commands is not None:
                    commands[i] = tau[self._m]
                tl = tau.tolist()
                if not (-lim_hi <= min(tl) and max(tl) <= lim_hi):
                    np.minimum(np.maximum(tau, lo), lim, out=tau)
            if friction:
                tau_step[:] = tau
            _copy(a0, fd(model, cdata, q0, v0, ft(v0) if friction else tau, cms, cds, prox))
            if closed:
                err = tip_a - tip_b
                if err.dot(err) > threshold2:
                    if not self._project(y0):
                        return Status.PROJECTION, i
                    states[i] = y0
                    _copy(a0, fd(model, cdata, q0, v0, ft(v0) if friction else tau, cms, cds,
                                 prox))
                tips[i, :3] = tip_a
                tips[i, 3:] = tip_b
            if coulomb:  # held over the step, from the speeds one step ahead
                chart = self._chart
                tau_step[chart] -= _coulomb_torque(
                    model, self._data, self._null_space_at(q0), self._coulomb_idx,
                    self._coulomb, q0, v0[chart] + h * a0[chart], h)
                _copy(a0, fd(model, cdata, q0, v0, ft(v0), cms, cds, prox))
            if method:  # the Euler steps, rounded as the engine rounds them
                if method == 1:
                    np.multiply(h, stages[0, nq:], out=tmp)
                    np.add(y0, tmp, out=y0)
                else:
                    np.multiply(h, a0, out=tmp[nq:])
                    np.add(v0, tmp[nq:], out=v0)
                    np.multiply(h, v0, out=tmp[:nq])
                    np.add(q0, tmp[:nq], out=q0)
                states[i + 1] = y0
                vv = v0.dot(v0)
                if not vv < max_speed2:
                    return (Status.SPEED if math.isfinite(vv) else Status.NON_FINITE), i + 1
                continue
            _dot(c_half, yk0, out=y1)
            _copy(a1, fd(model, cdata, q1, v1, ft(v1) if friction else tau, cms, cds, prox))
            _dot(c_half, yk1, out=y2)
            _copy(a2, fd(model, cdata, q2, v2, ft(v2) if friction else tau, cms, cds, prox))
            _dot(c_full, yk2, out=y3)
            _copy(a3, fd(model, cdata, q3, v3, ft(v3) if friction else tau, cms, cds, prox))
            _dot(weights, k_rows, out=tmp)
            np.add(y0, tmp, out=y0)
            states[i + 1] = y0
            vv = v0.dot(v0)
            if not vv < max_speed2:  # also catches NaN
                return (Status.SPEED if math.isfinite(vv) else Status.NON_FINITE), i + 1
        if closed and stop == len(states) - 1:
            _place_closure_frames(model, cdata, self._frame_ids, states, tips, stop)
        return Status.OK, stop


def _min_norm_step(jc: np.ndarray, r: np.ndarray) -> np.ndarray | None:
    """``J_c^T (J_c J_c^T)^-1 r``: the smallest change of every joint that removes ``r``.

    None if ``J_c J_c^T`` is exactly singular (the closure Jacobian lost its rank).
    """
    a, b, c = float(jc[0] @ jc[0]), float(jc[0] @ jc[1]), float(jc[1] @ jc[1])
    det = a * c - b * b
    if not abs(det) >= _TINY:
        return None
    return jc.T @ (np.array([c * r[0] - b * r[1], a * r[1] - b * r[0]]) / det)


def _place_closure_frames(model: pin.Model, cdata: pin.Data, frame_ids: tuple[int, int],
                          states: np.ndarray, tips: np.ndarray, i: int) -> None:
    """``tips[i]``: the two closure frames' positions [m] at the state ``states[i]``."""
    pin.forwardKinematics(model, cdata, states[i, :model.nq])
    for k, frame in enumerate(frame_ids):
        tips[i, 3 * k:3 * k + 3] = pin.updateFramePlacement(model, cdata, frame).translation


def _tree_pd_law(nv: int, m: np.ndarray, pd_off: np.ndarray, kp: np.ndarray, kd: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """A motor PD law ``pd_off[i] - kp q - kd v`` as tree offsets (N, nv), gain (nv, 2 nv)."""
    offsets = np.zeros((len(pd_off), nv))
    offsets[:, m] = pd_off
    gain = np.zeros((nv, 2 * nv))
    gain[m, m], gain[m, nv + m] = kp, kd
    return offsets, gain


def motor_speed_map(nv: int, m: np.ndarray, p: np.ndarray, jc: np.ndarray | None,
                jp_inv: np.ndarray | None = None) -> np.ndarray:
    """S = [I; -J_p^-1 J_a] from the planar closure Jacobian jc (None: a tree, S = I).

    ``jp_inv``, the inverse of the passive block ``jc[:, p]`` when it is known, is used
    instead of solving with that block.
    """
    s = np.zeros((nv, len(m)))
    s[m, np.arange(len(m))] = 1.0
    if jc is not None:
        s[p] = (-jp_inv @ jc[:, m] if jp_inv is not None
                else -np.linalg.solve(jc[:, p], jc[:, m]))
    return s


def _coulomb_torque(model: pin.Model, data: pin.Data, s: np.ndarray, joints: np.ndarray,
                    friction: np.ndarray, q_full: np.ndarray, v_free: np.ndarray, h: float
                    ) -> np.ndarray:
    """Motor torques [N m] of the joints' Coulomb friction over the next step.

    ``H (v_free - v+) / h`` with ``v+`` the maximal-dissipation speeds of
    :func:`~.coulomb.coulomb_speeds` for the Coulomb torques ``friction`` of the tree
    joints ``joints``; H = S^T M S at ``q_full`` (motor coordinates) with S the map from
    motor to tree speeds there.
    """
    mass = s.T @ pin.crba(model, data, q_full) @ s
    v_plus = coulomb_speeds(mass, v_free, s[joints], friction, h)
    return mass @ (v_free - v_plus) / h


def _stage_buffers(nq: int) -> tuple:
    """The RK4 stage buffer and its views, made once per backend.

    Row ``j`` of ``stages`` is ``(q_j, v_j, a_j)`` of stage ``j``; ``(y0, k_j)`` is also
    viewed as one 2-row strided array so that ``y0 + c k_j`` is one dot product.
    """
    stages = np.empty((4, 3 * nq))
    ys = [stages[j, :2 * nq] for j in range(4)]
    qs = [stages[j, :nq] for j in range(4)]
    vs = [stages[j, nq:2 * nq] for j in range(4)]
    accs = [stages[j, 2 * nq:] for j in range(4)]
    item = stages.itemsize
    yks = [np.lib.stride_tricks.as_strided(stages[0], shape=(2, 2 * nq),
                                           strides=((j * 3 * nq + nq) * item, item))
           for j in range(3)]
    return (stages, *ys, *qs, *vs, *accs, stages[:, nq:], *yks, np.empty(2 * nq))
