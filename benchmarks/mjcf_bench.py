"""MuJoCo side of the benchmark: an MJCF of a five-bar, a PD loop on it and its rollout.

The MJCF is written here from a :class:`pinfivebar.FiveBarGeometry`, on purpose
independently of any MJCF writer inside the package, so that the comparison does not
depend on code under test. It mirrors the URDF writer (``pinfivebar.model.description``):

- one ``base`` body under ``<worldbody>`` (welded, no joint) carrying both legs;
- per leg a ``motor_<side>`` hinge about z at the motor axis, the proximal body, a
  ``passive_<side>`` hinge at the proximal tip, the distal body and a ``tip_<side>``
  site at the distal tip;
- ``<inertial pos="com 0 0" mass="m" diaginertia="1e-3 I, I, I"/>`` as in the URDF;
- the loop closed by ``<equality><connect site1="tip_left" site2="tip_right"/>`` with
  stiff settings ``solref="0.002 1"`` (time constant 0.002 s = 2 timesteps, the smallest
  MuJoCo accepts at dt = 1 ms) and ``solimp="0.9999 0.9999 0.001"``;
- ``integrator="RK4"``, ``timestep=0.001``, the geometry's gravity;
- one ``<motor>`` actuator per motor, clamped to the geometry's effort limit (the PD law
  then runs in Python, :meth:`MujocoFiveBar.run_pd`); or, with ``pd=(kp, kd)``, the PD
  inside the model, as a MuJoCo user writes it for ``mujoco.rollout``: one ``<general>``
  actuator per motor with ``gainprm="kp"``, ``biastype="affine"``,
  ``biasprm="0 -kp -kd"``, i.e. force = kp ctrl - kp q - kd qdot, and the control
  ctrl = q_d + (kd / kp) qdot_d, clamped to the effort limit by ``forcerange``
  (:meth:`MujocoFiveBar.pd_control`, :meth:`MujocoFiveBar.rollout`).

The two PD forms apply the same law but not at the same instants: MuJoCo's RK4 evaluates
the actuators at each of its four stages, so the in-model PD acts on the stage states
(a PD continuous within each step, the reference held), while the PD in Python is
sampled once per step and held (zero-order hold, as ``pinfivebar.simulate`` does). With
``integrator="Euler"`` (one evaluation per step) the two coincide to round-off, which
:func:`check_in_model_pd` uses to check the actuator parameters.

:meth:`MujocoFiveBar.check_against` compares MuJoCo's joint-space mass matrix and gravity
torques with Pinocchio's on the same tree configurations, so a wrong MJCF fails loudly
instead of producing a flattering benchmark.
"""

from __future__ import annotations

import copy

import mujoco
import mujoco.rollout
import numpy as np
import pinocchio as pin

from pinfivebar import FiveBarGeometry, Link
from pinfivebar.model.description import CLOSURE_FRAMES, MOTOR_JOINTS, PASSIVE_JOINTS

#: Stiff connect-constraint settings: (time constant [s], damping ratio).
SOLREF = (0.002, 1.0)
#: Impedance (d0, d_width, width [m]): 0.9999 everywhere = as rigid as MuJoCo allows.
SOLIMP = (0.9999, 0.9999, 0.001)


def _f(x: float) -> str:
    return repr(float(x))


def _inertial(link: Link) -> str:
    i = link.inertia
    return (f'<inertial pos="{_f(link.com_distance)} 0 0" mass="{_f(link.mass)}" '
            f'diaginertia="{_f(1e-3 * i)} {_f(i)} {_f(i)}"/>')


