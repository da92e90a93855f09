"""MJCF files written the way MuJoCo users write them, against MuJoCo on the same file.

Issue 26, item 1: such a file used to fail in four ways (a second root body dropped by
Pinocchio's MJCF parser, the inertias of collision-free geoms never computed, no speed
limit making ``simulate`` blame an argument never passed, the actuators' gear and ranges
ignored). The reference here is MuJoCo itself: for the same file, its mass matrix
(``mj_fullM``), bias forces (``qfrc_bias``), the connect equality's Jacobian (the
equality rows of ``efc_J``) and the site positions, projected onto the loop's motions
through the null space ``S`` of the robot (``H = S^T M S``, gravity ``S^T g``, bias
``S^T (qfrc_bias + M S_dot v)``). Torque limits are compared with what the file says,
worked by hand (gear x range).
"""

from __future__ import annotations

import json
import math
import re
import sys

import numpy as np
import pytest

import pinfivebar
from pinfivebar import InvalidInputError, PDController, PinFiveBarError, RobotFileError
from pinfivebar.apps.cli import main
from pinfivebar.io.mjcf import load_mjcf
from pinfivebar.robot.singularities import singularity_measures
from pinfivebar.simulation.loop import DEFAULT_MAX_SPEED, default_max_speed

mujoco = pytest.importorskip("mujoco")

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

#: A five-bar as a MuJoCo user writes it: one root body per chain, angles in degrees
#: (MuJoCo's default), classes, masses and densities on collision-free geoms (the
#: inertias are MuJoCo's, from the geoms), no speed limit, gear x ctrlrange actuators.
USER_MJCF = """<mujoco model="user_fivebar">
  <option gravity="0 -9.81 0" timestep="0.001"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.02" armature="0.001" frictionloss="0.005"/>
    <geom type="capsule" size="0.01" contype="0" conaffinity="0" rgba="0.2 0.4 0.8 1"/>
    <default class="passive">
      <joint damping="0.001" armature="0" frictionloss="0"/>
    </default>
  </default>
  <worldbody>
    <body name="L1" pos="-0.05 0 0">
      <joint name="qL" range="-170 170"/>
      <geom name="hub_left" type="cylinder" size="0.03 0.01" mass="0.1"/>
      <geom fromto="0 0 0 0.2 0 0" mass="0.3"/>
      <body name="L2" pos="0.2 0 0" euler="0 0 90">
        <joint name="pL" class="passive"/>
        <geom fromto="0 0 0 0.25 0 0" density="2700"/>
        <site name="tipL" pos="0.25 0 0"/>
      </body>
    </body>
    <body name="R1" pos="0.05 0 0" euler="0 0 180">
      <joint name="qR" range="-170 170"/>
      <geom fromto="0 0 0 0.18 0 0" mass="0.25"/>
      <body name="R2" pos="0.18 0 0">
        <joint name="pR" class="passive" REF/>
        <geom type="box" size="0.13 0.01 0.005" pos="0.13 0.002 0" euler="0 0 10" mass="0.2"/>
        <site name="tipR" pos="0.26 0 0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect site1="tipL" site2="tipR"/>
  </equality>
  <actuator>
    <motor joint="qL" gear="10" ctrlrange="-0.5 0.5"/>
    <motor joint="qR" gear="10" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
"""


def user_mjcf(ref: str = "") -> str:
    """The user's file; ``ref`` the attributes of the right passive joint (e.g. a ref)."""
    return USER_MJCF.replace(" REF", f" {ref}" if ref else "")


