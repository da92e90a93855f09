"""The robot on Pinocchio against independent references.

- The tutorial's handwritten alpha/beta/gamma model (``pinfivebar.tutorial.analytic``).
- Pinocchio's own constrained dynamics (``pin.constraintDynamics``) on the same tree,
  with the loop constraint built here from the URDF's tip frames.
- Finite differences of the endpoint, of the Jacobian and of a potential energy
  computed here from the closed-form geometry (``conftest.PlanarFiveBar``).
- yourdfpy's forward kinematics of the URDF.
- Conservation of energy in unactuated runs integrated here (scipy DOP853, rtol 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from scipy.integrate import solve_ivp

import pinfivebar

ROBOTS = ["tutorial", "general"]


def wrap(angle):
    """Wrap angles to (-pi, pi] [rad]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


def free_motion(robot, q0, v0, duration, samples):
    """Unactuated motion (q, v)' = (v, forward_dynamics(q, v, 0)) from (q0, v0).

    Integrated with scipy's DOP853 at rtol = atol = 1e-12, read at ``samples`` evenly
    spaced times. Returns the motor angles and speeds, each of shape (samples, n).
    """
    tau = np.zeros(robot.n_motors)

    def rhs(_, y):
        q, v = np.split(y, 2)
        return np.concatenate([v, robot.forward_dynamics(q, v, tau)])

    solution = solve_ivp(rhs, (0.0, duration), np.concatenate([q0, v0]), method="DOP853",
                         rtol=1e-12, atol=1e-12, t_eval=np.linspace(0.0, duration, samples))
    assert solution.success, solution.message
    q, v = np.split(solution.y.T, 2, axis=1)
    return q, v


# --------------------------------------------------------------------- tutorial model
def test_mass_matrix_matches_tutorial_formulas(tutorial_robot, tutorial_model, tutorial_sampler,
                                               rng):
    """H(q) from Pinocchio equals [[alpha, beta], [beta, alpha]] at 200 configurations."""
    diffs = [np.abs(tutorial_robot.mass_matrix(q) - tutorial_model.mass_matrix(q)).max()
             for q in tutorial_sampler(rng, 200)]
    assert max(diffs) <= 1e-12


