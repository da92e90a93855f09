"""Motor-space dynamics of CAD-style general loops against the full tree's.

References written here on Pinocchio's tree, not on pinfivebar's motor terms:

- ``pinocchio.constraintDynamics`` on the full tree with the loop's 3D contact or 6D weld
  (the proximal solver, which copes with the weld's redundant rows);
- the KKT system ``[M J^T; J 0] (a, -f) = (tau - b, -gamma)`` with the constraint rows
  reduced to an independent set by an SVD of ``J``;
- finite differences of the closed configuration (S), of the endpoint (J, J_dot) and of
  the potential energy (gravity torques).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from cad_robots import load

#: Relative tolerance of motor-space vs full-tree accelerations (the issue's bound).
DYNAMICS_TOLERANCE = 1e-8
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def derivative(f, q, direction, h=1e-4):
    """Fourth-order central difference of f at q along direction (closure noise ~1e-9)."""
    return (8 * (f(q + h * direction) - f(q - h * direction))
            - (f(q + 2 * h * direction) - f(q - 2 * h * direction))) / (12 * h)


def states(rng, n=5):
    for _ in range(n):
        yield (rng.uniform(-0.3, 0.3, 2), rng.uniform(-2.0, 2.0, 2), rng.uniform(-1.0, 1.0, 2))


def tree_constraint(model, description):
    fa, fb = (model.frames[model.getFrameId(name)] for name in description.closure)
    kind = (pin.ContactType.CONTACT_6D if description.contact == "6d"
            else pin.ContactType.CONTACT_3D)
    cm = pin.RigidConstraintModel(kind, model, fa.parentJoint, fa.placement, fb.parentJoint,
                                  fb.placement, pin.ReferenceFrame.LOCAL)
    cms, cds = [cm], [cm.createData()]
    data = model.createData()
    pin.initConstraintDynamics(model, data, cms, cds)
    return data, cms, cds


def kkt_accelerations(model, description, q_full, v_full, tau_tree):
    data = model.createData()
    fa, fb = (model.getFrameId(name) for name in description.closure)
    rows = 3 if description.contact == "3d" else 6
    pin.computeJointJacobians(model, data, q_full)
    jc = (pin.getFrameJacobian(model, data, fa, LWA) - pin.getFrameJacobian(model, data, fb, LWA))
    jc = jc[:rows]
    pin.forwardKinematics(model, data, q_full, v_full, np.zeros(model.nv))
    acc = [pin.getFrameClassicalAcceleration(model, data, f, LWA) for f in (fa, fb)]
    gamma = np.concatenate([acc[0].linear - acc[1].linear, acc[0].angular - acc[1].angular])
    u, sigma, _ = np.linalg.svd(jc)
    basis = u[:, : int(np.sum(sigma > 1e-9))].T
    j, g = basis @ jc, basis @ gamma[:rows]
    mass = pin.crba(model, data, q_full)
    bias = pin.rnea(model, data, q_full, v_full, np.zeros(model.nv))
    k = len(j)
    kkt = np.block([[mass, j.T], [j, np.zeros((k, k))]])
    return np.linalg.solve(kkt, np.concatenate([tau_tree - bias, -g]))[: model.nv]


def test_null_space_closes_the_loop(cad, backend, rng):
    """J_c S = 0, and S is the derivative of the closed configuration (central differences)."""
    description, urdf = cad
    robot = load(urdf, backend)
    for q, _, _ in states(rng):
        s = robot.null_space(q)
        q_full = robot.full_configuration(q)
        assert np.abs(robot.closure_jacobian(q_full) @ s).max() < 1e-12
        fd = np.column_stack([derivative(robot.full_configuration, q, e) for e in np.eye(2)])
        np.testing.assert_allclose(s, fd, atol=1e-8)


def test_forward_dynamics_equal_the_full_tree_constrained_dynamics(cad, backend, rng):
    """Motor-space a = H^-1 (tau - b) equals the tree's constrained accelerations (1e-8)."""
    description, urdf = cad
    robot = load(urdf, backend)
    model = robot.model
    data, cms, cds = tree_constraint(model, description)
    prox = pin.ProximalSettings(1e-14, 1e-14, 1e-10, 50)
    worst = 0.0
    for q, v, tau in states(rng):
        a = robot.forward_dynamics(q, v, tau)
        q_full, v_full = robot.full_configuration(q), robot.full_velocity(q, v)
        tau_tree = np.zeros(model.nv)
        tau_tree[robot.motor_v_idx] = tau
        a_tree = pin.constraintDynamics(model, data, q_full, v_full, tau_tree, cms, cds, prox)
        a_kkt = kkt_accelerations(model, description, q_full, v_full, tau_tree)
        scale = np.abs(a_kkt).max()
        np.testing.assert_allclose(a_tree, a_kkt, atol=DYNAMICS_TOLERANCE * scale)
        # The passive accelerations follow: the tree's a is S a + a_0.
        worst = max(worst, np.abs(a - a_tree[robot.motor_v_idx]).max() / scale,
                    np.abs(a - a_kkt[robot.motor_v_idx]).max() / scale)
    assert worst <= DYNAMICS_TOLERANCE