#: Variants of the user's file: as written; a reference angle on a passive joint; both
#: chains under one jointless, turned base body; gravity disabled by a flag; the connect
#: written as body1/body2/anchor (its second point placed by MuJoCo at qpos0).
VARIANTS = {
    "two root bodies": user_mjcf(),
    "joint ref": user_mjcf('ref="30"'),
    "base body": user_mjcf().replace("<worldbody>", '<worldbody>\n<body name="base" '
                                     'pos="0.01 0.02 0" euler="0 0 15">').replace(
        "</worldbody>", "</body>\n</worldbody>"),
    "gravity disabled": user_mjcf().replace(
        'timestep="0.001"/>', 'timestep="0.001"><flag gravity="disable"/></option>'),
    "body anchor": user_mjcf().replace('<connect site1="tipL" site2="tipR"/>',
                                       '<connect body1="L2" body2="R2" anchor="0.25 0 0"/>'),
}


def write(tmp_path, text: str, name: str = "user.xml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def configurations(robot, rng, n):
    """n well-conditioned motor configurations, from IK of random points."""
    out = []
    scale = robot.legs.length_scale
    while len(out) < n:
        x = rng.uniform(-scale, scale, 2)
        try:
            q = robot.inverse_kinematics(x)
        except (pinfivebar.WorkspaceError, pinfivebar.SingularityError):
            continue
        s = singularity_measures(robot, q)
        if s.type1 > 0.1 and abs(s.type2) > 0.1:
            out.append(q)
    return out


class MujocoTerms:
    """MuJoCo's dynamics of the same file at a tree state (qpos, qvel)."""

    def __init__(self, path):
        self.model = mujoco.MjModel.from_xml_path(str(path))
        self.model.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
        self.data = mujoco.MjData(self.model)

    def at(self, q_tree, v_tree):
        m, d = self.model, self.data
        d.qpos[:], d.qvel[:] = q_tree, v_tree
        mujoco.mj_forward(m, d)
        mass = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, mass)
        jac = d.efc_J[:d.nefc * m.nv].reshape(d.nefc, m.nv)
        equality = jac[d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
        return mass, d.qfrc_bias.copy(), equality


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_user_file_has_mujocos_dynamics(tmp_path, rng, variant):
    """H, gravity and bias in motor coordinates, the closure and its Jacobian: MuJoCo's."""
    path = write(tmp_path, VARIANTS[variant])
    robot = pinfivebar.load_robot(path)
    assert robot.is_closed and robot.legs is not None  # the planar five-bar, both chains
    assert robot.motor_joints == ("qL", "qR")
    mj = MujocoTerms(path)
    assert [robot.model.names[j] for j in range(1, robot.model.njoints)] == [
        mj.model.joint(j).name for j in range(mj.model.njnt)]  # q_tree is MuJoCo's qpos
    gravity = [0.0, 0.0, 0.0] if variant == "gravity disabled" else [0.0, -9.81, 0.0]
    np.testing.assert_array_equal(robot.model.gravity.linear, gravity)
    for q in configurations(robot, rng, 4):
        v = rng.normal(size=2)
        q_tree, s = robot.full_configuration(q), robot.null_space(q)
        mass, bias, equality = mj.at(q_tree, s @ v)
        # the loop is closed in MuJoCo too: its connect residual is zero
        np.testing.assert_allclose(mj.data.efc_pos[:3], 0.0, atol=1e-12)
        scale = np.abs(mass).max()
        np.testing.assert_allclose(robot.mass_matrix(q), s.T @ mass @ s, rtol=0,
                                   atol=1e-12 * scale)
        _, gravity_tree, _ = mj.at(q_tree, np.zeros(4))
        np.testing.assert_allclose(robot.gravity_forces(q), s.T @ gravity_tree, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(gravity_tree).max()))
        # S_dot v by a central difference along the motion
        eps = 1e-6
        s_dot = (robot.null_space(q + eps * v) - robot.null_space(q - eps * v)) / (2 * eps)
        np.testing.assert_allclose(robot.bias_forces(q, v), s.T @ (bias + mass @ s_dot @ v),
                                   rtol=0, atol=1e-7 * max(1.0, np.abs(bias).max()))
        # the connect's rows: MuJoCo's x and y rows are the robot's closure Jacobian
        np.testing.assert_allclose(robot.closure_jacobian(q_tree), equality[:2], rtol=0,
                                   atol=1e-12)
        np.testing.assert_allclose(equality[2], 0.0, atol=1e-12)  # planar


