"""The robot's explicit state (:class:`pinfivebar.robot.State`) and its motor chart.

References, each independent of the state code:

- the closed-form five-bar of ``conftest.PlanarFiveBar`` (the endpoint and the assembly
  mode of each branch at given motor angles);
- Pinocchio's own functions at the state's tree configuration: the tip frames' positions
  (the loop is closed), and ``S^T crba S`` with S the null space of the planar closure
  Jacobian built here from the URDF's tip frames;
- round trips: what is written is read back, and a call at the state's motor angles
  evaluates at the tree configuration written, whichever branch it is on.
"""

from __future__ import annotations

import math

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

import pinfivebar
from pinfivebar.control.controllers import PDController
from pinfivebar.control.planner import minimum_jerk
from pinfivebar.exceptions import InvalidInputError, SingularityError
from pinfivebar.robot import State

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def tips(robot, q_tree):
    """Positions [m] of the URDF's tip frames at a tree configuration (Pinocchio FK)."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_tree)
    return [data.oMf[model.getFrameId(name)].translation.copy()
            for name in ("tip_left", "tip_right")]


def reference_mass_matrix(robot, q_tree):
    """S^T M S at q_tree, S from the tip frames' planar Jacobians (built here)."""
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q_tree)
    jc = (pin.getFrameJacobian(model, data, model.getFrameId("tip_left"), _LWA)[:2]
          - pin.getFrameJacobian(model, data, model.getFrameId("tip_right"), _LWA)[:2])
    m, p = robot.motor_v_idx, robot.passive_v_idx
    s = np.zeros((model.nv, len(m)))
    s[m, np.arange(len(m))] = 1.0
    s[p] = -np.linalg.solve(jc[:, p], jc[:, m])
    mass = pin.crba(model, data, q_tree)
    mass = np.triu(mass) + np.triu(mass, 1).T
    return s.T @ mass @ s


@pytest.fixture
def fresh(tutorial_urdf, general_urdf, tutorial_reference, general_reference,
          tutorial_sampler):
    """Newly loaded robots (their states are changed here), references and samplers."""
    return {"tutorial": (pinfivebar.load_robot(tutorial_urdf), tutorial_reference,
                         tutorial_sampler),
            "general": (pinfivebar.load_robot(general_urdf), general_reference,
                        general_reference.sample)}


@pytest.mark.parametrize("name", ["tutorial", "general"])
def test_motor_chart_places_the_state_on_the_closed_loop(fresh, name, rng, planar_fivebar):
    """A call at motor angles q puts the state at the loop closed there, in the mode asked."""
    robot, reference, sample = fresh[name]
    other = robot.with_modes(assembly_mode="-")
    reference_other = planar_fivebar(reference.geometry, assembly_sign=-1.0)
    for q in sample(rng, 5):
        robot.mass_matrix(q)
        state = robot.state
        np.testing.assert_array_equal(state.motor_angles, q)
        pa, pb = tips(robot, state.q_tree)
        np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-10)
        np.testing.assert_allclose(pa[:2], reference.endpoint(q), rtol=0, atol=1e-10)
        assert state.assembly_mode == "+"
        x_other = reference_other.endpoint(q)
        if x_other is not None and reference_other.conditioning(q) > 1e-2:
            other.gravity_forces(q)
            np.testing.assert_allclose(tips(other, other.state.q_tree)[0][:2], x_other,
                                       rtol=0, atol=1e-10)
            assert other.state.assembly_mode == "-"


