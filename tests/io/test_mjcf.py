"""The MJCF writer and loader: the same robot as the URDF + sidecar, and valid for MuJoCo.

References: the URDF + sidecar of the same geometry loaded by pinfivebar (Pinocchio's
URDF parser), and MuJoCo's own reading of the MJCF (mass matrix, gravity torques and
site positions of the tree).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, InvalidInputError, Link, RobotFileError
from pinfivebar.io.mjcf import load_mjcf, mjcf_string, write_mjcf
from pinfivebar.robot.singularities import singularity_measures

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

GENERAL = FiveBarGeometry(0.1, Link(0.15, 0.5, 0.07, 0.002), Link(0.22, 0.3, -0.03, 0.003),
                          Link(0.17, 0.6, 0.08, 0.002), Link(0.2, 0.35, 0.09, 0.004),
                          gravity=(1.2, -9.7, 0.4), motor_effort_limit=3.5,
                          motor_velocity_limit=12.0, name="general")
GEOMETRIES = {"tutorial": FiveBarGeometry.tutorial(), "dextar": FiveBarGeometry.dextar(),
              "pantograph": FiveBarGeometry.pantograph(), "vertical": FiveBarGeometry.vertical(),
              "general": GENERAL}


@pytest.fixture(scope="module", params=list(GEOMETRIES))
def pair(request, tmp_path_factory):
    """(geometry, robot from URDF + sidecar, robot from MJCF, MJCF path)."""
    g = GEOMETRIES[request.param]
    folder = tmp_path_factory.mktemp(request.param)
    urdf = pinfivebar.load_robot(g.write_urdf(folder / f"{g.name}.urdf"))
    xml = write_mjcf(g, folder / f"{g.name}.xml")
    return g, urdf, load_mjcf(xml), xml


def configurations(robot, rng, n):
    """n motor configurations of the robot's default modes, from IK of random points."""
    out = []
    scale = robot.legs.length_scale
    while len(out) < n:
        x = rng.uniform(-2 * scale, 2 * scale, 2)
        try:
            q = robot.inverse_kinematics(x)
        except (pinfivebar.WorkspaceError, pinfivebar.SingularityError):
            continue
        s = singularity_measures(robot, q)
        if s.type1 > 0.1 and abs(s.type2) > 0.1:
            out.append(q)
    return out


def test_file_structure(pair):
    g, _, _, xml = pair
    root = ET.parse(xml).getroot()
    tops = root.findall("worldbody/body")
    assert [b.get("name") for b in tops] == ["base"]
    joints = [j.get("name") for j in root.iter("joint")]
    assert joints == ["motor_left", "passive_left", "motor_right", "passive_right"]
    assert [s.get("name") for s in root.iter("site")] == ["tip_left", "tip_right"]
    connect = root.find("equality/connect")
    assert (connect.get("site1"), connect.get("site2")) == ("tip_left", "tip_right")
    assert [a.get("joint") for a in root.find("actuator")] == ["motor_left", "motor_right"]
    assert [float(v) for v in root.find("option").get("gravity").split()] == list(g.gravity)
    assert xml.read_text() == mjcf_string(g)


def test_same_robot_as_urdf(pair, rng):
    g, urdf, mjcf, _ = pair
    assert mjcf.is_closed and mjcf.closure_frames == ("tip_left", "tip_right")
    assert mjcf.motor_joints == urdf.motor_joints
    np.testing.assert_array_equal(mjcf.model.gravity.linear, g.gravity)
    np.testing.assert_array_equal(mjcf.effort_limit, urdf.effort_limit)
    np.testing.assert_array_equal(mjcf.velocity_limit, urdf.velocity_limit)
    worst = 0.0
    for q in configurations(urdf, rng, 5):
        v = rng.normal(size=2)
        for name in ("mass_matrix", "gravity_forces", "endpoint", "jacobian"):
            a, b = getattr(mjcf, name)(q), getattr(urdf, name)(q)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(1.0, np.abs(b).max()))
            worst = max(worst, float(np.abs(a - b).max()))
        np.testing.assert_allclose(mjcf.bias_forces(q, v), urdf.bias_forces(q, v), atol=1e-10)
        np.testing.assert_allclose(mjcf.full_configuration(q), urdf.full_configuration(q),
                                   atol=1e-12)
        np.testing.assert_allclose(mjcf.inverse_kinematics(urdf.endpoint(q)), q, atol=1e-10)
    assert worst < 1e-12


def test_mujoco_reads_the_same_tree(pair, rng):
    mujoco = pytest.importorskip("mujoco")
    g, urdf, _, xml = pair
    model = mujoco.MjModel.from_xml_string(xml.read_text())
    data = mujoco.MjData(model)
    assert (model.nq, model.nv, model.nu, model.neq) == (4, 4, 2, 1)
    np.testing.assert_array_equal(model.opt.gravity, g.gravity)
    pin_model, pin_data = urdf.model, urdf.model.createData()
    for q in configurations(urdf, rng, 3):
        q_full = urdf.full_configuration(q)
        data.qpos[:] = q_full
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        mass = np.zeros((4, 4))
        mujoco.mj_fullM(model, data, mass)
        np.testing.assert_allclose(mass, pin.crba(pin_model, pin_data, q_full), atol=1e-12)
        np.testing.assert_allclose(data.qfrc_bias,
                                   pin.computeGeneralizedGravity(pin_model, pin_data, q_full),
                                   atol=1e-12)
        # the loop is closed: both sites at the endpoint
        for site in ("tip_left", "tip_right"):
            np.testing.assert_allclose(data.site(site).xpos[:2], urdf.endpoint(q), atol=1e-12)
    # the "home" keyframe is an assembled configuration in modes "+-", "+"
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.site("tip_left").xpos, data.site("tip_right").xpos,
                               atol=1e-12)
    q_home = data.qpos[[0, 2]].copy()
    np.testing.assert_allclose(urdf.endpoint(q_home), data.site("tip_left").xpos[:2], atol=1e-12)