def mjcf_xml(geometry: FiveBarGeometry, timestep: float = 1e-3,
             integrator: str = "RK4", pd: tuple[float, float] | None = None) -> str:
    """MJCF text of a five-bar (tree plus a ``connect`` loop closure).

    Args:
        geometry: The five-bar.
        timestep: MuJoCo timestep [s].
        integrator: MuJoCo integrator name.
        pd: ``(kp [N m/rad], kd [N m s/rad])`` for PD actuators inside the model; None
            for torque (``<motor>``) actuators.
    """
    effort = _f(geometry.motor_effort_limit)
    legs = (("left", geometry.motor_positions[0], geometry.proximal_left, geometry.distal_left),
            ("right", geometry.motor_positions[1], geometry.proximal_right,
             geometry.distal_right))
    bodies = []
    for (side, (xm, ym), proximal, distal), motor, passive, tip in zip(
            legs, MOTOR_JOINTS, PASSIVE_JOINTS, CLOSURE_FRAMES, strict=True):
        bodies.append(f"""      <body name="proximal_{side}" pos="{_f(xm)} {_f(ym)} 0">
        <joint name="{motor}" type="hinge" axis="0 0 1"/>
        {_inertial(proximal)}
        <body name="distal_{side}" pos="{_f(proximal.length)} 0 0">
          <joint name="{passive}" type="hinge" axis="0 0 1"/>
          {_inertial(distal)}
          <site name="{tip}" pos="{_f(distal.length)} 0 0"/>
        </body>
      </body>""")
    gx, gy, gz = (_f(g) for g in geometry.gravity)
    if pd is None:
        actuators = "\n".join(f'    <motor joint="{m}" gear="1" ctrllimited="true" '
                              f'ctrlrange="-{effort} {effort}"/>' for m in MOTOR_JOINTS)
    else:
        kp, kd = (_f(x) for x in pd)
        actuators = "\n".join(
            f'    <general joint="{m}" gainprm="{kp}" biastype="affine" '
            f'biasprm="0 -{kp} -{kd}" forcelimited="true" '
            f'forcerange="-{effort} {effort}"/>' for m in MOTOR_JOINTS)
    return f"""<mujoco model="{geometry.name}_bench">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(timestep)}" integrator="{integrator}" gravity="{gx} {gy} {gz}"/>
  <worldbody>
    <body name="base">
{chr(10).join(bodies)}
    </body>
  </worldbody>
  <equality>
    <connect site1="{CLOSURE_FRAMES[0]}" site2="{CLOSURE_FRAMES[1]}"
             solref="{_f(SOLREF[0])} {_f(SOLREF[1])}"
             solimp="{_f(SOLIMP[0])} {_f(SOLIMP[1])} {_f(SOLIMP[2])}"/>
  </equality>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


class MujocoFiveBar:
    """A compiled MuJoCo five-bar and the index maps to Pinocchio's tree coordinates.

    Args:
        geometry: The five-bar.
        pin_model: Pinocchio model of the same tree (joint names as in the URDF).
        timestep: MuJoCo timestep [s].
        pd: ``(kp, kd)`` for the PD inside the model (see :func:`mjcf_xml`), or None.
        integrator: MuJoCo integrator name.
    """

    def __init__(self, geometry: FiveBarGeometry, pin_model: pin.Model,
                 timestep: float = 1e-3, pd: tuple[float, float] | None = None,
                 integrator: str = "RK4") -> None:
        self.pd = None if pd is None else (float(pd[0]), float(pd[1]))
        self.xml = mjcf_xml(geometry, timestep, integrator, self.pd)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        names = [self.model.joint(j).name for j in range(self.model.njnt)]
        # MuJoCo qpos index -> Pinocchio idx_q of the joint with the same name.
        self.pin_index = np.array(
            [pin_model.joints[pin_model.getJointId(n)].idx_q for n in names])
        self.motor_index = np.array([names.index(m) for m in MOTOR_JOINTS])
        self.site_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, s)
                         for s in CLOSURE_FRAMES]

    def to_mujoco(self, x_pin: np.ndarray) -> np.ndarray:
        """Reorder a Pinocchio tree vector (q or v) into MuJoCo's joint order."""
        return np.asarray(x_pin)[self.pin_index]

    def check_against(self, pin_model: pin.Model, rng: np.random.Generator,
                      samples: int = 5) -> tuple[float, float]:
        """Largest differences of mass matrix [kg m^2] and gravity torques [N m] vs Pinocchio.

        Evaluated at random (not necessarily closed) tree configurations: the tree
        dynamics must agree whether or not the loop is closed.
        """
        m, d = self.model, self.data
        pdata = pin_model.createData()
        dm = dg = 0.0
        full = np.zeros((m.nv, m.nv))
        for _ in range(samples):
            q_pin = rng.uniform(-np.pi, np.pi, pin_model.nq)
            d.qpos[:] = self.to_mujoco(q_pin)
            d.qvel[:] = 0.0
            mujoco.mj_forward(m, d)
            mujoco.mj_fullM(m, d, full)
            m_pin = pin.crba(pin_model, pdata, q_pin)
            m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
            g_pin = pin.computeGeneralizedGravity(pin_model, pdata, q_pin)
            idx = self.pin_index
            dm = max(dm, float(np.max(np.abs(full - m_pin[np.ix_(idx, idx)]))))
            dg = max(dg, float(np.max(np.abs(d.qfrc_bias - g_pin[idx]))))
        return dm, dg

    def run_pd(self, q0_pin: np.ndarray, v0_pin: np.ndarray, q_des: np.ndarray,
               v_des: np.ndarray, kp: float, kd: float) -> tuple[np.ndarray, np.ndarray]:
        """Sampled PD at every step: tau_i = kp (q_d,i - q_i) + kd (v_d,i - v_i).

        This is the timed region: the reference ``q_des`` / ``v_des`` [rad, rad/s]
        (shape (N, 2)) is precomputed by the caller, and the closure residual is
        evaluated afterwards by :meth:`closure_residuals` from the stored ``qpos``.

        Returns:
            qpos (N, nq) and qvel (N, nv) histories in MuJoCo joint order.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.to_mujoco(q0_pin)
        d.qvel[:] = self.to_mujoco(v0_pin)
        n = len(q_des)
        qpos_hist = np.empty((n, m.nq))
        qvel_hist = np.empty((n, m.nv))
        qpos_hist[0] = d.qpos
        qvel_hist[0] = d.qvel
        qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
        mot = self.motor_index
        step = mujoco.mj_step
        for i in range(n - 1):
            ctrl[:] = kp * (q_des[i] - qpos[mot]) + kd * (v_des[i] - qvel[mot])
            step(m, d)
            qpos_hist[i + 1] = qpos
            qvel_hist[i + 1] = qvel
        return qpos_hist, qvel_hist

    def initial_state(self, q0_pin: np.ndarray, v0_pin: np.ndarray) -> np.ndarray:
        """MuJoCo's full physics state (``mjSTATE_FULLPHYSICS``) at tree state (q0, v0)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.to_mujoco(q0_pin)
        d.qvel[:] = self.to_mujoco(v0_pin)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        return state

    def pd_control(self, q_des: np.ndarray, v_des: np.ndarray,
                   kp: float | None = None, kd: float | None = None) -> np.ndarray:
        """The in-model PD's control per step, ctrl_i = q_d,i + (kd / kp) v_d,i, shape (N-1, 2).

        The reference [rad, rad/s] is given at the N samples; step i starts at sample i.
        The gains default to the model's; only their ratio matters.
        """
        if self.pd is None:
            raise ValueError("this MJCF has torque actuators (pd=None): no in-model PD")
        kp = self.pd[0] if kp is None else kp
        kd = self.pd[1] if kd is None else kd
        return np.ascontiguousarray(q_des[:-1] + (kd / kp) * v_des[:-1])

    def rollout(self, state0: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """One rollout in C (``mujoco.rollout.rollout``); qpos history (N, nq), start included.

        The timed call is the rollout alone; the history is assembled afterwards
        (:meth:`qpos_history`).
        """
        state, _ = mujoco.rollout.rollout(self.model, self.data, state0, ctrl)
        return state

    def qpos_history(self, state0: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Joint angles (N, nq) of one rollout's output ``state`` (nstep, nstate), start first."""
        nq = self.model.nq
        return np.vstack([state0[1:1 + nq], state.reshape(-1, state.shape[-1])[:, 1:1 + nq]])

    def batch_models(self, gains: list[float], k: float) -> list[mujoco.MjModel]:
        """One copy of the model per gain K, its PD set to kp = K, kd = k K.

        With a common ratio k = kd / kp every copy takes the same control sequence.
        """
        if self.pd is None:
            raise ValueError("this MJCF has torque actuators (pd=None): no in-model PD")
        models = []
        for gain in gains:
            m = copy.copy(self.model)
            m.actuator_gainprm[:, 0] = gain
            m.actuator_biasprm[:, 1] = -gain
            m.actuator_biasprm[:, 2] = -k * gain
            models.append(m)
        return models

    def step_control(self, state0: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """The same as :meth:`rollout` with ``mj_step`` from Python; qpos history (N, nq)."""
        m, d = self.model, self.data
        mujoco.mj_setState(m, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        out = np.empty((len(ctrl) + 1, m.nq))
        out[0] = d.qpos
        for i, c in enumerate(ctrl):
            d.ctrl[:] = c
            mujoco.mj_step(m, d)
            out[i + 1] = d.qpos
        return out

    def closure_residuals(self, qpos_hist: np.ndarray) -> np.ndarray:
        """Distance between the two tip sites (``data.site_xpos``) at each stored qpos [m]."""
        m, d = self.model, self.data
        a, b = self.site_ids
        out = np.empty(len(qpos_hist))
        for i, qpos in enumerate(qpos_hist):
            d.qpos[:] = qpos
            mujoco.mj_kinematics(m, d)
            out[i] = np.linalg.norm(d.site_xpos[a] - d.site_xpos[b])
        return out


def check_in_model_pd(geometry: FiveBarGeometry, pin_model: pin.Model, q0_pin: np.ndarray,
                      v0_pin: np.ndarray, q_des: np.ndarray, v_des: np.ndarray, kp: float,
                      kd: float, timestep: float = 1e-3) -> dict[str, float]:
    """Compare the in-model PD's rollout with the PD in Python, before any timing.

    Returns the largest differences of the MuJoCo joint angles [rad] over the run:

    - ``"euler"``: rollout of the in-model PD vs the Python-PD ``mj_step`` loop, both with
      ``integrator="Euler"`` (one actuator evaluation per step: the same law at the same
      instants, so this checks gains, signs, the control and its indexing);
    - ``"rollout_vs_step"``: RK4 rollout vs ``mj_step`` from Python on the same in-model PD
      model (``rollout`` is the same stepping, run in C);
    - ``"rk4"``: RK4 rollout of the in-model PD vs the RK4 Python-PD loop (the law
      evaluated at every RK4 stage vs sampled once per step and held: not round-off).
    """
    out = {}
    for integrator in ("Euler", "RK4"):
        torque = MujocoFiveBar(geometry, pin_model, timestep, integrator=integrator)
        inner = MujocoFiveBar(geometry, pin_model, timestep, (kp, kd), integrator)
        python_pd, _ = torque.run_pd(q0_pin, v0_pin, q_des, v_des, kp, kd)
        state0 = inner.initial_state(q0_pin, v0_pin)
        ctrl = inner.pd_control(q_des, v_des)
        rolled = inner.qpos_history(state0, inner.rollout(state0, ctrl))
        out["euler" if integrator == "Euler" else "rk4"] = float(
            np.max(np.abs(rolled - python_pd)))
        if integrator == "RK4":
            out["rollout_vs_step"] = float(
                np.max(np.abs(rolled - inner.step_control(state0, ctrl))))
    return out