def test_written_state_is_what_motor_calls_evaluate_at(fresh, rng, planar_fivebar):
    """Writing the other branch's tree configuration: the terms at q are that branch's.

    (The general five-bar: the tutorial's parallelogram, whose motors share an axis, is
    folded in its other assembly mode.)
    """
    robot, reference, _ = fresh["general"]
    other = robot.with_modes(assembly_mode="-")
    reference_other = planar_fivebar(reference.geometry, assembly_sign=-1.0)
    q = next(q for q in rng.uniform(-math.pi, math.pi, (2000, 2))
             if min(reference.conditioning(q), reference_other.conditioning(q)) > 0.1)
    q_minus = other.full_configuration(q)
    h_plus = robot.mass_matrix(q)
    robot.state.q_tree = q_minus
    np.testing.assert_array_equal(robot.state.q_tree, q_minus)
    assert robot.state.assembly_mode == "-"
    h_minus = robot.mass_matrix(q)  # at the state's motor angles: the state, as written
    np.testing.assert_allclose(h_minus, reference_mass_matrix(robot, q_minus), rtol=1e-10,
                               atol=1e-12)
    np.testing.assert_allclose(h_plus, reference_mass_matrix(robot,
                                                             robot.with_modes().full_configuration(q)),
                               rtol=1e-10, atol=1e-12)
    assert not np.allclose(h_plus, h_minus)
    np.testing.assert_allclose(robot.endpoint(q), reference_other.endpoint(q), rtol=0,
                               atol=1e-10)
    robot.mass_matrix(q + 1e-3)  # other motor angles: the chart, back in mode "+"
    assert robot.state.assembly_mode == "+"


def test_state_round_trips_and_refuses_bad_arrays(tutorial_robot):
    """What is written is read back; the arrays read are read-only; bad input raises."""
    robot = tutorial_robot
    state = State(robot.topology.motor_idx, robot.topology.passive_idx,
                  np.zeros(robot.model.nq), legs=robot.legs)
    q_tree = robot.full_configuration([0.9, -0.4])
    v_tree = robot.full_velocity([0.9, -0.4], [0.3, -0.2])
    version = state.version
    state.q_tree = q_tree
    state.v_tree = v_tree
    assert state.version == version + 1
    np.testing.assert_array_equal(state.q_tree, q_tree)
    np.testing.assert_array_equal(state.v_tree, v_tree)
    np.testing.assert_array_equal(state.motor_angles, [0.9, -0.4])
    np.testing.assert_allclose(state.motor_speeds, [0.3, -0.2], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(state.passive_angles, q_tree[robot.passive_v_idx])
    q_tree[0] = 5.0  # the state holds a copy
    assert state.q_tree[0] == 0.9
    with pytest.raises(ValueError):
        state.q_tree[0] = 1.0
    copy = state.copy()
    np.testing.assert_array_equal(copy.q_tree, state.q_tree)
    with pytest.raises(InvalidInputError, match=r"q_tree must have shape \(4,\), got \(3,\)"):
        state.q_tree = np.zeros(3)
    with pytest.raises(InvalidInputError, match=r"v_tree must be finite, got \[nan, 0.0"):
        state.v_tree = [math.nan, 0.0, 0.0, 0.0]


def test_assembly_mode_is_read_from_the_tree_state(fresh, rng):
    """The sign of the distal links' cross product, at every sampled state; None at type 2."""
    robot, reference, sample = fresh["general"]
    for q in sample(rng, 5):
        q_tree = robot.full_configuration(q)
        el, er = reference.elbows(q)
        p = reference.endpoint(q)
        cross = (p - el)[0] * (p - er)[1] - (p - el)[1] * (p - er)[0]
        # (P - E_L) x (P - E_R) = l_L l_R sin(phi_R - phi_L)
        lengths = reference.distal[0].length * reference.distal[1].length
        np.testing.assert_allclose(robot.state.distal_cross, cross / lengths, rtol=0,
                                   atol=1e-12)
        np.testing.assert_array_equal(robot.state.q_tree, q_tree)
    tree = pinfivebar.load_robot(example_robot_data.load("double_pendulum").urdf)
    assert tree.state.assembly_mode is None and tree.state.distal_cross is None
    np.testing.assert_array_equal(tree.state.q_tree, np.zeros(tree.model.nq))


def test_type2_state_is_valid_where_the_motor_chart_is_not(fresh):
    """At aligned distal links the tree state is fine, and motor-coordinate terms refuse it."""
    robot, reference, _ = fresh["general"]
    # Folded distal links: the elbows |l2_L - l2_R| apart, P beyond the nearer elbow.
    l2 = abs(reference.distal[0].length - reference.distal[1].length)

    def gap(q_left, q_right):  # elbow distance minus the folded distal links
        el, er = reference.elbows((q_left, q_right))
        return float(np.linalg.norm(er - el)) - l2

    grid = np.linspace(-math.pi, math.pi, 361)
    q_left, lo, hi = next((a, grid[i], grid[i + 1]) for a in grid for i in range(len(grid) - 1)
                          if gap(a, grid[i]) < 0.0 <= gap(a, grid[i + 1]))
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(q_left, mid) < 0.0 else (lo, mid)
    q = np.array([q_left, lo])
    el, er = reference.elbows(q)
    p = el + reference.distal[0].length * (er - el) / np.linalg.norm(er - el)
    # Passive angles that put both tips at P: Gauss-Newton on Pinocchio's tip positions.
    model, data = robot.model, robot.model.createData()
    q_tree = np.zeros(model.nq)
    q_tree[robot.motor_v_idx] = q
    fa, fb = model.getFrameId("tip_left"), model.getFrameId("tip_right")
    for _ in range(200):
        pin.computeJointJacobians(model, data, q_tree)
        pin.updateFramePlacements(model, data)
        r = np.concatenate([data.oMf[fa].translation[:2] - p, data.oMf[fb].translation[:2] - p])
        if np.linalg.norm(r) < 1e-12:
            break
        j = np.vstack([pin.getFrameJacobian(model, data, fa, _LWA)[:2],
                       pin.getFrameJacobian(model, data, fb, _LWA)[:2]])[:, robot.passive_v_idx]
        q_tree[robot.passive_v_idx] -= np.linalg.lstsq(j, r, rcond=None)[0]
    pa, pb = tips(robot, q_tree)
    np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-9)
    robot.state.q_tree = q_tree  # a valid tree state ...
    assert abs(robot.state.distal_cross) < 1e-6
    with pytest.raises(SingularityError, match="type 2"):  # ... outside the motor chart
        robot.mass_matrix(q)


