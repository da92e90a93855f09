"""Friction and limits on the way out: the URDF for other readers, the MJCF of a robot.

Issue 26, item 6: motor friction used to be written to the sidecar only (another URDF
reader lost it), and ``write_mjcf`` took only a ``FiveBarGeometry``. References: yourdfpy,
a URDF reader other than Pinocchio, on the written URDF (against the motors' own fields),
and MuJoCo on the MJCF written from a loaded robot (its mass matrix and gravity in motor
coordinates ``S^T M S`` and ``S^T qfrc_bias`` against the robot's, its joints' armature,
damping and friction loss, its actuators' ranges).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import yourdfpy

import pinfivebar as pf
from pinfivebar import InvalidInputError
from pinfivebar.io.mjcf import load_mjcf, write_mjcf
from pinfivebar.robot.singularities import singularity_measures

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

LEFT = pf.MotorModel(rotor_inertia=1.2e-5, gear_ratio=20.0, viscous_friction=0.01,
                     coulomb_friction=0.02, torque_limit=4.0)
RIGHT = pf.MotorModel(rotor_inertia=3.0e-6, gear_ratio=33.0, viscous_friction=0.004,
                      coulomb_friction=0.003)
#: The vertical DexTAR (gravity in the plane) with geared motors.
VERTICAL = dataclasses.replace(pf.FiveBarGeometry.vertical(), motors=(LEFT, RIGHT))


# ----------------------------------------------------------------- URDF <dynamics>
def test_urdf_dynamics_carry_the_motor_friction(tmp_path):
    """yourdfpy reads each motor's viscous and Coulomb friction and its torque limit."""
    urdf = VERTICAL.write_urdf(tmp_path / "vertical.urdf")
    joints = yourdfpy.URDF.load(str(urdf), build_scene_graph=False, load_meshes=False).joint_map
    for name, motor in (("motor_left", LEFT), ("motor_right", RIGHT)):
        # yourdfpy keeps the attributes' text
        assert float(joints[name].dynamics.damping) == motor.viscous_friction
        assert float(joints[name].dynamics.friction) == motor.coulomb_friction
    assert joints["passive_left"].dynamics is None
    # the left motor's torque limit; the right one has none: the geometry's effort limit
    assert joints["motor_left"].limit.effort == 4.0
    assert joints["motor_right"].limit.effort == VERTICAL.motor_effort_limit == 10.0
    plain = pf.FiveBarGeometry.vertical().write_urdf(tmp_path / "plain.urdf")
    plain_joints = yourdfpy.URDF.load(str(plain), build_scene_graph=False,
                                      load_meshes=False).joint_map
    assert all(j.dynamics is None for j in plain_joints.values())


def test_pinocchio_reads_the_friction_without_the_sidecar(tmp_path):
    """The URDF alone (a serial tree: every joint a motor) has the friction too."""
    urdf = VERTICAL.write_urdf(tmp_path / "vertical.urdf")
    with_sidecar = pf.load_robot(urdf)
    assert with_sidecar.motors == (LEFT, RIGHT)
    urdf.with_suffix(".yaml").unlink()
    with pytest.warns(UserWarning, match="has no sidecar"):
        alone = pf.load_robot(urdf)
    assert not alone.is_closed
    for robot in (with_sidecar, alone):
        i = [int(robot.model.joints[robot.model.getJointId(n)].idx_v)
             for n in ("motor_left", "motor_right")]
        np.testing.assert_array_equal(np.asarray(robot.model.damping)[i], [0.01, 0.004])
        np.testing.assert_array_equal(np.asarray(robot.model.friction)[i], [0.02, 0.003])


# ----------------------------------------------------------------- MJCF of a robot
def _user_mjcf_robot(tmp_path):
    """A MuJoCo user's five-bar (its own names, a joint ref, MuJoCo's inertias)."""
    from test_mjcf_users import user_mjcf

    path = tmp_path / "user.xml"
    path.write_text(user_mjcf('ref="30"'), encoding="utf-8")
    return pf.load_robot(path)


def _changed_robot(tmp_path):
    """A loaded robot whose model was changed since: damping and armature of the elbows."""
    robot = pf.load_robot(VERTICAL.write_urdf(tmp_path / "vertical.urdf"))
    passive = robot.passive_v_idx
    robot.model.damping[passive] = [0.002, 0.001]
    robot.model.armature[passive] = [1e-4, 2e-4]
    robot.model.effortLimit[robot.motor_v_idx[1]] = 6.0
    return robot


ROBOTS = {
    "urdf with motors": lambda tmp: pf.load_robot(VERTICAL.write_urdf(tmp / "vertical.urdf")),
    "with payload": lambda tmp: pf.load_robot(
        VERTICAL.write_urdf(tmp / "vertical.urdf")).with_payload(0.3),
    "model changed": _changed_robot,
    "general": lambda tmp: pf.load_robot(dataclasses.replace(
        pf.FiveBarGeometry(0.1, pf.Link(0.15, 0.5, 0.07, 0.002), pf.Link(0.22, 0.3, 0.1, 0.003),
                           pf.Link(0.17, 0.6, 0.08, 0.002), pf.Link(0.2, 0.35, 0.09, 0.004),
                           gravity=(1.2, -9.7, 0.4), name="general"),
        motors=(RIGHT, LEFT)).write_urdf(tmp / "general.urdf")),
    "user mjcf": _user_mjcf_robot,
}