def test_two_root_bodies_keep_both_chains(tmp_path):
    """Pinocchio's MJCF parser kept only the first root body ("Model does not have any
    body named R2", or a crash with the site form); both chains are in the model now."""
    robot = pinfivebar.load_robot(write(tmp_path, user_mjcf()))
    model = robot.model
    assert [model.names[j] for j in range(model.njoints)] == ["universe", "qL", "pL", "qR",
                                                              "pR"]
    assert robot.closure_frames == ("tipL", "tipR")
    assert model.parents[model.getJointId("qR")] == 0


def test_inertias_are_computed_from_the_geoms(tmp_path):
    """Masses and densities on collision-free geoms: MuJoCo's masses, worked by hand.

    L1: a 0.1 kg hub and a 0.3 kg bar; L2: an aluminium capsule, 2700 kg/m^3 times its
    volume (a cylinder of radius 0.01 m and length 0.25 m, and a sphere of radius 0.01 m).
    """
    robot = pinfivebar.load_robot(write(tmp_path, user_mjcf()))
    model = robot.model
    masses = {model.names[j]: model.inertias[j].mass for j in range(1, model.njoints)}
    capsule = 2700.0 * (math.pi * 0.01**2 * 0.25 + 4.0 / 3.0 * math.pi * 0.01**3)
    assert masses == pytest.approx({"qL": 0.4, "pL": capsule, "qR": 0.25, "pR": 0.2},
                                   rel=1e-12)
    # the bar's centre of mass (0.1 m out) with the hub's (at the axis): 0.3 * 0.1 / 0.4
    np.testing.assert_allclose(model.inertias[model.getJointId("qL")].lever,
                               [0.075, 0.0, 0.0], atol=1e-15)


def test_joint_damping_armature_friction_and_limits(tmp_path):
    """The classes' damping, armature and friction loss; the range in degrees."""
    robot = pinfivebar.load_robot(write(tmp_path, user_mjcf()))
    model = robot.model
    np.testing.assert_array_equal(model.damping, [0.02, 0.001, 0.02, 0.001])
    np.testing.assert_array_equal(model.armature, [0.001, 0.0, 0.001, 0.0])
    np.testing.assert_array_equal(model.friction, [0.005, 0.0, 0.005, 0.0])
    np.testing.assert_allclose(model.upperPositionLimit[[0, 2]], math.radians(170),
                               rtol=1e-15)
    np.testing.assert_allclose(model.lowerPositionLimit[[0, 2]], -math.radians(170),
                               rtol=1e-15)


ACTUATORS = {  # (the <actuator> section, the torque limits of qL and qR) [N m]
    "gear x ctrlrange": ('<motor joint="qL" gear="10" ctrlrange="-0.5 0.5"/>'
                         '<motor joint="qR" gear="10" ctrlrange="-0.5 0.5"/>', (5.0, 5.0)),
    "negative gear": ('<motor joint="qL" gear="-10" ctrlrange="-0.5 0.5"/>'
                      '<motor joint="qR" gear="4" ctrlrange="-0.5 0.5"/>', (5.0, 2.0)),
    "forcerange": ('<motor joint="qL" gear="10" ctrlrange="-0.5 0.5" forcerange="-0.3 0.3"/>'
                   '<motor joint="qR" gear="10" forcerange="-0.2 0.2"/>', (3.0, 2.0)),
    "general gain": ('<general joint="qL" gear="3" gainprm="2" ctrlrange="-1 1"/>'
                     '<motor joint="qR" gear="1" ctrlrange="-1 1"/>', (6.0, 1.0)),
    "servo": ('<position joint="qL" kp="20" forcerange="-2 2"/>'
              '<velocity joint="qR" kv="1" gear="2" forcerange="-1.5 1.5"/>', (2.0, 3.0)),
    "two on one joint": ('<motor joint="qL" gear="1" ctrlrange="-1 1"/>'
                         '<motor joint="qR" gear="1" ctrlrange="-1 1"/>'
                         '<motor joint="qL" gear="2" ctrlrange="-1 1"/>', (3.0, 1.0)),
    "unlimited": ('<motor joint="qL"/><motor joint="qR"/>', (math.inf, math.inf)),
}


