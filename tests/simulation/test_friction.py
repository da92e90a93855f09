"""Motors in the simulation: reflected inertia, viscous and Coulomb friction.

References, none from pinfivebar's own output:

- power balances: the kinetic energy from the tutorial's alpha/beta/gamma mass matrix
  plus the reflected inertias falls by the integral of the friction's power,
  ``sum_j b_j v_j^2`` (viscous) or ``sum_j c_j |v_j|`` (Coulomb);
- sticking: a vertical five-bar held by Coulomb friction larger than its gravity torques
  does not move at all, and slides when the friction is smaller;
- MuJoCo on the MJCF of the same robot (``armature``, ``damping``, ``frictionloss``);
- the two backends against each other.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import simpson

import pinfivebar as pf
from pinfivebar.control.controllers import CONTROLLERS

REACH = pf.minimum_jerk([0.273, 0.273], [0.073, 0.173], duration=2.0)
MOTOR = pf.MotorModel(rotor_inertia=1.0e-5, gear_ratio=30.0, viscous_friction=0.02)


class ZeroTorque(pf.Controller):
    """No torque at all (the motors are free; their friction still acts)."""

    name = "zero"
    uses_model = False

    def torque(self, t, q, v):  # noqa: D102
        return np.zeros(2)


def free_run(robot, v0, duration=1.0, q0=None):
    q0 = robot.inverse_kinematics([0.2, 0.2]) if q0 is None else q0
    x0 = robot.endpoint(q0)  # (the reference is not followed: it only needs to be valid)
    reach = pf.minimum_jerk(x0, x0 + 0.01, duration=duration)
    return pf.simulate(robot, ZeroTorque(reach, 0.0, 0.0), duration=duration, q0=q0,
                       v0=np.asarray(v0, float))


def kinetic_energy(tutorial_model, q, v, armature):
    h = tutorial_model.mass_matrix(q) + np.diag(armature)
    return 0.5 * v @ h @ v


def test_viscous_friction_dissipates_its_power(tutorial_robot, tutorial_model):
    motors = [MOTOR, dataclasses.replace(MOTOR, viscous_friction=0.035)]
    robot = tutorial_robot.with_motors(motors)
    result = free_run(robot, [0.5, 0.2])
    assert result.status == "ok", result.reason
    armature = [m.reflected_inertia for m in motors]
    energy = np.array([kinetic_energy(tutorial_model, q, v, armature)
                       for q, v in zip(result.q, result.v, strict=True)])
    power = result.v ** 2 @ np.array([m.viscous_friction for m in motors])
    dissipated = np.array([simpson(power[: i + 1], x=result.t[: i + 1]) for i in (500, 1000)])
    np.testing.assert_allclose(energy[0] - energy[[500, 1000]], dissipated, rtol=1e-7)
    assert energy[-1] < 0.7 * energy[0]  # the friction did take a good part of it


def test_coulomb_friction_stops_the_robot_and_holds_it(tutorial_robot, tutorial_model):
    motor = pf.MotorModel(coulomb_friction=0.05)
    robot = tutorial_robot.with_motors(motor)
    result = free_run(robot, [0.3, 0.15], duration=1.0)
    assert result.status == "ok", result.reason
    energy = np.array([kinetic_energy(tutorial_model, q, v, [0.0, 0.0])
                       for q, v in zip(result.q, result.v, strict=True)])
    # At rest it stays at rest: no creep, no chattering (speeds at round-off of zero).
    moving = np.flatnonzero(np.abs(result.v).max(axis=1) > 1e-30)
    stop = moving[-1] + 1
    assert 50 < stop < len(result.t) - 100, "the robot must stop within the run"
    np.testing.assert_allclose(result.q[stop:], np.tile(result.q[stop], (len(result.t) - stop, 1)),
                               rtol=0, atol=1e-15)
    # While sliding, the energy falls by the integral of sum_j c |v_j| (the friction torque
    # is held over each step: first order in time where a joint stops).
    power = 0.05 * np.abs(result.v).sum(axis=1)
    dissipated = simpson(power[:stop + 1], x=result.t[:stop + 1])
    assert energy[0] - energy[stop] == pytest.approx(dissipated, rel=1e-2)
    assert energy[stop] < 1e-50


@pytest.fixture(scope="module")
def vertical_robot(backend, tmp_path_factory):
    path = pf.FiveBarGeometry.vertical().write_urdf(tmp_path_factory.mktemp("v") / "v.urdf")
    robot = pf.load_robot(path)
    assert robot.backend == backend
    return robot


def test_coulomb_friction_holds_a_vertical_robot_against_gravity(vertical_robot):
    q0 = vertical_robot.inverse_kinematics([0.0, 0.25])
    gravity = np.abs(vertical_robot.gravity_forces(q0))
    assert gravity.min() > 1e-3
    held = vertical_robot.with_motors(
        [pf.MotorModel(coulomb_friction=1.05 * g) for g in gravity])
    result = free_run(held, [0.0, 0.0], duration=0.5, q0=q0)
    assert result.status == "ok", result.reason
    assert np.abs(result.v).max() <= 1e-14  # round-off of zero, not accumulating
    np.testing.assert_allclose(result.q, np.tile(q0, (len(result.t), 1)), rtol=0, atol=1e-15)
    slipping = vertical_robot.with_motors(
        [pf.MotorModel(coulomb_friction=0.9 * g) for g in gravity])
    result = free_run(slipping, [0.0, 0.0], duration=0.5, q0=q0)
    assert np.abs(result.q[-1] - q0).max() > 1e-3


@pytest.mark.parametrize("controller", ["feedback", "feedforward", "computed-torque"])
def test_backends_agree_with_friction(tmp_path, controller):
    motors = (pf.MotorModel(2e-5, 25.0, 0.01, 0.015), pf.MotorModel(1e-5, 30.0, 0.02, 0.01))
    geometry = dataclasses.replace(pf.FiveBarGeometry.tutorial(), motors=motors)
    urdf = geometry.write_urdf(tmp_path / "f.urdf")
    text = urdf.read_text().replace(
        '<joint name="passive_right" type="revolute">',
        '<joint name="passive_right" type="revolute"><dynamics damping="0.002" friction="0.003"/>')
    urdf.write_text(text)
    assert 'friction="0.003"' in text
    cls = CONTROLLERS[controller]
    runs = []
    for backend in ("python", "compiled"):
        robot = pf.load_robot(urdf, backend=backend)
        ctl = (cls(REACH, 400.0, 40.0) if controller == "computed-torque"
               else cls.from_tutorial_gains(REACH, K=0.05, k=100))
        runs.append(pf.simulate(robot, ctl, duration=2.5))
    assert all(r.status == "ok" for r in runs), [r.reason for r in runs]
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=0, atol=1e-10)
    assert runs[0].closure_residual.max() < 1e-12


# ------------------------------------------------------------------------- MuJoCo
def _mujoco_pd(tmp_path, geometry, result, kp, kd, friction_solref=None):
    """The same PD reach on MuJoCo (RK4, dt = 1 ms, a stiff connect), motor angles."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(pf.write_mjcf(geometry, tmp_path / "m.xml")))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = result.dt
    model.eq_solref[:] = [0.002, 1.0]
    model.eq_solimp[:, :3] = [0.9999, 0.9999, 0.001]
    if friction_solref is not None:
        model.dof_solref[:] = friction_solref
        model.dof_solimp[:, :3] = [0.9999, 0.9999, 0.001]
    data = mujoco.MjData(model)
    names = [model.joint(j).name for j in range(model.njnt)]
    robot = pf.load_robot(pf.write_mjcf(geometry, tmp_path / "m2.xml"))
    to_mj = np.array([robot.model.joints[robot.model.getJointId(n)].idx_q for n in names])
    motors = [names.index(m) for m in ("motor_left", "motor_right")]
    data.qpos[:] = result.q_full[0][to_mj]
    data.qvel[:] = 0.0
    q = np.empty_like(result.q)
    for i in range(len(result.t)):
        q[i] = data.qpos[motors]
        if i + 1 < len(result.t):
            data.ctrl[:] = (kp * (result.q_desired[i] - data.qpos[motors])
                            + kd * (result.v_desired[i] - data.qvel[motors]))
            mujoco.mj_step(model, data)
    return q