def test_load_robot_dispatches_on_xml(pair):
    g, _, mjcf, xml = pair
    robot = pinfivebar.load_robot(xml, working_mode="-+", assembly_mode="-",
                                  gravity=(0.0, 0.0, 0.0))
    assert robot.source == xml and robot.working_mode == "-+" and robot.assembly_mode == "-"
    np.testing.assert_array_equal(robot.model.gravity.linear, 0.0)
    with pytest.raises(RobotFileError, match="a sidecar applies to a URDF only"):
        pinfivebar.load_robot(xml, sidecar=xml.with_suffix(".yaml"))


def test_body_anchor_connect_gets_closure_frames(tmp_path):
    """A connect written as body1/body2/anchor: the second point is fixed at qpos = 0.

    Both MuJoCo and Pinocchio place body2's point where body1's anchor is in the zero
    configuration, which for a five-bar is not assembled: this is why the writer uses
    the site form. The loader adds a frame for body2's point.
    """
    mujoco = pytest.importorskip("mujoco")
    g = FiveBarGeometry.dextar()
    text = mjcf_string(g).replace(
        '<connect name="closure" site1="tip_left" site2="tip_right"/>',
        '<connect name="closure" body1="distal_left" body2="distal_right" anchor="0.2 0 0"/>')
    xml = tmp_path / "anchor.xml"
    xml.write_text(text)
    robot = load_mjcf(xml)
    assert robot.closure_frames == ("tip_left", "closure_b")  # the site is at the anchor
    model = robot.model
    frame = model.frames[model.getFrameId("closure_b")]
    assert frame.parentJoint == model.getJointId("passive_right")
    # body1's anchor at q = 0 is (-d/2 + 0.4, 0); body2's origin is (d/2 + 0.2, 0)
    expected = 0.2 - g.base_separation
    np.testing.assert_allclose(frame.placement.translation, [expected, 0.0, 0.0], atol=1e-15)
    mj = mujoco.MjModel.from_xml_string(text)
    np.testing.assert_allclose(mj.eq_data[0, 3:6], frame.placement.translation, atol=1e-15)
    assert robot.legs[1].distal == pytest.approx(expected, abs=1e-15)


def test_bad_files(tmp_path):
    with pytest.raises(RobotFileError, match="MJCF file not found: "):
        load_mjcf(tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody>")
    with pytest.raises(RobotFileError, match="malformed XML in "):
        load_mjcf(bad)
    urdf = tmp_path / "robot.xml"
    urdf.write_text(FiveBarGeometry.tutorial().urdf_string())
    with pytest.raises(RobotFileError, match=re.escape(
            "is not an MJCF file: its root element is <robot>, expected <mujoco>")):
        load_mjcf(urdf)
    text = mjcf_string(FiveBarGeometry.dextar())
    no_actuators = tmp_path / "no_actuators.xml"
    no_actuators.write_text(re.sub(r"<actuator>.*</actuator>", "", text, flags=re.S))
    with pytest.raises(RobotFileError, match=re.escape(
            "a closed loop needs actuated joints, but the file has no actuator on a joint; "
            "joints: ['motor_left', 'passive_left', 'motor_right', 'passive_right']")):
        load_mjcf(no_actuators)
    one_motor = tmp_path / "one_motor.xml"
    one_motor.write_text(re.sub(r'\s*<motor name="motor_right"[^>]*/>', "", text))
    with pytest.raises(RobotFileError, match=re.escape(
            "the closure leaves 2 free motions (4 joints minus 2 independent closure "
            "equations) but 1 motors are declared (['motor_left'])")):
        load_mjcf(one_motor)
    serial = tmp_path / "serial.xml"
    serial.write_text(re.sub(r"<equality>.*</equality>", "", text, flags=re.S))
    robot = load_mjcf(serial)
    assert not robot.is_closed and robot.n_motors == 4


def test_write_mjcf_of_the_tutorial_robot(tutorial_robot, tmp_path):
    """write_mjcf takes a loaded Robot too (tests/io/test_written_files.py compares it with
    MuJoCo); the file of the tutorial robot loads back as the same robot."""
    robot = load_mjcf(write_mjcf(tutorial_robot, tmp_path / "robot.xml"))
    q = tutorial_robot.inverse_kinematics([0.2, 0.25])
    np.testing.assert_allclose(robot.mass_matrix(q), tutorial_robot.mass_matrix(q), rtol=0,
                               atol=1e-15)
    assert robot.closure_frames == tutorial_robot.closure_frames
