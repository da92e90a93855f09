"""A loop with a free internal motion: Gepetto's ``5bar_linkage``, whose welded tip spins.

The robot (:mod:`free_spin_robot`) has six joints, a planar 6D weld of rank 3 and two
motors: its tip body turns freely on the tip axis. References, written here: the null
space of the closure Jacobian from its SVD; the constrained accelerations from an
SVD-reduced KKT solve ``M a + b = tau + J^T lambda, J a = -J_dot v`` of the full tree;
a run integrated here with classical RK4 on ``pin.constraintDynamics`` (a CONTACT_6D
between the two closure frames); the kinetic energy ``v^T M v / 2`` of the tree; and the
angular momentum of the tip body, which turns on a frictionless pin through its centre
of mass (a variant robot) and so keeps its absolute spin ``I w``.

A general loop runs on the Python backend only: each test loads through
:func:`cad_robots.load`, which checks the compiled backend's fallback.
"""

from __future__ import annotations

import re

import free_spin_robot
import numpy as np
import pinocchio as pin
import pytest
from cad_robots import TINY, load

import pinfivebar
from pinfivebar import ComputedTorqueController, PDController, minimum_jerk, simulate
from pinfivebar.exceptions import BackendError, InvalidInputError, RobotFileError

#: The issue's bound on the closure residual over a run [m].
CLOSURE_TOLERANCE = 1e-9
JOINTS = ["mot1", "passive1", "tip1", "mot2", "passive2", "tip2"]
SPIN = 6.0  # initial speed of the free joint [rad/s]
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def spin_urdf(tmp_path_factory):
    """The robot, gravity -z (normal to its plane)."""
    return free_spin_robot.write(tmp_path_factory.mktemp("spin"))