def test_armature_and_viscous_friction_match_mujoco(tmp_path, backend):
    motors = (pf.MotorModel(2e-5, 25.0, 0.01), pf.MotorModel(1e-5, 30.0, 0.02))
    geometry = dataclasses.replace(pf.FiveBarGeometry.tutorial(), motors=motors)
    robot = pf.load_robot(geometry.write_urdf(tmp_path / "a.urdf"))
    assert robot.backend == backend
    ctl = pf.PDController.from_tutorial_gains(REACH, K=0.05, k=100)
    result = pf.simulate(robot, ctl, duration=2.0)
    q_mj = _mujoco_pd(tmp_path, geometry, result, 0.05, 5.0)
    ideal = pf.simulate(pf.load_robot(), pf.PDController.from_tutorial_gains(REACH, K=0.05, k=100),
                        duration=2.0)
    assert np.abs(result.q - ideal.q).max() > 1e-3  # the motors matter
    assert np.abs(result.q - q_mj).max() <= 1e-6


def test_coulomb_friction_matches_mujoco_frictionloss(tmp_path, backend):
    """Within MuJoCo's soft friction constraint (time constant 2 ms, impedance 0.9999).

    Measured: 1.9e-6 rad over the reach, for a friction effect of ~1e-2 rad.
    """
    motors = (pf.MotorModel(2e-5, 25.0, 0.0, 0.01), pf.MotorModel(1e-5, 30.0, 0.0, 0.02))
    geometry = dataclasses.replace(pf.FiveBarGeometry.tutorial(), motors=motors)
    robot = pf.load_robot(geometry.write_urdf(tmp_path / "c.urdf"))
    ctl = pf.PDController.from_tutorial_gains(REACH, K=0.05, k=100)
    result = pf.simulate(robot, ctl, duration=2.0)
    q_mj = _mujoco_pd(tmp_path, geometry, result, 0.05, 5.0, friction_solref=[0.002, 1.0])
    no_coulomb = dataclasses.replace(
        geometry, motors=tuple(dataclasses.replace(m, coulomb_friction=0.0) for m in motors))
    smooth = pf.simulate(pf.load_robot(no_coulomb.write_urdf(tmp_path / "s.urdf")),
                         pf.PDController.from_tutorial_gains(REACH, K=0.05, k=100), duration=2.0)
    effect = np.abs(result.q - smooth.q).max()
    difference = np.abs(result.q - q_mj).max()
    assert effect > 5e-3
    assert difference <= 1e-5, (difference, effect)


