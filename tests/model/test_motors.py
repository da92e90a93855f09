"""Motor models: parameters, the sidecar and MJCF entries, reflected inertia in H.

References: the tutorial's handwritten alpha/beta/gamma mass matrix plus the reflected
inertias on the diagonal; the sidecar and MJCF text read back by YAML and MuJoCo; a
pickle round trip.
"""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
import yaml

import pinfivebar as pf
from pinfivebar.exceptions import InvalidInputError, RobotFileError

LEFT = pf.MotorModel(rotor_inertia=1.2e-5, gear_ratio=20.0, viscous_friction=0.01,
                     coulomb_friction=0.02, torque_limit=4.0)
RIGHT = pf.MotorModel(rotor_inertia=3.0e-6, gear_ratio=33.0, viscous_friction=0.004,
                      coulomb_friction=0.0)


def test_reflected_inertia_is_gear_ratio_squared_times_rotor_inertia():
    assert LEFT.reflected_inertia == pytest.approx(20.0 ** 2 * 1.2e-5, rel=1e-15)
    assert pf.MotorModel().reflected_inertia == 0.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"rotor_inertia": -1.0}, "MotorModel rotor_inertia must be finite and >= 0 [kg m^2], got -1.0"),
    ({"gear_ratio": 0.0}, "MotorModel gear_ratio must be > 0 [-], got 0.0"),
    ({"viscous_friction": math.nan},
     "MotorModel viscous_friction must be finite and >= 0 [N m s/rad], got nan"),
    ({"coulomb_friction": "a lot"},
     "MotorModel coulomb_friction must be a number [N m], got 'a lot'"),
    ({"torque_limit": 0.0}, "MotorModel torque_limit must be > 0 (inf: none) [N m], got 0.0"),
    ({"torque_limit": -2.0}, "MotorModel torque_limit must be >= 0 (inf: none) [N m], got -2.0"),
])
def test_bad_motor_parameters_are_refused(kwargs, message):
    with pytest.raises(InvalidInputError) as info:
        pf.MotorModel(**kwargs)
    assert str(info.value) == message


def test_motor_mass_matrix_is_the_tutorial_one_plus_reflected_inertia(
        tutorial_robot, tutorial_model, tutorial_sampler, rng):
    robot = tutorial_robot.with_motors([LEFT, RIGHT])
    extra = np.diag([LEFT.reflected_inertia, RIGHT.reflected_inertia])
    for q in tutorial_sampler(rng, 20):
        h = robot.mass_matrix(q)
        np.testing.assert_allclose(h, tutorial_model.mass_matrix(q) + extra, rtol=0, atol=1e-14)
        # rnea includes the armature too: tau = H a + bias.
        v, a = rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a),
                                   h @ a + robot.bias_forces(q, v), rtol=0, atol=1e-13)
    assert robot.motors == (LEFT, RIGHT)
    np.testing.assert_array_equal(robot.effort_limit, [4.0, tutorial_robot.effort_limit[1]])
    assert tutorial_robot.motors is None  # the original is unchanged
    assert np.all(np.asarray(tutorial_robot.model.armature) == 0.0)


def test_one_motor_model_applies_to_every_motor(tutorial_robot):
    robot = tutorial_robot.with_motors(RIGHT)
    assert robot.motors == (RIGHT, RIGHT)


@pytest.mark.parametrize(("motors", "message"), [
    ("fast", "motors must be a pinfivebar.MotorModel or a list of 2 of them, got 'fast'"),
    ([LEFT], "motors must list one MotorModel per motor (2), got 1"),
])
def test_bad_motor_lists_are_refused(tutorial_robot, motors, message):
    with pytest.raises(InvalidInputError) as info:
        tutorial_robot.with_motors(motors)
    assert str(info.value) == message


def test_sidecar_round_trip_and_other_readers(tmp_path, backend):
    geometry = dataclasses.replace(pf.FiveBarGeometry.tutorial(), motors=(LEFT, RIGHT))
    urdf = geometry.write_urdf(tmp_path / "motors.urdf")
    content = yaml.safe_load(urdf.with_suffix(".yaml").read_text())
    # Other readers see the Extended-URDF keys unchanged and a plain mapping beside them.
    assert content["name_mot"] == ["motor_left", "motor_right"]
    assert content["motors"]["motor_left"]["rotor_inertia"] == 1.2e-5  # a float, not a string
    robot = pf.load_robot(urdf)
    assert robot.backend == backend
    assert robot.motors == (LEFT, RIGHT)
    np.testing.assert_array_equal(np.asarray(robot.model.armature)[robot.motor_v_idx],
                                  [LEFT.reflected_inertia, RIGHT.reflected_inertia])
    np.testing.assert_array_equal(np.asarray(robot.model.damping)[robot.motor_v_idx], [0.01, 0.004])
    np.testing.assert_array_equal(np.asarray(robot.model.friction)[robot.motor_v_idx], [0.02, 0.0])
    copy = pickle.loads(pickle.dumps(robot))
    assert copy.motors == robot.motors and copy.backend == backend
    q = robot.inverse_kinematics([0.2, 0.25])
    np.testing.assert_array_equal(copy.mass_matrix(q), robot.mass_matrix(q))