def test_coriolis_and_bias_match_tutorial_formulas(tutorial_robot, tutorial_model,
                                                   tutorial_sampler, rng):
    """Coriolis = [[0, -gamma], [gamma, 0]] (v_L^2, v_R^2); gravity does no work."""
    for q in tutorial_sampler(rng, 200):
        v = rng.uniform(-3.0, 3.0, 2)
        expected = tutorial_model.coriolis_forces(q, v)
        np.testing.assert_allclose(tutorial_robot.coriolis_forces(q, v), expected,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(tutorial_robot.bias_forces(q, v), expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(tutorial_robot.gravity_forces(q), 0.0, rtol=0, atol=1e-15)


def test_forward_dynamics_matches_tutorial_formulas(tutorial_robot, tutorial_model,
                                                    tutorial_sampler, rng):
    """a = H^-1 (tau - V) from the tutorial's formulas."""
    for q in tutorial_sampler(rng, 50):
        v, tau = rng.uniform(-3.0, 3.0, 2), rng.uniform(-1.0, 1.0, 2)
        np.testing.assert_allclose(tutorial_robot.forward_dynamics(q, v, tau),
                                   tutorial_model.forward_dynamics(q, v, tau), rtol=0, atol=1e-10)


def test_kinematics_match_tutorial_formulas(tutorial_robot, tutorial_model, tutorial_sampler,
                                            rng):
    """Endpoint l (e(q_L) + e(q_R)), its Jacobian and the Jacobian's derivative."""
    for q in tutorial_sampler(rng, 100):
        v = rng.uniform(-3.0, 3.0, 2)
        np.testing.assert_allclose(tutorial_robot.endpoint(q), tutorial_model.endpoint(q),
                                   rtol=0, atol=1e-14)
        np.testing.assert_allclose(tutorial_robot.jacobian(q), tutorial_model.jacobian(q),
                                   rtol=0, atol=1e-14)
        np.testing.assert_allclose(tutorial_robot.jacobian_derivative(q, v),
                                   tutorial_model.jacobian_derivative(q, v), rtol=0, atol=1e-13)


# --------------------------------------------------------------------- dynamics, both robots
@pytest.mark.parametrize("name", ROBOTS)
def test_mass_matrix_symmetric_positive_definite(robots, name, rng):
    """H(q) is symmetric with positive eigenvalues."""
    robot, _, sample = robots[name]
    for q in sample(rng, 100):
        h = robot.mass_matrix(q)
        np.testing.assert_allclose(h, h.T, rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(h).min() > 0.0


@pytest.mark.parametrize("name", ROBOTS)
def test_mass_matrix_matches_kinetic_energy_of_links(robots, name, rng):
    """v^T H v equals twice the links' kinetic energy from the closed-form geometry.

    H_ref = sum m Jc^T Jc + I Jw^T Jw, with the centre-of-mass and angle Jacobians of each
    link taken by central differences of the closed-form positions.
    """
    robot, reference, sample = robots[name]
    step = 1e-6
    for q in sample(rng, 20):
        plus = [reference.link_poses(q + step * e) for e in np.eye(2)]
        minus = [reference.link_poses(q - step * e) for e in np.eye(2)]
        h_ref = np.zeros((2, 2))
        for k, (link, _, _) in enumerate(reference.link_poses(q)):
            jc = np.column_stack([(plus[i][k][1] - minus[i][k][1]) / (2 * step) for i in range(2)])
            jw = np.array([wrap(plus[i][k][2] - minus[i][k][2]) / (2 * step) for i in range(2)])
            h_ref += link.mass * jc.T @ jc + link.inertia * np.outer(jw, jw)
        np.testing.assert_allclose(robot.mass_matrix(q), h_ref, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_and_inverse_dynamics_undo_each_other(robots, name, rng):
    """inverse_dynamics(forward_dynamics(tau)) == tau and the other way round."""
    robot, _, sample = robots[name]
    for q in sample(rng, 50):
        v, tau, a = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2), rng.uniform(-20, 20, 2)
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, v, robot.forward_dynamics(q, v, tau)), tau,
            rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            robot.forward_dynamics(q, v, robot.inverse_dynamics(q, v, a)), a,
            rtol=0, atol=1e-9)


def _pinocchio_constrained_dynamics(robot):
    """A function (q_full, v_full, tau_tree) -> tree accelerations, from pin.constraintDynamics.

    The loop constraint is built here, from the URDF's tip frames, independently of the
    robot's own set-up.
    """
    model = robot.model
    left = model.frames[model.getFrameId("tip_left")]
    right = model.frames[model.getFrameId("tip_right")]
    constraint = pin.RigidConstraintModel(
        pin.ContactType.CONTACT_3D, model, left.parentJoint, left.placement,
        right.parentJoint, right.placement, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    models = pin.StdVec_RigidConstraintModel()
    models.append(constraint)
    datas = pin.StdVec_RigidConstraintData()
    datas.append(constraint.createData())
    data = model.createData()
    pin.initConstraintDynamics(model, data, models, datas)
    # mu > 0: a 3-D point constraint on a planar loop has a redundant (normal) row.
    settings = pin.ProximalSettings(1e-14, 1e-14, 1e-9, 50)

    def accelerations(q_full, v_full, tau_tree):
        return pin.constraintDynamics(model, data, q_full, v_full, tau_tree, models, datas,
                                      settings).copy()

    return accelerations


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_dynamics_matches_pinocchio_constraint_dynamics(robots, name, rng):
    """Motor accelerations agree with Pinocchio's proximal constrained dynamics."""
    robot, _, sample = robots[name]
    constrained = _pinocchio_constrained_dynamics(robot)
    worst = 0.0
    for q in sample(rng, 50):
        v, tau = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        tau_tree = np.zeros(robot.model.nv)
        tau_tree[robot.motor_v_idx] = tau
        a_tree = constrained(robot.full_configuration(q), robot.full_velocity(q, v), tau_tree)
        worst = max(worst, np.abs(a_tree[robot.motor_v_idx]
                                  - robot.forward_dynamics(q, v, tau)).max())
    assert worst <= 1e-9


def test_general_robot_has_gravity_in_plane(general_robot):
    """The sidecar's in-plane gravity reaches the Pinocchio model."""
    np.testing.assert_array_equal(general_robot.model.gravity.linear, [0.0, -9.81, 0.0])


@pytest.mark.parametrize("name", ROBOTS)
def test_gravity_forces_are_gradient_of_potential(robots, name, rng):
    """g(q) = dU/dq with U = -sum m g . c from the closed-form centres of mass."""
    robot, reference, sample = robots[name]
    step = 1e-6
    for q in sample(rng, 30):
        grad = np.array([(reference.potential_energy(q + step * e)
                          - reference.potential_energy(q - step * e)) / (2 * step)
                         for e in np.eye(2)])
        np.testing.assert_allclose(robot.gravity_forces(q), grad, rtol=0, atol=1e-8)


def test_gravity_forces_match_pinocchio_centre_of_mass(general_robot, general_reference, rng):
    """g(q) = dU/dq with U = -M g . c_total from pin.centerOfMass on the closed tree."""
    model, data = general_robot.model, general_robot.model.createData()
    total_mass = sum(inertia.mass for inertia in model.inertias)
    gravity = model.gravity.linear

    def potential(q):
        com = pin.centerOfMass(model, data, general_robot.full_configuration(q))
        return -total_mass * float(gravity @ com)

    step = 1e-6
    for q in general_reference.sample(rng, 20):
        grad = np.array([(potential(q + step * e) - potential(q - step * e)) / (2 * step)
                         for e in np.eye(2)])
        np.testing.assert_allclose(general_robot.gravity_forces(q), grad, rtol=0, atol=1e-8)


def test_tutorial_free_motion_conserves_energy(tutorial_robot, tutorial_model):
    """5 s unactuated, no gravity: kinetic energy constant to 1e-8 relative.

    Started at q = (1.9, 0.2) rad, v = (0.6, 0.1) rad/s, the linkage stays away from its
    singularities (|sin(q_R - q_L)| stays above 0.5, checked). The angular momentum
    about the motor axis, (1, 1) H v, is conserved too (H depends on q_R - q_L only), and
    the loop stays closed.
    """
    q, v = free_motion(tutorial_robot, np.array([1.9, 0.2]), np.array([0.6, 0.1]), 5.0, 1001)
    energy = np.array([0.5 * vi @ tutorial_model.mass_matrix(qi) @ vi for qi, vi in zip(q, v)])
    momentum = np.array([np.sum(tutorial_model.mass_matrix(qi) @ vi) for qi, vi in zip(q, v)])
    closure = [tutorial_robot.closure_residual(tutorial_robot.full_configuration(qi)) for qi in q]
    assert np.abs(np.sin(q[:, 1] - q[:, 0])).min() > 0.5
    assert np.ptp(q[:, 0] - q[:, 1]) > 0.5  # the linkage changed shape, not only rotated
    assert np.abs(energy - energy[0]).max() <= 1e-8 * energy[0]
    assert np.abs(momentum - momentum[0]).max() <= 1e-8 * abs(momentum[0])
    assert max(closure) <= 1e-12


def test_general_free_fall_conserves_total_energy(general_robot, general_reference):
    """0.15 s falling from rest under in-plane gravity: T + U constant.

    T = 1/2 v^T H v, U from the closed-form centres of mass; the motion stays well
    conditioned (checked). Compared with the kinetic energy gained.
    """
    q, v = free_motion(general_robot, np.array([2.0, 1.0]), np.zeros(2), 0.15, 151)
    kinetic = np.array([0.5 * vi @ general_robot.mass_matrix(qi) @ vi for qi, vi in zip(q, v)])
    total = kinetic + [general_reference.potential_energy(qi) for qi in q]
    assert min(general_reference.conditioning(qi) for qi in q) > 0.5
    assert kinetic.max() > 0.5  # it did fall [J]
    assert np.abs(total - total[0]).max() <= 1e-8 * kinetic.max()


@pytest.mark.usefixtures("backend")
def test_general_free_motion_without_gravity_conserves_energy(general_urdf, general_reference):
    """2 s unactuated with gravity switched off: kinetic energy constant to 1e-8."""
    robot = pinfivebar.load_robot(general_urdf, gravity=(0.0, 0.0, 0.0))
    q, v = free_motion(robot, np.array([2.0, 1.0]), np.array([0.5, -0.3]), 2.0, 401)
    energy = np.array([0.5 * vi @ robot.mass_matrix(qi) @ vi for qi, vi in zip(q, v)])
    assert min(general_reference.conditioning(qi) for qi in q) > 0.3
    assert np.abs(energy - energy[0]).max() <= 1e-8 * energy[0]


# --------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("name", ROBOTS)
def test_endpoint_matches_closed_form(robots, name, rng):
    """Pinocchio's endpoint equals the circle intersection of the closed-form geometry."""
    robot, reference, sample = robots[name]
    for q in sample(rng, 100):
        np.testing.assert_allclose(robot.endpoint(q), reference.endpoint(q), rtol=0, atol=1e-13)


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_matches_finite_differences(robots, name, rng):
    """J(q) = d endpoint / dq by central differences."""
    robot, _, sample = robots[name]
    step = 1e-6
    for q in sample(rng, 50):
        fd = np.column_stack([(robot.endpoint(q + step * e) - robot.endpoint(q - step * e))
                              / (2 * step) for e in np.eye(2)])
        np.testing.assert_allclose(robot.jacobian(q), fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_derivative_matches_finite_differences(robots, name, rng):
    """J_dot(q, v) = (J(q + h v) - J(q - h v)) / 2h, and so is J_dot v."""
    robot, _, sample = robots[name]
    step = 1e-6
    for q in sample(rng, 50):
        v = rng.uniform(-2.0, 2.0, 2)
        fd = (robot.jacobian(q + step * v) - robot.jacobian(q - step * v)) / (2 * step)
        j_dot = robot.jacobian_derivative(q, v)
        np.testing.assert_allclose(j_dot, fd, rtol=0, atol=1e-7)
        np.testing.assert_allclose(j_dot @ v, fd @ v, rtol=0, atol=1e-7)


def test_tutorial_inverse_then_forward_kinematics(tutorial_robot, tutorial_model, rng):
    """IK of random reachable targets, then FK, returns the target; IK is the tutorial's."""
    worst = 0.0
    for _ in range(200):
        rho, angle = rng.uniform(0.04, 0.38), rng.uniform(-math.pi, math.pi)
        x = rho * np.array([math.cos(angle), math.sin(angle)])
        q = tutorial_robot.inverse_kinematics(x)
        worst = max(worst, np.abs(tutorial_robot.endpoint(q) - x).max())
        np.testing.assert_allclose(wrap(q - tutorial_model.inverse_kinematics(x)), 0.0,
                                   rtol=0, atol=1e-10)
        assert 0.0 < wrap(q[0] - q[1]) < math.pi  # the tutorial's elbows: q_L > q_R
    assert worst <= 1e-10


def test_tutorial_forward_then_inverse_kinematics(tutorial_robot, tutorial_sampler, rng):
    """FK of random configurations, then IK, returns the configuration (mod 2 pi)."""
    for q in tutorial_sampler(rng, 200):
        q_back = tutorial_robot.inverse_kinematics(tutorial_robot.endpoint(q))
        np.testing.assert_allclose(wrap(q_back - q), 0.0, rtol=0, atol=1e-10)


def test_general_kinematics_round_trips(general_robot, general_reference, rng):
    """For closed-form endpoints of random configurations, IK in their working mode gives
    the configuration back and FK of it gives the endpoint back."""
    worst_x = worst_q = 0.0
    for q in general_reference.sample(rng, 200):
        x = general_reference.endpoint(q)
        robot = general_robot.with_modes(working_mode=general_reference.working_mode(q))
        q_ik = robot.inverse_kinematics(x)
        worst_q = max(worst_q, np.abs(wrap(q_ik - q)).max())
        worst_x = max(worst_x, np.abs(robot.endpoint(q_ik) - x).max())
    assert worst_q <= 1e-10
    assert worst_x <= 1e-10


# --------------------------------------------------------------------- closure
@pytest.mark.parametrize("name", ROBOTS)
def test_full_configuration_closes_the_loop(robots, name, rng):
    """The two tip frames coincide and the tree velocity keeps them together."""
    robot, _, sample = robots[name]
    for q in sample(rng, 100):
        q_full = robot.full_configuration(q)
        np.testing.assert_array_equal(q_full[robot.motor_v_idx], q)
        assert robot.closure_residual(q_full) <= 1e-12
        v = rng.uniform(-3.0, 3.0, 2)
        v_full = robot.full_velocity(q, v)
        np.testing.assert_array_equal(v_full[robot.motor_v_idx], v)
        assert np.abs(robot.closure_jacobian(q_full) @ v_full).max() <= 1e-12


@pytest.mark.parametrize("name", ROBOTS)
def test_closure_residual_sees_an_open_loop(robots, name, rng):
    """Moving one passive joint off the closed configuration opens the loop by the
    chord of the distal link's arc."""
    robot, reference, sample = robots[name]
    q = sample(rng, 1)[0]
    q_full = robot.full_configuration(q)
    q_full[robot.passive_v_idx[0]] += 0.1
    distal = reference.distal[0].length
    assert robot.closure_residual(q_full) == pytest.approx(2 * distal * math.sin(0.05), rel=1e-12)


# --------------------------------------------------------------------- independent FK (URDF)
@pytest.mark.parametrize("name", ROBOTS)
def test_yourdfpy_forward_kinematics(robots, name, tutorial_model, tutorial_urdf, general_urdf,
                                     rng):
    """yourdfpy's FK of the URDF puts both tips at robot.endpoint(q)."""
    robot, reference, sample = robots[name]
    path = tutorial_urdf if name == "tutorial" else general_urdf
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    model = robot.model
    names = ["motor_left", "passive_left", "motor_right", "passive_right"]
    for q in sample(rng, 30):
        q_full = robot.full_configuration(q)
        urdf.update_cfg({j: float(q_full[model.joints[model.getJointId(j)].idx_q]) for j in names})
        tip_left = urdf.get_transform("tip_left")[:3, 3]
        tip_right = urdf.get_transform("tip_right")[:3, 3]
        np.testing.assert_allclose(tip_left, tip_right, rtol=0, atol=1e-12)
        np.testing.assert_allclose(tip_left[:2], robot.endpoint(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(tip_left[:2], reference.endpoint(q), rtol=0, atol=1e-12)
        if name == "tutorial":
            np.testing.assert_allclose(tip_left[:2], tutorial_model.endpoint(q), rtol=0,
                                       atol=1e-12)



def test_robot_pickles_for_a_spawned_process_pool(tutorial_robot, general_robot,
                                                  general_reference, rng):
    """A Robot pickles (model, motors, closure, modes) and its copy computes the same
    terms, also in a process started with 'spawn' (nothing inherited from this one)."""
    import concurrent.futures
    import multiprocessing
    import pickle

    q, v = np.array([1.1, 0.3]), np.array([0.4, -0.2])
    cases = [(tutorial_robot, q), (general_robot.with_modes(assembly_mode="-"),
                                   general_reference.sample(rng, 1)[0])]
    for robot, q_m in cases:
        copy = pickle.loads(pickle.dumps(robot))
        assert (copy.working_mode, copy.assembly_mode) == (robot.working_mode,
                                                          robot.assembly_mode)
        assert copy.source == robot.source
        np.testing.assert_array_equal(copy.full_configuration(q_m),
                                      robot.full_configuration(q_m))
        np.testing.assert_array_equal(copy.mass_matrix(q_m), robot.mass_matrix(q_m))
        np.testing.assert_array_equal(copy.bias_forces(q_m, v), robot.bias_forces(q_m, v))
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        h = pool.submit(_mass_matrix, tutorial_robot, q).result(timeout=120)
    np.testing.assert_array_equal(h, tutorial_robot.mass_matrix(q))


def _mass_matrix(robot, q):
    return robot.mass_matrix(q)