def test_limits_read_the_model(tutorial_urdf):
    """effort_limit and velocity_limit follow edits of robot.model at once."""
    robot = pinfivebar.load_robot(tutorial_urdf)
    m = robot.motor_v_idx
    robot.model.effortLimit[:] = 1.0
    np.testing.assert_array_equal(robot.effort_limit, [1.0, 1.0])
    robot.model.effortLimit[m[1]] = 2.5
    robot.model.velocityLimit[m[0]] = 7.0
    np.testing.assert_array_equal(robot.effort_limit, [1.0, 2.5])
    assert robot.velocity_limit[0] == 7.0
    # A saturated run clips at the new limits.
    path = minimum_jerk([0.273, 0.273], [0.073, 0.173], 0.2)
    controller = PDController(path, kp=500.0, kd=5.0)
    result = pinfivebar.simulate(robot, controller, duration=0.05, dt=1e-3, saturate=True)
    assert np.all(np.abs(result.tau) <= np.array([1.0, 2.5]) + 1e-12)
    assert np.any(np.abs(result.tau) > 1.0 + 1e-9)  # the second motor's larger bound used


def test_state_survives_a_simulation(fresh, rng):
    """A run overwrites the backend's configuration; calls at the state still evaluate there."""
    robot, _, sample = fresh["tutorial"]
    q = sample(rng, 1)[0]
    h = robot.mass_matrix(q)
    q_tree = robot.state.q_tree.copy()
    impl = robot.implementation
    states = np.zeros((3, 2 * robot.model.nv))
    states[0, :robot.model.nq] = q_tree
    tips_buffer = np.zeros((3, 6))
    impl.hold(states, tips_buffer, 0, 2, np.zeros(robot.model.nv), 1e-3, 1e6)
    np.testing.assert_array_equal(robot.state.q_tree, q_tree)
    np.testing.assert_allclose(robot.mass_matrix(q), h, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(h, reference_mass_matrix(robot, q_tree), rtol=1e-10,
                               atol=1e-12)
