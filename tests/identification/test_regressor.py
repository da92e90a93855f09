"""The motor-space regressor and the base set against the robot's own dynamics.

- ``S^T Y p + diag(a) I_a`` with ``p`` read off the model equals ``Robot.inverse_dynamics``
  (Pinocchio's ``crba``/``rnea`` through the loop closure) on random states, and its
  mass-matrix columns equal ``Robot.mass_matrix``, with motor armature;
- the tree acceleration it uses keeps the loop closed (the closure frames' classical
  accelerations agree, computed here with Pinocchio);
- the base set reproduces the full regressor, ``W p = W_B (T p)``, on fresh states not
  used to find it, and its rank does not depend on the random states.
"""

from __future__ import annotations

from copy import deepcopy

import numpy as np
import pinocchio as pin
import pytest

from pinfivebar.identification import (
    MotorRegressor,
    base_parameters,
    friction_regressor,
    model_parameters,
    parameter_names,
    random_states,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(params=["tutorial", "general", "vertical"])
def robot(request, tutorial_robot, general_robot, vertical):
    """A robot with motor armature (on a copy of the model, so the shared robot is intact)."""
    source = {"tutorial": tutorial_robot, "general": general_robot,
              "vertical": vertical.nominal}[request.param]
    copy = deepcopy(source)  # a Robot pickles as its constructor's arguments, model copied
    assert copy.model is not source.model
    copy.model.armature[copy.motor_v_idx] = [1.5e-3, 4e-3]
    return copy


def test_regressor_is_the_inverse_dynamics(robot, rng):
    regressor = MotorRegressor(robot)
    p = model_parameters(robot)
    for q, v, a in random_states(robot, 20, rng):
        tau = robot.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(regressor(q, v, a) @ p, tau, rtol=0, atol=1e-10 * (
            1.0 + np.abs(tau).max()))
        h = np.einsum("jip,p->ij", regressor.mass_matrix_columns(q), p)
        np.testing.assert_allclose(h, robot.mass_matrix(q), rtol=0, atol=1e-12)


def test_batch_matches_one_state(robot, rng):
    regressor = MotorRegressor(robot)
    states = random_states(robot, 4, rng)
    batch = regressor(states[:, 0], states[:, 1], states[:, 2])
    assert batch.shape == (4, 2, len(parameter_names(robot)))
    for k, (q, v, a) in enumerate(states):
        np.testing.assert_array_equal(batch[k], regressor(q, v, a))


def test_tree_acceleration_keeps_the_loop_closed(robot, rng):
    regressor = MotorRegressor(robot)
    model = pin.Model(robot.model)
    data = model.createData()
    fa, fb = (model.getFrameId(f) for f in robot.closure_frames)
    for q, v, a in random_states(robot, 10, rng):
        q_tree, s, v_tree, a_tree = regressor.tree_state(q, v, a)
        np.testing.assert_array_equal(a_tree[robot.motor_v_idx], a)
        pin.forwardKinematics(model, data, q_tree, v_tree, a_tree)
        gap = (pin.getFrameClassicalAcceleration(model, data, fa, _LWA).linear
               - pin.getFrameClassicalAcceleration(model, data, fb, _LWA).linear)
        assert np.abs(gap[:2]).max() < 1e-10


def test_base_set_reproduces_the_full_regressor(robot):
    base = base_parameters(robot)
    regressor = MotorRegressor(robot)
    fresh = random_states(robot, 30, np.random.default_rng(123))
    w = regressor(fresh[:, 0], fresh[:, 1], fresh[:, 2]).reshape(-1, regressor.n_parameters)
    p = np.random.default_rng(5).normal(size=regressor.n_parameters)  # any parameters
    np.testing.assert_allclose(w[:, base.columns] @ base.reduce(p), w @ p, rtol=0,
                               atol=1e-10 * np.abs(w @ p).max())
    assert np.linalg.matrix_rank(w[:, base.columns]) == base.rank
    assert np.linalg.matrix_rank(w) == base.rank  # nothing identifiable was left out
    assert base_parameters(robot, seed=9).rank == base.rank
    assert len(base.base_names) == base.rank


def test_armature_combines_with_the_proximal_inertia(robot):
    """A motor on the base turns its proximal link: I_a and that link's Izz act alike."""
    names = parameter_names(robot)
    base = base_parameters(robot)
    for joint in robot.motor_joints:
        ia, izz = names.index(f"{joint}.armature"), names.index(f"{joint}.Izz")
        rows = np.flatnonzero(base.projection[:, ia])
        assert len(rows) == 1 and base.projection[rows[0], ia] == pytest.approx(
            base.projection[rows[0], izz])
    without = base_parameters(robot, armature=False)
    assert without.rank == base.rank
    assert not np.any(without.projection[:, -robot.n_motors:])


def test_friction_columns():
    v = np.array([[0.5, -2.0], [0.0, 1e-3]])
    f = friction_regressor(v)
    coefficients = np.array([0.1, 0.2, 0.3, 0.4])  # b_L, b_R, c_L, c_R
    expected = np.array([[0.1 * 0.5 + 0.3, 0.2 * -2.0 - 0.4], [0.0, 0.2e-3 + 0.4]])
    np.testing.assert_allclose(f @ coefficients, expected)
    smooth = friction_regressor(v, viscous=False, coulomb_tolerance=1e-2)
    np.testing.assert_allclose(smooth[1, 1, 1], np.tanh(0.1))
    assert friction_regressor(v, viscous=False, coulomb=False).shape == (2, 2, 0)