def test_backends_agree_with_friction_on_every_joint(tmp_path):
    """Coulomb friction on all four joints: both backends agree and the robot stays at rest.

    k = 4 rows > n = 2 motors: the robot slides, stops with dependent stuck rows and stays
    at rest exactly; the two backends agree to round-off.
    """
    motors = (pf.MotorModel(coulomb_friction=0.02), pf.MotorModel(coulomb_friction=0.03))
    geometry = dataclasses.replace(pf.FiveBarGeometry.tutorial(), motors=motors)
    urdf = geometry.write_urdf(tmp_path / "k4.urdf")
    text = urdf.read_text()
    for joint, friction in (("passive_left", 0.01), ("passive_right", 0.015)):
        tag = f'<joint name="{joint}" type="revolute">'
        assert tag in text
        text = text.replace(tag, f'{tag}<dynamics friction="{friction}"/>')
    urdf.write_text(text)
    runs = []
    for backend in ("python", "compiled"):
        robot = pf.load_robot(urdf, backend=backend)
        assert np.count_nonzero(np.array(robot.model.friction)) == 4
        runs.append(free_run(robot, [0.4, -0.25], duration=1.0))
    assert all(r.status == "ok" for r in runs), [r.reason for r in runs]
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(runs[0].v, runs[1].v, rtol=0, atol=1e-8)
    for result in runs:
        moving = np.flatnonzero(np.abs(result.v).max(axis=1) > 1e-30)  # round-off of zero
        stop = moving[-1] + 1
        assert 50 < stop < len(result.t) - 100, "the robot must stop within the run"
        np.testing.assert_allclose(result.q[stop:], np.tile(result.q[stop],
                                                            (len(result.t) - stop, 1)),
                                   rtol=0, atol=1e-15)