def test_changing_the_model_drops_the_motor_declaration(tutorial_robot):
    robot = tutorial_robot.with_motors(LEFT)
    robot.model.armature[robot.motor_v_idx[0]] = 1.0
    assert robot.motors is None
    q = robot.inverse_kinematics([0.2, 0.25])
    assert robot.mass_matrix(q)[0, 0] > 1.0


@pytest.mark.parametrize(("entry", "message"), [
    ("motors: [1, 2]\n", "motors must map each motor joint ['motor_left', 'motor_right'] to "
                         "its motor model fields, got [1, 2]"),
    ("motors: {motor_left: {gear_ratio: 2}, motor_right: {gear: 2}}\n",
     "motors: unknown motor fields ['gear']; valid fields: ['coulomb_friction', 'gear_ratio', "
     "'rotor_inertia', 'torque_limit', 'viscous_friction']"),
    ("motors: {motor_left: {gear_ratio: -2}, motor_right: {}}\n",
     "motors: MotorModel gear_ratio must be finite and >= 0 [-], got -2"),
])
def test_bad_sidecar_motor_entries_are_refused(tmp_path, entry, message):
    urdf = pf.FiveBarGeometry.tutorial().write_urdf(tmp_path / "bad.urdf")
    sidecar = urdf.with_suffix(".yaml")
    sidecar.write_text(sidecar.read_text() + entry)
    with pytest.raises(RobotFileError) as info:
        pf.load_robot(urdf)
    assert str(info.value) == f"sidecar {sidecar}: {message}"


def test_passive_joint_friction_is_read_from_the_urdf(tmp_path, backend):
    urdf = pf.FiveBarGeometry.tutorial().write_urdf(tmp_path / "damped.urdf")
    text = urdf.read_text().replace(
        '<joint name="passive_left" type="revolute">',
        '<joint name="passive_left" type="revolute"><dynamics damping="0.003" friction="0.001"/>')
    assert "damping" in text
    urdf.write_text(text)
    robot = pf.load_robot(urdf)
    i = robot.passive_v_idx[0]
    assert robot.model.damping[i] == 0.003 and robot.model.friction[i] == 0.001
    # Friction in motor coordinates: S^T (b v_tree + c sign(v_tree)) at a sliding state.
    q, v = np.array([0.8, 2.2]), np.array([0.3, -0.2])
    s = robot.null_space(q)
    v_tree = s @ v
    expected = s.T @ (np.asarray(robot.model.damping) * v_tree
                      + np.asarray(robot.model.friction) * np.sign(v_tree))
    np.testing.assert_allclose(robot.friction_torque(q, v), expected, rtol=0, atol=1e-16)
    assert abs(expected).max() > 0.0


def test_mjcf_carries_armature_damping_and_frictionloss(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    geometry = dataclasses.replace(pf.FiveBarGeometry.tutorial(), motors=(LEFT, RIGHT))
    model = mujoco.MjModel.from_xml_path(str(pf.write_mjcf(geometry, tmp_path / "m.xml")))
    for name, motor in (("motor_left", LEFT), ("motor_right", RIGHT)):
        dof = model.joint(name).dofadr[0]
        assert model.dof_armature[dof] == pytest.approx(motor.reflected_inertia, rel=1e-15)
        assert model.dof_damping[dof] == motor.viscous_friction
        assert model.dof_frictionloss[dof] == motor.coulomb_friction
    assert model.actuator("motor_left").ctrlrange.tolist() == [-4.0, 4.0]


def test_a_result_records_its_robots_motors(tutorial_robot, tmp_path):
    """The robot stored with a result is rebuilt with the same motors (and dynamics)."""
    from pinfivebar.io.record import RobotRecord

    robot = tutorial_robot.with_motors([LEFT, RIGHT])
    reach = pf.minimum_jerk([0.273, 0.273], [0.253, 0.263], duration=0.2)
    result = pf.simulate(robot, pf.PDController.from_tutorial_gains(reach))
    rebuilt = RobotRecord.from_json(result.robot_record).build(tmp_path)
    assert rebuilt.motors == (LEFT, RIGHT)
    q = robot.inverse_kinematics([0.2, 0.25])
    np.testing.assert_array_equal(rebuilt.mass_matrix(q), robot.mass_matrix(q))
    again = pf.simulate(rebuilt, pf.PDController.from_tutorial_gains(reach))
    np.testing.assert_allclose(again.q, result.q, rtol=0, atol=1e-15)
    plain = pf.simulate(tutorial_robot, pf.PDController.from_tutorial_gains(reach))
    assert RobotRecord.from_json(plain.robot_record).build(tmp_path / "p").motors is None