def configurations(robot, rng, n):
    """n well-conditioned motor configurations, from IK of random points."""
    out = []
    scale = robot.legs.length_scale
    while len(out) < n:
        x = rng.uniform(-scale, scale, 2)
        try:
            q = robot.inverse_kinematics(x)
        except (pf.WorkspaceError, pf.SingularityError):
            continue
        s = singularity_measures(robot, q)
        if s.type1 > 0.1 and abs(s.type2) > 0.1:
            out.append(q)
    return out


@pytest.mark.parametrize("case", list(ROBOTS))
def test_mjcf_of_a_robot_is_the_robot_in_mujoco(tmp_path, rng, case):
    mujoco = pytest.importorskip("mujoco")
    robot = ROBOTS[case](tmp_path)
    path = write_mjcf(robot, tmp_path / "written.xml")
    mj = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(mj)
    model = robot.model
    names = [model.names[j] for j in range(1, model.njoints)]
    qpos = np.array([mj.joint(n).qposadr[0] for n in names])  # the robot's order in MuJoCo's
    dof = np.array([mj.joint(n).dofadr[0] for n in names])
    np.testing.assert_array_equal(mj.opt.gravity, model.gravity.linear)
    np.testing.assert_array_equal(mj.dof_armature[dof], model.armature)
    np.testing.assert_array_equal(mj.dof_damping[dof], model.damping)
    np.testing.assert_array_equal(mj.dof_frictionloss[dof], model.friction)
    for motor, limit in zip(robot.motor_joints, robot.effort_limit, strict=True):
        np.testing.assert_array_equal(mj.actuator(motor).ctrlrange, [-limit, limit])
    for q in configurations(robot, rng, 4):
        q_tree, s = robot.full_configuration(q), robot.null_space(q)
        data.qpos[qpos] = q_tree
        data.qvel[:] = 0.0
        mujoco.mj_forward(mj, data)
        mass = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, data, mass)
        m_tree = mass[np.ix_(dof, dof)]
        scale = np.abs(m_tree).max()
        np.testing.assert_allclose(s.T @ m_tree @ s, robot.mass_matrix(q), rtol=0,
                                   atol=1e-12 * scale)
        gravity = data.qfrc_bias[dof]
        np.testing.assert_allclose(s.T @ gravity, robot.gravity_forces(q), rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(gravity).max()))
        site1, site2 = (mj.site(mj.eq_obj1id[0]), mj.site(mj.eq_obj2id[0]))
        np.testing.assert_allclose(data.site_xpos[site1.id], data.site_xpos[site2.id],
                                   atol=1e-12)  # closed where the robot is closed
    # the home keyframe is assembled
    mujoco.mj_resetDataKeyframe(mj, data, mj.key("home").id)
    mujoco.mj_forward(mj, data)
    np.testing.assert_allclose(data.site_xpos[mj.eq_obj1id[0]], data.site_xpos[mj.eq_obj2id[0]],
                               atol=1e-12)
    # read back by pinfivebar: the same robot, limits included
    again = load_mjcf(path)
    assert again.motor_joints == robot.motor_joints
    np.testing.assert_array_equal(again.effort_limit, robot.effort_limit)
    np.testing.assert_array_equal(again.velocity_limit, robot.velocity_limit)
    for name in ("damping", "friction", "armature"):
        np.testing.assert_array_equal(getattr(again.model, name), getattr(model, name))
    q = configurations(robot, rng, 1)[0]
    np.testing.assert_allclose(again.mass_matrix(q), robot.mass_matrix(q), rtol=0,
                               atol=1e-12 * np.abs(robot.mass_matrix(q)).max())


def test_mjcf_of_a_tree_or_a_non_robot_is_refused(tmp_path, rng):
    serial = pf.load_robot(VERTICAL.write_urdf(tmp_path / "vertical.urdf")).model
    tree = pf.Robot(serial, [serial.names[j] for j in range(1, serial.njoints)])
    path = tmp_path / "robot.xml"
    with pytest.raises(InvalidInputError, match=re.escape(
            "write_mjcf writes a five-bar; robot 'vertical_fivebar' is a serial tree")):
        write_mjcf(tree, path)
    with pytest.raises(InvalidInputError, match=re.escape(
            "write_mjcf takes a pinfivebar.FiveBarGeometry (e.g. FiveBarGeometry.tutorial()) "
            "or a loaded five-bar Robot (pinfivebar.load_robot(path)), got str")):
        write_mjcf("robot.urdf", path)
    assert not path.exists()