def _cad_robots():
    """The general-loop tests' CAD-style robots (tests/general/cad_robots.py)."""
    import importlib.util
    import sys
    from pathlib import Path

    if "cad_robots" not in sys.modules:
        path = Path(__file__).resolve().parents[1] / "general" / "cad_robots.py"
        spec = importlib.util.spec_from_file_location("cad_robots", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules["cad_robots"] = module
        spec.loader.exec_module(module)
    return sys.modules["cad_robots"]


def test_coulomb_friction_on_every_joint_of_a_general_loop(tmp_path):
    """A general loop (five joints, k = 5 > n = 2) slides, stops and stays stopped.

    No gravity, no torque: the kinetic energy (Pinocchio's, from the tree speeds S v)
    falls by the integral of the friction's power ``sum_j c_j |v_j|`` over the tree joints
    until the loop stops, then stays at zero.
    """
    import pinocchio as pin

    cad = _cad_robots()
    urdf = cad.write(cad.twist_robot(gravity=(0.0, 0.0, 0.0)), tmp_path / "twist")
    friction = {"motor_left": 0.04, "elbow_left": 0.02, "twist_left": 0.03,
                "motor_right": 0.05, "elbow_right": 0.03}
    text = urdf.read_text()
    for joint, c in friction.items():
        tag = f'<joint name="{joint}" type="revolute">'
        assert tag in text
        text = text.replace(tag, f'{tag}<dynamics friction="{c}"/>')
    urdf.write_text(text)
    robot = pf.load_robot(urdf, backend="python")
    model = robot.model
    assert np.count_nonzero(np.array(model.friction)) == 5
    hold = pf.minimum_jerk(np.zeros(2), np.zeros(2), 1.5, space="joint")
    result = pf.simulate(robot, pf.PDController(hold, kp=0.0, kd=0.0), dt=1e-3,
                         v0=np.array([0.6, -0.3]), max_error=10.0)
    assert result.status == "ok", result.reason
    assert result.closure_residual.max() <= 1e-9
    data = model.createData()
    v_tree = []
    for q_full, q, v in zip(result.q_full, result.q, result.v, strict=True):
        robot.state.q_tree = q_full
        v_tree.append(robot.null_space(q) @ v)
    v_tree = np.array(v_tree)
    energy = np.array([pin.computeKineticEnergy(model, data, q, v)
                       for q, v in zip(result.q_full, v_tree, strict=True)])
    moving = np.flatnonzero(np.abs(result.v).max(axis=1) > 1e-30)  # round-off of zero
    stop = moving[-1] + 1
    assert 50 < stop < len(result.t) - 100, "the loop must stop within the run"
    np.testing.assert_allclose(result.q[stop:], np.tile(result.q[stop],
                                                        (len(result.t) - stop, 1)),
                               rtol=0, atol=1e-15)
    power = np.abs(v_tree) @ np.array(model.friction)
    dissipated = simpson(power[:stop + 1], x=result.t[:stop + 1])
    assert energy[0] - energy[stop] == pytest.approx(dissipated, rel=1e-2)
    assert energy[stop] < 1e-40
