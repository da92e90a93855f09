"""A serial robot (a URDF with no sidecar) is the plain tree: every joint is a motor.

Reference: Pinocchio's own algorithms (crba, aba, rnea) run here on the model that
example-robot-data builds from its double pendulum.
"""

from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest

import pinfivebar
from pinfivebar import InvalidInputError


@pytest.fixture(scope="module")
def pendulum(backend):
    """(pinfivebar robot, example-robot-data's RobotWrapper) of the double pendulum."""
    import example_robot_data

    wrapper = example_robot_data.load("double_pendulum")
    return pinfivebar.load_robot(wrapper.urdf), wrapper


def test_loads_as_an_open_tree(pendulum):
    robot, wrapper = pendulum
    assert not robot.is_closed
    assert robot.closure_frames is None
    assert robot.motor_joints == tuple(wrapper.model.names[1:]) == ("joint1", "joint2")
    assert robot.n_motors == wrapper.model.nv == 2
    assert robot.working_modes == () and robot.assembly_modes == ()
    np.testing.assert_array_equal(robot.null_space(np.zeros(2)), np.eye(2))


def test_dynamics_equal_pinocchio(pendulum, rng):
    robot, wrapper = pendulum
    model, data = wrapper.model, wrapper.data
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.normal(size=2)
        tau = rng.normal(size=2)
        a = rng.normal(size=2)
        np.testing.assert_allclose(robot.mass_matrix(q), pin.crba(model, data, q),
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau),
                                   pin.aba(model, data, q, v, tau), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a),
                                   pin.rnea(model, data, q, v, a), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(robot.gravity_forces(q),
                                   pin.computeGeneralizedGravity(model, data, q), atol=1e-12)
        np.testing.assert_allclose(robot.bias_forces(q, v),
                                   pin.nonLinearEffects(model, data, q, v), atol=1e-12)


def test_jacobian_of_the_last_frame(pendulum, rng):
    robot, wrapper = pendulum
    model, data = wrapper.model, wrapper.data
    q = rng.uniform(-np.pi, np.pi, 2)
    fid = model.getFrameId(robot.endpoint_frame)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    expected = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:2]
    np.testing.assert_allclose(robot.jacobian(q), expected, atol=1e-14)
    np.testing.assert_allclose(robot.endpoint(q), data.oMf[fid].translation[:2], atol=1e-14)


def test_closed_chain_methods_refuse_a_tree(pendulum):
    robot, _ = pendulum
    with pytest.raises(InvalidInputError, match="inverse_kinematics needs a robot with a loop "
                                                "closure; '2dof_planar' is a serial tree"):
        robot.inverse_kinematics([0.1, 0.2])


def test_copied_urdf_without_sidecar_is_serial(pendulum, tmp_path):
    """A URDF beside no .yaml loads as a tree even when it was written for a five-bar."""
    urdf = pinfivebar.FiveBarGeometry.dextar().write_urdf(tmp_path / "dextar.urdf")
    alone = tmp_path / "alone" / "dextar.urdf"
    alone.parent.mkdir()
    shutil.copy(urdf, alone)
    with pytest.warns(UserWarning, match="has no sidecar"):
        robot = pinfivebar.load_robot(alone)
    assert not robot.is_closed
    assert robot.motor_joints == ("motor_left", "passive_left", "motor_right", "passive_right")