def test_inverse_dynamics_undoes_forward_dynamics(cad, backend, rng):
    description, urdf = cad
    robot = load(urdf, backend)
    for q, v, tau in states(rng):
        a = robot.forward_dynamics(q, v, tau)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), tau, atol=1e-12)


def test_gravity_torques_are_the_potential_gradient(cad, backend, rng):
    """g(q) = dU/dq with U of the closed tree (Pinocchio's potential energy)."""
    description, urdf = cad
    robot = load(urdf, backend)
    model, data = robot.model, robot.model.createData()

    def potential(q):
        return pin.computePotentialEnergy(model, data, robot.full_configuration(q))

    for q, _, _ in states(rng, 3):
        fd = np.array([derivative(potential, q, e) for e in np.eye(2)])
        np.testing.assert_allclose(robot.gravity_forces(q), fd, atol=1e-8)


def test_upright_gravity_lies_in_the_plane(upright, backend):
    """Robot (c) stands in the y-z plane: gravity -z has no component along its normal."""
    description, urdf = upright
    robot = load(urdf, backend)
    normal = np.cross(*robot.loop.axes)
    assert abs(normal @ robot.model.gravity.linear) < 1e-12
    assert np.abs(robot.gravity_forces(np.zeros(2))).max() > 0.1  # it does work in the plane


def test_jacobian_and_its_derivative_by_differences(cad, backend, rng):
    """J = dx/dq and J_dot v = d/dt (J) v along q + t v (central differences)."""
    description, urdf = cad
    robot = load(urdf, backend)
    for q, v, _ in states(rng, 3):
        j = robot.jacobian(q)
        fd = np.column_stack([derivative(robot.endpoint, q, e) for e in np.eye(2)])
        np.testing.assert_allclose(j, fd, atol=1e-8)
        j_dot = robot.jacobian_derivative(q, v)
        np.testing.assert_allclose(j_dot, derivative(robot.jacobian, q, v), atol=1e-8)
        np.testing.assert_allclose(robot.motor_dynamics(q, v).jacobian, j, atol=1e-14)


def test_inverse_kinematics_round_trip(cad, backend, rng):
    """IK from the current assembly finds the motor angles of an endpoint it reached."""
    description, urdf = cad
    robot = load(urdf, backend)
    for q, _, _ in states(rng, 3):
        x = robot.endpoint(q)
        robot.full_configuration(np.zeros(2))  # start from the assembly
        q_ik = robot.inverse_kinematics(x)
        np.testing.assert_allclose(q_ik, q, atol=1e-10)
        np.testing.assert_allclose(robot.endpoint(q_ik), x, atol=1e-12)


def test_far_target_stays_on_the_branch(cad, backend):
    """A large motor step is walked: the assembly does not flip to the other branch."""
    description, urdf = cad
    robot = load(urdf, backend)
    q_far = np.array([0.4, -0.3])
    x_walk = robot.endpoint(q_far)
    path = [robot.endpoint(s * q_far) for s in np.linspace(0.0, 1.0, 41)]
    robot.full_configuration(np.zeros(2))
    np.testing.assert_allclose(robot.endpoint(q_far), x_walk, atol=1e-12)
    assert np.max(np.linalg.norm(np.diff(path, axis=0), axis=1)) < 0.02