@pytest.mark.parametrize("case", list(ACTUATORS))
def test_torque_limit_is_gear_times_range(tmp_path, case):
    """The effort limit of each motor is what MuJoCo's actuators can apply on its joint."""
    section, expected = ACTUATORS[case]
    text = re.sub(r"<actuator>.*</actuator>", f"<actuator>{section}</actuator>", user_mjcf(),
                  flags=re.S)
    robot = pinfivebar.load_robot(write(tmp_path, text))
    assert robot.motor_joints == ("qL", "qR")
    np.testing.assert_allclose(robot.effort_limit, expected, rtol=1e-15)


def test_actuatorfrcrange_clamps_the_sum(tmp_path):
    """A joint's actuatorfrcrange clamps the total torque of its actuators."""
    text = user_mjcf().replace('<joint name="qL" range="-170 170"/>',
                               '<joint name="qL" range="-170 170" actuatorfrcrange="-4 4"/>')
    robot = pinfivebar.load_robot(write(tmp_path, text))
    np.testing.assert_array_equal(robot.effort_limit, [4.0, 5.0])


REFUSED = {  # (edit of the user's file, the message after the path)
    "asymmetric range": (('ctrlrange="-0.5 0.5"/>\n    <motor joint="qR"',
                          'ctrlrange="-0.5 1"/>\n    <motor joint="qR"'),
                         ": the actuators of joint 'qL' apply torques in [-5, 10] (gear x "
                         "ctrlrange, forcerange, actuatorfrcrange); pinfivebar's motor limits "
                         "are symmetric, |tau| <= limit: make the range symmetric about 0"),
    "ball joint": (('<joint name="pR" class="passive"/>',
                    '<joint name="pR" type="ball" class="passive"/>'),
                   ": joint 'pR' is a ball joint; pinfivebar reads hinge and slide joints (one "
                   "degree of freedom each)"),
    "spring": (('<joint name="pL" class="passive"/>',
                '<joint name="pL" class="passive" stiffness="5"/>'),
               ": joint 'pL' has a spring (stiffness 5), which pinfivebar's dynamics do not "
               "have; remove it or set stiffness=\"0\""),
    "two joints in a body": (('<joint name="pL" class="passive"/>',
                              '<joint name="pL" class="passive"/><joint name="pL2"/>'),
                             ": body 'L2' has 2 joints ['pL', 'pL2']; pinfivebar reads one "
                             "hinge or slide joint per body (nest a body per joint)"),
    "gravity compensation": (('<body name="L1" pos="-0.05 0 0">',
                              '<body name="L1" pos="-0.05 0 0" gravcomp="1">'),
                             ": body 'L1' has gravity compensation (gravcomp=1), which "
                             "pinfivebar's dynamics do not have; remove it"),
    "tendon actuator": (('<motor joint="qL" gear="10"',
                         '<motor tendon="t" gear="10"'),
                        ": actuator 'actuator0' drives a tendon; pinfivebar reads actuators "
                        "on joints"),
    "weld": (('<connect site1="tipL" site2="tipR"/>', '<weld site1="tipL" site2="tipR"/>'),
             ": weld equalities are not supported (1 found); pinfivebar closes a planar loop "
             "with one connect equality"),
    "inactive connect": (('<connect site1="tipL" site2="tipR"/>',
                          '<connect name="loop" site1="tipL" site2="tipR" active="false"/>'),
                         ": the connect equality 'loop' is inactive (active=\"false\"), so "
                         "MuJoCo leaves the loop open; activate it, or remove it for a serial "
                         "robot"),
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_what_pinfivebar_cannot_model_is_refused_with_the_reason(tmp_path, case):
    (old, new), message = REFUSED[case]
    text = user_mjcf()
    assert old in text
    text = text.replace(old, new, 1)
    if case == "tendon actuator":
        text = text.replace("<actuator>", '<tendon><fixed name="t"><joint joint="qL" '
                            'coef="1"/></fixed></tendon>\n  <actuator>')
    path = write(tmp_path, text)
    with pytest.raises(RobotFileError, match=f"^{re.escape(str(path) + message)}$"):
        pinfivebar.load_robot(path)


def test_a_file_mujoco_refuses_gives_mujocos_reason(tmp_path):
    path = write(tmp_path, user_mjcf().replace('site1="tipL"', 'site1="nowhere"'))
    with pytest.raises(RobotFileError, match=re.escape(
            f"MuJoCo cannot compile the MJCF {path}: unknown element 'nowhere' in equality "
            "constraint; Element name '', id 0, line 32")):
        pinfivebar.load_robot(path)


def test_loading_without_mujoco_names_the_extra(tmp_path, monkeypatch):
    path = write(tmp_path, user_mjcf())
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    with pytest.raises(PinFiveBarError, match=re.escape(
            'loading an MJCF file needs MuJoCo, whose compiler gives the file its meaning '
            '(inertias from geoms, defaults, frames): pip install "pinfivebar[mujoco]" (or '
            'pip install mujoco); writing one (write_mjcf) does not')):
        load_mjcf(path)


# ----------------------------------------------------------------- no speed limit
def test_a_robot_without_speed_limits_simulates(tmp_path):
    """simulate used to fail with "max_speed [rad/s] must be finite, got inf", blaming an
    argument never passed: the default bound is finite, and a bad bound passed is named."""
    robot = pinfivebar.load_robot(write(tmp_path, user_mjcf()))
    np.testing.assert_array_equal(robot.velocity_limit, [math.inf, math.inf])
    assert default_max_speed(robot) == DEFAULT_MAX_SPEED == 1000.0
    x0 = robot.endpoint(robot.inverse_kinematics([0.0, 0.3]))
    hold = pinfivebar.minimum_jerk(x0, x0 + [0.02, 0.0], 0.3)
    result = pinfivebar.simulate(robot, PDController(hold, kp=2.0, kd=0.1), duration=0.4)
    assert result.status == "ok", result.reason
    with pytest.raises(InvalidInputError, match=re.escape(
            "max_speed [rad/s] must be finite, got inf")):
        pinfivebar.simulate(robot, PDController(hold, kp=2.0, kd=0.1), max_speed=math.inf)


def test_a_declared_speed_limit_sets_the_bound(tmp_path):
    """pinfivebar's custom numeric: one limit for every joint, or one per joint."""
    text = user_mjcf().replace("<worldbody>", '<custom><numeric name="pinfivebar_velocity_'
                               'limit" data="12 30 8 30"/></custom>\n  <worldbody>')
    robot = pinfivebar.load_robot(write(tmp_path, text))
    np.testing.assert_array_equal(robot.velocity_limit, [12.0, 8.0])
    assert default_max_speed(robot) == 120.0  # 10 x the largest motor limit
    bad = write(tmp_path, text.replace('data="12 30 8 30"', 'data="12 30"'), "bad.xml")
    with pytest.raises(RobotFileError, match=re.escape(
            f"{bad}: custom numeric 'pinfivebar_velocity_limit' must hold one speed limit > 0 "
            "[rad/s] for every joint or one per joint (4), got [12.0, 30.0]")):
        pinfivebar.load_robot(bad)


def test_the_cli_runs_a_users_mjcf(tmp_path, capsys):
    """``pinfivebar simulate --robot user.xml``: no speed limits, MuJoCo's torque limits."""
    path = write(tmp_path, user_mjcf())
    out = tmp_path / "run"
    assert main(["simulate", "--robot", str(path), "--controller", "computed-torque",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert capsys.readouterr().out.startswith("ok; ")