@pytest.fixture(scope="module")
def coast_urdf(tmp_path_factory):
    """The robot without gravity."""
    return free_spin_robot.write(tmp_path_factory.mktemp("coast"), gravity=(0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def centred_urdf(tmp_path_factory):
    """Tip bodies with their centres on the tip axis: the spin's momentum I w is kept."""
    tip = {name: (mass, inertia, (0.0, 0.0, 0.0))
           for name, (mass, inertia, _) in free_spin_robot.TIP.items()}
    return free_spin_robot.write(tmp_path_factory.mktemp("centred"), tip=tip, marker=False)


def spinning(robot, spin=SPIN):
    """Set the free joint's speed in the robot's state; its index."""
    (free,) = robot.topology.free_idx
    v = np.zeros(robot.model.nv)
    v[free] = spin
    robot.state.v_tree = v
    return free


def closure_jacobian(model, data, q_full):
    """The weld's Jacobian (6, nv) in world axes, from the two frames' Jacobians."""
    fa, fb = (model.getFrameId(n) for n in ("closedloop1_A", "closedloop1_B"))
    pin.computeJointJacobians(model, data, q_full)
    return pin.getFrameJacobian(model, data, fa, LWA) - pin.getFrameJacobian(model, data, fb, LWA)


def weld(model):
    """The CONTACT_6D between the closure frames, as Pinocchio's examples write it."""
    fa, fb = (model.frames[model.getFrameId(n)] for n in ("closedloop1_A", "closedloop1_B"))
    cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, fa.parentJoint,
                                  fa.placement, fb.parentJoint, fb.placement,
                                  pin.ReferenceFrame.LOCAL)
    cms, cds = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    cms.append(cm)
    cds.append(cm.createData())
    data = model.createData()
    pin.initConstraintDynamics(model, data, cms, cds)
    return data, cms, cds


def kkt_accelerations(model, q_full, v_full, tau_tree):
    """Tree accelerations of the welded tree: the KKT system on the weld's independent rows."""
    data = model.createData()
    jc = closure_jacobian(model, data, q_full)
    fa, fb = (model.getFrameId(n) for n in ("closedloop1_A", "closedloop1_B"))
    pin.forwardKinematics(model, data, q_full, v_full, np.zeros(model.nv))
    gamma = np.concatenate([
        pin.getFrameClassicalAcceleration(model, data, fa, LWA).linear
        - pin.getFrameClassicalAcceleration(model, data, fb, LWA).linear,
        pin.getFrameClassicalAcceleration(model, data, fa, LWA).angular
        - pin.getFrameClassicalAcceleration(model, data, fb, LWA).angular])
    u, sigma, _ = np.linalg.svd(jc)
    basis = u[:, : int(np.sum(sigma > 1e-9 * sigma[0]))].T
    j, g = basis @ jc, basis @ gamma
    mass = pin.crba(model, data, q_full)
    bias = pin.rnea(model, data, q_full, v_full, np.zeros(model.nv))
    k = len(j)
    kkt = np.block([[mass, j.T], [j, np.zeros((k, k))]])
    return np.linalg.solve(kkt, np.concatenate([tau_tree - bias, -g]))[: model.nv]


# ----------------------------------------------------------------------------- loading
def test_it_loads_with_mobility_three_and_the_tip_joint_free(spin_urdf, backend):
    """Six joints, weld rank 3: mobility 3; the first passive joint completing the motors."""
    robot = load(spin_urdf, backend)
    assert list(robot.model.names[1:]) == JOINTS
    assert robot.mobility == 3 and robot.n_motors == 2
    assert robot.free_joints == ("tip1",) and robot.loop.free_joints == ("tip1",)
    assert robot.topology.free_idx == (2,)
    model, data = robot.model, robot.model.createData()
    q_full = robot.state.q_tree
    jc = closure_jacobian(model, data, q_full)
    assert np.linalg.norm(closure_jacobian(model, data, q_full) @ robot.null_space(
        robot.state.motor_angles)) < 1e-12
    # Reference: the null space of J_c. With the motors held, the loop keeps one motion,
    # both tip joints at one speed (the welded tip body turning) and nothing else.
    sigma = np.linalg.svd(jc, compute_uv=False)
    assert int(np.sum(sigma > 1e-9 * sigma[0])) == 3
    held = np.vstack([jc, np.eye(6)[[0, 3]]])
    spin = np.linalg.svd(held)[2][-1]
    spin = spin / spin[2]
    np.testing.assert_allclose(spin, [0, 0, 1, 0, 0, 1], atol=1e-12)
    assert robot.closure_residual(q_full) < 1e-12


def test_fewer_free_motions_than_motors_is_refused(tmp_path):
    """Four motors for three free motions: the count's message, as for any loop."""
    motors = ["mot1", "mot2", "passive1", "passive2"]
    sidecar = free_spin_robot.SIDECAR.replace("['mot1', 'mot2']", str(motors))
    urdf = free_spin_robot.write(tmp_path, sidecar=sidecar)
    with pytest.raises(RobotFileError, match=re.escape(
            f"the closure leaves 3 free motions (6 joints minus 3 independent closure "
            f"equations) but 4 motors are declared ({motors}); they must be equal (the "
            f"degree of mobility of the 6d loop of joints {JOINTS}, from the rank of its "
            f"constraint Jacobian at generic closed configurations)")):
        pinfivebar.load_robot(urdf, backend="python")


def test_extra_motions_that_move_the_loop_are_refused(tmp_path):
    """One motor: the loop itself moves with it held, which is no free spin."""
    sidecar = free_spin_robot.SIDECAR.replace("['mot1', 'mot2']", "['mot1']")
    urdf = free_spin_robot.write(tmp_path, sidecar=sidecar)
    with pytest.raises(RobotFileError, match=re.escape(
            "the closure leaves 3 free motions (6 joints minus 3 independent closure "
            "equations) but 1 motors are declared (['mot1'])") + ".*" + re.escape(
            "; a loop with more free motions than motors loads only if the extra ones are "
            "free spins, which move no joint of the loop and not its closure frames with "
            "the motors held (a tip body turning on its own axis), but with the motors held "
            "the loop still moves joint 'tip1'")):
        pinfivebar.load_robot(urdf, backend="python")


def test_an_effector_on_the_spinning_body_is_refused(tmp_path):
    """An effector off the tip axis: the frames the spin does not move are listed."""
    sidecar = free_spin_robot.SIDECAR + f"effector: {free_spin_robot.MARKER}\n"
    urdf = free_spin_robot.write(tmp_path, sidecar=sidecar)
    with pytest.raises(RobotFileError, match=re.escape(
            f"effector frame {free_spin_robot.MARKER!r} moves with the loop's free spin (it "
            f"is off the spinning body's axis), so the endpoint is not a function of the "
            f"motor angles; name an effector the free spin does not move in the sidecar "
            f"(effector: ...); valid frames: ['base_link', 'mot1', 'proximal_1', 'passive1', "
            f"'distal_1', 'tip1', 'tip_body_A', 'closedloop1_A_fixed', 'closedloop1_A', "
            f"'mot2'")) as caught:
        pinfivebar.load_robot(urdf, backend="python")
    valid = str(caught.value).split("valid frames: ")[1]
    assert "'closedloop1_A'" in valid and free_spin_robot.MARKER not in valid


def test_a_free_spin_without_inertia_is_refused(tmp_path):
    """Tip bodies of 1e-9 kg (as CAD exporters write frame links): w is undetermined."""
    tip = {name: (TINY, 1e-15, (0.0, 0.0, 0.0)) for name in free_spin_robot.TIP}
    urdf = free_spin_robot.write(tmp_path, tip=tip, marker=False)
    with pytest.raises(RobotFileError, match=re.escape(
            "the free spin of joints ['tip1'] carries no inertia (smallest eigenvalue of its "
            "mass matrix ") + r"[0-9.e+-]+" + re.escape(
            " kg m^2, below 1e-09 times the loop's largest, ") + r"[0-9.e+-]+" + re.escape(
            " kg m^2): its speed is undetermined; give the spinning body a rotational "
            "inertia about its axis, or declare the joint a motor")):
        pinfivebar.load_robot(urdf, backend="python")


def test_the_compiled_backend_refuses_it(spin_urdf):
    """Asked for by name, the compiled backend says it runs no general loop."""
    with pytest.raises(BackendError, match=re.escape("is a general loop: use the Python "
                                                     "backend (backend='python')")):
        pinfivebar.load_robot(spin_urdf, backend="compiled")


# ----------------------------------------------------------------------------- dynamics
def test_motor_terms_are_the_tree_dynamics_with_the_tip_unactuated(spin_urdf, backend, rng):
    """Motor accelerations H^-1 (tau - b) equal those of the KKT solve, the tip spinning.

    H is the Schur complement of the chart's mass matrix: it keeps the spin's inertia
    coupling (it differs from the held-spin S^T M S), and the bias its speed's terms.
    """
    robot = load(spin_urdf, backend)
    model = robot.model
    worst = 0.0
    for _ in range(4):
        q = rng.uniform(-0.2, 0.2, 2)
        v, tau = rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.5, 0.5, 2)
        spin = rng.uniform(-10.0, 10.0)
        free = spinning(robot, spin)
        a = robot.forward_dynamics(q, v, tau)
        q_full, v_full = robot.full_configuration(q), robot.full_velocity(q, v)
        assert v_full[free] == spin and np.allclose(v_full[[0, 3]], v, atol=0.0)
        assert np.abs(closure_jacobian(model, model.createData(), q_full) @ v_full).max() < 1e-12
        tau_tree = np.zeros(model.nv)
        tau_tree[[0, 3]] = tau
        a_kkt = kkt_accelerations(model, q_full, v_full, tau_tree)
        worst = max(worst, np.abs(a - a_kkt[[0, 3]]).max() / np.abs(a_kkt).max())
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a_kkt[[0, 3]]), tau,
                                   atol=1e-12)
        s = robot.null_space(q)
        held = s.T @ pin.crba(model, model.createData(), q_full) @ s
        assert np.abs(robot.mass_matrix(q) - held).max() > 1e-3 * np.abs(held).max()
    assert worst < 1e-12  # measured: 1.1e-15


def reference_run(model, y0, motor_torque, dt, steps):
    """Classical RK4 on pin.constraintDynamics with the weld, torque held per step."""
    nv = model.nv
    data, cms, cds = weld(model)
    prox = pin.ProximalSettings(1e-14, 1e-14, 1e-10, 50)

    def rate(y, tau):
        a = pin.constraintDynamics(model, data, y[:nv], y[nv:], tau, cms, cds, prox)
        return np.concatenate([y[nv:], a])

    states = [np.array(y0)]
    for i in range(steps):
        y = states[-1]
        tau = np.zeros(nv)
        tau[[0, 3]] = motor_torque(i, y)
        k1 = rate(y, tau)
        k2 = rate(y + 0.5 * dt * k1, tau)
        k3 = rate(y + 0.5 * dt * k2, tau)
        k4 = rate(y + dt * k3, tau)
        states.append(y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
    return np.array(states)


def test_a_pd_run_equals_the_tree_integrated_here(spin_urdf, backend):
    """A PD run with the tip spinning, step by step against RK4 on constraintDynamics."""
    robot = load(spin_urdf, backend)
    free = spinning(robot)
    ref = minimum_jerk(np.zeros(2), np.array([0.2, -0.15]), 0.5, space="joint")
    kp, kd, dt = 2.0, 0.1, 1e-3
    result = simulate(robot, PDController(ref, kp=kp, kd=kd), dt=dt)
    assert result.status == "ok", result.reason
    assert result.closure_residual.max() <= CLOSURE_TOLERANCE
    y0 = np.concatenate([result.q_full[0], result.v_full[0]])
    assert y0[6 + free] == SPIN

    def pd(i, y):
        return kp * (result.q_desired[i] - y[[0, 3]]) + kd * (result.v_desired[i] - y[[6, 9]])

    states = reference_run(robot.model, y0, pd, dt, len(result.t) - 1)
    # Measured: 9e-16 rad and 5e-15 rad/s.
    assert np.abs(result.q_full - states[:, :6]).max() < 1e-12
    assert np.abs(result.v_full - states[:, 6:]).max() < 1e-11
    np.testing.assert_allclose(result.tau[:-1], [pd(i, y) for i, y in enumerate(states[:-1])],
                               atol=1e-9)


def test_computed_torque_converges_with_the_tip_spinning(spin_urdf, backend):
    """The motor terms are the exact motor dynamics: computed torque's error is the hold's.

    The torque is held over each step, so the motor error is first order in dt and halves
    with it (4.8e-5 rad at 1 kHz without spin, 6.6e-5 rad at 15 rad/s): a model that
    missed the spin's coupling would leave an error that does not vanish with dt.
    """
    ref = minimum_jerk(np.zeros(2), np.array([0.2, -0.15]), 0.5, space="joint")
    errors = []
    for dt in (1e-3, 5e-4):
        robot = load(spin_urdf, backend)
        spinning(robot, 15.0)
        result = simulate(robot, ComputedTorqueController(ref, kp=400.0, kd=40.0), dt=dt)
        assert result.status == "ok", result.reason
        assert result.closure_residual.max() <= CLOSURE_TOLERANCE
        assert np.abs(result.v_full[:, 2]).min() > 10.0  # the tip kept spinning
        errors.append(np.abs(result.q - result.q_desired).max())
    assert errors[0] < 1e-4
    assert 0.45 < errors[1] / errors[0] < 0.55


def test_energy_is_conserved_on_a_free_coast(coast_urdf, backend):
    """Zero torque, no friction, no gravity, the tip spinning: v^T M v / 2 kept to 1e-11.

    Measured: 1.4e-13 relative over 2 s at 1 kHz (RK4).
    """
    robot = load(coast_urdf, backend)
    spinning(robot)
    ref = minimum_jerk(np.zeros(2), np.zeros(2), 2.0, space="joint")
    result = simulate(robot, PDController(ref, kp=0.0, kd=0.0), dt=1e-3)
    assert result.status == "ok", result.reason
    assert result.closure_residual.max() <= CLOSURE_TOLERANCE
    model, data = robot.model, robot.model.createData()
    energy = np.array([0.5 * v @ pin.crba(model, data, q) @ v
                       for q, v in zip(result.q_full, result.v_full, strict=True)])
    assert np.abs(result.q).max() > 1e-3  # the spin moves the loop (its centre is off axis)
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-11


def test_the_spin_is_free_and_keeps_its_momentum(centred_urdf, backend):
    """A tip body on a frictionless pin through its centre keeps I w, the motors moving.

    Its absolute angular speed is the distal link's plus the tip joint's, ``v_mot1 +
    v_passive1 + v_tip1`` (every axis is z): constant while a PD drives the motors.
    """
    robot = load(centred_urdf, backend)
    free = spinning(robot)
    ref = minimum_jerk(np.zeros(2), np.array([0.3, -0.2]), 1.0, space="joint")
    result = simulate(robot, PDController(ref, kp=20.0, kd=1.0), dt=1e-3)
    assert result.status == "ok", result.reason
    assert result.closure_residual.max() <= CLOSURE_TOLERANCE
    spin = result.v_full[:, 0] + result.v_full[:, 1] + result.v_full[:, free]
    assert np.abs(result.v_full[:, 1]).max() > 0.1  # the distal link turns
    assert np.abs(spin - SPIN).max() < 1e-10 * SPIN  # measured: 6e-13 relative
    # The state carries it: the tip body's absolute angle advances at that speed.
    angle = result.q_full[:, 0] + result.q_full[:, 1] + result.q_full[:, free]
    np.testing.assert_allclose(angle - angle[0], SPIN * (result.t - result.t[0]), atol=1e-9)


def test_motors_held_the_spin_persists(spin_urdf, backend):
    """Motors held by a stiff PD: the tip joint keeps its speed and its angle advances."""
    robot = load(spin_urdf, backend)
    free = spinning(robot)
    ref = minimum_jerk(np.zeros(2), np.zeros(2), 1.0, space="joint")
    result = simulate(robot, PDController(ref, kp=400.0, kd=5.0), dt=1e-3)
    assert result.status == "ok", result.reason
    assert np.abs(result.q).max() < 1e-3
    assert np.abs(result.v_full[:, free] - SPIN).max() < 0.02 * SPIN
    travelled = result.q_full[-1, free] - result.q_full[0, free]
    assert abs(travelled - SPIN * 1.0) < 0.01 * SPIN


def test_the_projection_gives_the_spin_no_impulse(spin_urdf, backend, rng):
    """Projecting a drifted state keeps the motors' speeds and the spin's momentum S_f^T M v.

    Reference: the weld's Jacobian and the tree's mass matrix, and the spin's motion with
    the motors held (both tip joints at one speed), all computed here.
    """
    robot = load(spin_urdf, backend)
    model, data = robot.model, robot.model.createData()
    spinning(robot)
    q_full = robot.full_configuration(np.array([0.1, -0.05]))
    v_full = robot.full_velocity(np.array([0.1, -0.05]), np.array([0.5, -0.3]))
    y = np.concatenate([q_full, v_full]) + 1e-7 * rng.standard_normal(12)
    drifted = y.copy()
    assert robot.implementation._project(y)
    q, v = y[:6], y[6:]
    assert robot.closure_residual(q) < 1e-13
    assert np.abs(closure_jacobian(model, data, q) @ v).max() < 1e-12
    np.testing.assert_array_equal(v[[0, 3]], drifted[[6, 9]])
    np.testing.assert_array_equal(q[[0, 2, 3]], drifted[[0, 2, 3]])
    jc = closure_jacobian(model, data, q)
    held = np.vstack([jc, np.eye(6)[[0, 3]]])
    spin = np.linalg.svd(held)[2][-1]  # the spin's tree motion at q
    mass = pin.crba(model, data, q)
    momentum = spin @ mass @ v
    assert abs(momentum - spin @ mass @ drifted[6:]) < 1e-12 * abs(momentum)


def test_the_embedded_5bar_linkage_is_this_robot(backend):
    """The package's ``5bar_linkage`` is the robot written here (without its marker), and
    loads with its free spin."""
    from pinfivebar.io import embedded_robot_path

    path = embedded_robot_path("5bar_linkage")
    assert path.read_text() == free_spin_robot.urdf_text(marker=False)
    assert path.with_suffix(".yaml").read_text() == free_spin_robot.SIDECAR
    robot = pinfivebar.load_robot(path, backend="python")
    assert (robot.mobility, robot.n_motors, robot.free_joints) == (3, 2, ("tip1",))
    with pytest.raises(InvalidInputError, match=r"unknown embedded robot 'pantograph'; valid"):
        embedded_robot_path("pantograph")


def test_free_v0_starts_the_spin_explicitly(spin_urdf, backend):
    """``simulate(..., free_v0=)``: the run starts closed (J_c v = 0) at that spin, equal
    to the run whose spin was set in ``robot.state``, and leaves the state's spin alone."""
    robot = load(spin_urdf, backend)
    (free,) = robot.topology.free_idx
    ref = minimum_jerk(np.zeros(2), np.array([0.2, -0.1]), 0.3, space="joint")
    explicit = simulate(robot, PDController(ref, kp=20.0, kd=1.0), free_v0=[SPIN])
    assert explicit.status == "ok", explicit.reason
    assert explicit.v_full[0, free] == SPIN
    assert np.all(robot.state.v_tree[free] == 0.0)  # the state is not the input
    model = robot.model
    jc = closure_jacobian(model, model.createData(), explicit.q_full[0])
    assert np.linalg.norm(jc @ explicit.v_full[0]) < 1e-12
    spinning(robot)
    implicit = simulate(robot, PDController(ref, kp=20.0, kd=1.0))
    np.testing.assert_array_equal(explicit.v_full, implicit.v_full)
    np.testing.assert_array_equal(explicit.q_full, implicit.q_full)


def test_free_v0_bad_inputs_are_refused(spin_urdf, backend, tmp_path):
    """One finite speed per free joint; a robot without free joints takes none."""
    robot = load(spin_urdf, backend)
    ref = minimum_jerk(np.zeros(2), np.zeros(2), 0.1, space="joint")
    for bad in ([1.0, 2.0], [np.nan], "fast"):
        with pytest.raises(InvalidInputError, match=r"free_speed \(speeds of \['tip1'\]\)"):
            simulate(robot, PDController(ref, kp=1.0, kd=0.1), free_v0=bad)
    fivebar = pinfivebar.load_robot(backend=backend)
    q = fivebar.inverse_kinematics(np.array([0.0, 0.25]))
    with pytest.raises(InvalidInputError, match=r"has none \(Robot.free_joints is empty\)"):
        simulate(fivebar, PDController(minimum_jerk(q, q, 0.1, space="joint"), 1.0, 0.1),
                 free_v0=[1.0])
