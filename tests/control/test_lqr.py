"""LQRController: the tangent-space LQR that follows a tree reference through a type 2 singularity.

Independent references written here: central finite differences of
``pin.constraintDynamics`` (the plant's own loop equations) for the linearisation, finite
differences of the closure frames' gap for the tangent space, and a zero-torque coast of
the bordalba five-bar through a type 2 singularity integrated here by RK4 on
``pin.constraintDynamics`` (not by the planner nor the simulator) for the reference.
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, InvalidInputError, LQRController
from pinfivebar.control.lqr import constrained_linearisation, tangent_basis
from pinfivebar.planning import TreeTrajectory

COAST_DT = 1e-4  # [s] the test's own integration step
KNOT_EVERY = 10  # knots every 1 ms
DURATION = 1.0  # [s]
TAU_PROBE = np.array([0.1, 0.0, -0.05, 0.0])  # tree torques [N m] of the linearisation tests


class ConstrainedDynamics:
    """The loop's dynamics by ``pin.constraintDynamics``, as the Python backend builds it."""

    def __init__(self, model: pin.Model, frame_ids: tuple[int, int]) -> None:
        self.model, self.data = model, model.createData()
        fa, fb = (model.frames[i] for i in frame_ids)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, fa.parentJoint,
                                      fa.placement, fb.parentJoint, fb.placement,
                                      pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        self.cms = pin.StdVec_RigidConstraintModel()
        self.cms.append(cm)
        self.cds = pin.StdVec_RigidConstraintData()
        self.cds.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(1e-14, 1e-14, 1e-12, 20)
        self.frame_ids = frame_ids

    def f(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """x_dot = (v, a) [rad/s, rad/s^2]."""
        nq = self.model.nq
        a = pin.constraintDynamics(self.model, self.data, x[:nq], x[nq:], tau, self.cms,
                                   self.cds, self.prox)
        return np.concatenate([x[nq:], a])

    def rk4(self, x: np.ndarray, tau: np.ndarray, h: float) -> np.ndarray:
        """One classical RK4 step of h [s] under tree torques tau [N m]."""
        k1 = self.f(x, tau)
        k2 = self.f(x + 0.5 * h * k1, tau)
        k3 = self.f(x + 0.5 * h * k2, tau)
        k4 = self.f(x + h * k3, tau)
        return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def gap(self, q: np.ndarray) -> np.ndarray:
        """Planar gap p_a - p_b [m] of the closure frames."""
        pin.framesForwardKinematics(self.model, self.data, q)
        a, b = (self.data.oMf[i].translation[:2] for i in self.frame_ids)
        return a - b


def fd_jacobian(fun, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of fun at x, one column per coordinate."""
    return np.column_stack([(fun(x + eps * e) - fun(x - eps * e)) / (2.0 * eps)
                            for e in np.eye(len(x))])


def distal_sine(q: np.ndarray) -> float:
    """The sine of the angle between the distal links (tree order: motor, passive, x2)."""
    return float(np.sin((q[2] + q[3]) - (q[0] + q[1])))


@pytest.fixture(scope="module")
def urdf(tmp_path_factory):
    """The bordalba five-bar's URDF."""
    return FiveBarGeometry.bordalba().write_urdf(tmp_path_factory.mktemp("lqr") / "b.urdf")


@pytest.fixture(scope="module")
def coast(urdf):
    """A zero-torque coast through a type 2 singularity.

    Returns (times, states, accelerations, singular state, crossing time). From the
    closed state with the endpoint at (0, 0.22) m moving up at 0.5 m/s, by RK4 on
    pin.constraintDynamics at 0.1 ms; the singular state is found by bisection on the
    step from the last sample before the distal links align.
    """
    robot = pinfivebar.load_robot(urdf, backend="python")  # its model and start state only
    dyn = ConstrainedDynamics(robot.model, robot.topology.frame_ids)
    qm = robot.inverse_kinematics(np.array([0.0, 0.22]))
    vm = np.linalg.solve(robot.jacobian(qm), np.array([0.0, 0.5]))
    x = np.concatenate([robot.full_configuration(qm), robot.full_velocity(qm, vm)])
    zero = np.zeros(4)
    states = [x]
    for _ in range(int(round(DURATION / COAST_DT))):
        x = dyn.rk4(x, zero, COAST_DT)
        states.append(x)
    states = np.array(states)
    sines = np.array([distal_sine(s[:4]) for s in states])
    i = int(np.flatnonzero(np.sign(sines[1:]) != np.sign(sines[:-1]))[0])
    lo, hi = 0.0, COAST_DT
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.sign(distal_sine(dyn.rk4(states[i], zero, mid)[:4])) == np.sign(sines[i]):
            lo = mid
        else:
            hi = mid
    singular = dyn.rk4(states[i], zero, lo)
    times = COAST_DT * np.arange(len(states))
    accelerations = np.array([dyn.f(s, zero)[4:] for s in states])
    return times, states, accelerations, singular, (i + lo / COAST_DT) * COAST_DT


def knots(coast, start: int = 0) -> TreeTrajectory:
    """The coast's samples every 1 ms as TreeTrajectory knots (torque: zero)."""
    times, states, accelerations = coast[:3]
    k = np.arange(start, len(times), KNOT_EVERY)
    return TreeTrajectory(times[k] - times[start], states[k, :4], states[k, 4:],
                          accelerations[k], torque=np.zeros((len(k), 2)))


@pytest.fixture(scope="module")
def reference(coast) -> TreeTrajectory:
    """The coast as a tree reference."""
    return knots(coast)


@pytest.fixture(scope="module")
def robot(urdf, backend):
    """The bordalba robot on the test's backend."""
    return pinfivebar.load_robot(urdf, backend=backend)


@pytest.fixture(scope="module")
def dynamics(robot):
    """The test's own constrained dynamics of the robot's tree."""
    return ConstrainedDynamics(robot.model, robot.topology.frame_ids)


def test_coast_crosses_a_type2_singularity(coast, robot):
    """The test's own reference is on the loop and its passive block J_p turns singular."""
    times, states, _, singular, t_cross = coast
    assert 0.4 < t_cross < 0.6
    jp = robot.closure_jacobian(singular[:4])[:, robot.passive_v_idx]
    assert abs(np.linalg.det(jp)) < robot.topology.det_tolerance
    assert np.linalg.matrix_rank(robot.closure_jacobian(singular[:4])) == 2


@pytest.mark.parametrize("where", ["regular", "type 2 singular"])
def test_linearisation_matches_finite_differences(robot, dynamics, coast, where):
    """A and B match central differences of pin.constraintDynamics.

    Relative error < 1e-7 asserted; measured ~3e-10 at the regular point (t = 0.1 s), ~2e-10
    at the singular one.
    """
    states, singular = coast[1], coast[3]
    x = states[1000] if where == "regular" else singular
    big_a, big_b = constrained_linearisation(robot, x[:4], x[4:], TAU_PROBE)
    fd_a = fd_jacobian(lambda y: dynamics.f(y, TAU_PROBE), x)
    e = np.zeros((4, 2))
    e[robot.motor_v_idx, [0, 1]] = 1.0
    fd_b = fd_jacobian(lambda u: dynamics.f(x, TAU_PROBE + e @ u), np.zeros(2))
    assert np.linalg.norm(big_a - fd_a) / np.linalg.norm(fd_a) < 1e-7
    assert np.linalg.norm(big_b - fd_b) / np.linalg.norm(fd_b) < 1e-7


@pytest.mark.parametrize("where", ["regular", "type 2 singular"])
def test_tangent_basis_spans_the_constraints_kernel(robot, dynamics, coast, where):
    """J_c T_q = 0 and d(J_c v)/dx T = 0 (Jacobians by finite differences), T^T T = I."""
    states, singular = coast[1], coast[3]
    x = states[1000] if where == "regular" else singular
    basis = tangent_basis(robot, x[:4], x[4:])
    assert basis.shape == (8, 4)
    np.testing.assert_allclose(basis.T @ basis, np.eye(4), atol=1e-12)
    jc = fd_jacobian(dynamics.gap, x[:4])
    np.testing.assert_allclose(jc @ basis[:4], 0.0, atol=1e-8)
    speed = fd_jacobian(lambda y: fd_jacobian(dynamics.gap, y[:4]) @ y[4:], x, eps=1e-4)
    np.testing.assert_allclose(speed @ basis, 0.0, atol=1e-5)


def test_bases_turn_smoothly_along_the_reference(robot, reference):
    """Bound on the grid, each basis is the previous one projected: steps of O(dt)."""
    controller = LQRController(reference)
    times = np.arange(0.0, DURATION + 1e-12, 1e-3)
    controller.bind(robot, times)
    _, bases = controller.gains
    step = np.linalg.norm(np.diff(bases, axis=0), axis=(1, 2))
    assert step.max() < 0.05
    assert controller.riccati_time > 0.0


def tree_error(result, reference) -> np.ndarray:
    """Largest joint error [rad] of the tree state at each sample."""
    return np.abs(result.q_full - reference.sample(result.t).position).max(axis=1)


def pulse(t0: float):
    """5 N down on the endpoint for 20 ms from t0 [s]."""
    def force(t, x, xd):
        return np.array([0.0, -5.0]) if t0 <= t < t0 + 0.02 else np.zeros(2)
    return force


def test_lqr_follows_the_coast_through_the_singularity(robot, reference, coast):
    """Unperturbed, the tree state stays on the reference (< 1e-6 rad) and crosses with it."""
    result = pinfivebar.simulate(robot, LQRController(reference), dt=1e-3)
    assert result.status == "ok", result.reason
    assert [(c.before, c.after) for c in result.crossings] == [("+", "-")]
    assert abs(result.crossings[0].time - coast[4]) < 2e-3  # the reference's own crossing
    assert tree_error(result, reference).max() < 1e-6


def test_lqr_rejects_a_push_just_before_the_crossing(robot, reference):
    """A 5 N, 20 ms push at 0.48 s is rejected through the crossing.

    Measured max tree error ~1e-4 rad, peak ~0.1 N m; without feedback the push leaves the
    reference by far more.
    """
    result = pinfivebar.simulate(robot, LQRController(reference), dt=1e-3,
                                 endpoint_force=pulse(0.48))
    assert result.status == "ok", result.reason
    assert [(c.before, c.after) for c in result.crossings] == [("+", "-")]
    error = tree_error(result, reference)
    assert error.max() < 1e-3
    assert error[-1] < 1e-5
    assert np.abs(result.tau).max() < 0.5  # well inside the 1.4 N m motors
    free = pinfivebar.simulate(robot, pinfivebar.PDController(reference, 0.0, 0.0), dt=1e-3,
                               endpoint_force=pulse(0.48), max_error=10.0)
    assert tree_error(free, reference).max() > 20.0 * error.max()


def test_computed_torque_at_the_singular_configuration_diverges(robot, dynamics, coast):
    """Computed torque cannot invert H at the singularity; the LQR runs from there.

    A reference starting at the singular state ends 'diverged' at its first tick with the
    singularity error under computed torque. The LQR runs it and rejects a push
    (unpushed, its commands are ~1e-12 N m of round-off, which the simulator's
    oscillation check reads as 'unstable').
    """
    times, states, accelerations, singular = coast[:4]
    i = int(np.searchsorted(times, coast[4]))
    k = np.arange(i, len(times), KNOT_EVERY)
    ref = TreeTrajectory(np.r_[0.0, times[k] - coast[4]],
                         np.vstack([singular[:4], states[k, :4]]),
                         np.vstack([singular[4:], states[k, 4:]]),
                         np.vstack([dynamics.f(singular, np.zeros(4))[4:], accelerations[k]]),
                         torque=np.zeros((len(k) + 1, 2)))
    result = pinfivebar.simulate(robot, pinfivebar.ComputedTorqueController(ref, 400.0, 40.0),
                                 dt=1e-3, duration=0.2)
    assert result.status == "diverged"
    assert result.diverged_at == 0.0
    assert "singular" in result.reason.lower()
    # The push as a wrench on the tip frame (J_frame^T w in tree coordinates): the
    # endpoint_force's motor Jacobian J(q) itself needs J_p^-1, singular here.
    def push(t, p, pdot):
        return np.r_[0.0, -5.0, 0.0, 0.0, 0.0, 0.0] if 0.02 <= t < 0.04 else np.zeros(6)
    lqr = pinfivebar.simulate(robot, LQRController(ref), dt=1e-3, duration=0.2,
                              endpoint_force=push, force_frame=robot.closure_frames[0])
    assert lqr.status == "ok", lqr.reason
    assert tree_error(lqr, ref).max() < 1e-3
    assert tree_error(lqr, ref)[-1] < 1e-5


def test_computed_torque_on_the_1ms_grid_misses_the_singularity(robot, reference):
    """Reported as it is: computed torque runs the unperturbed coast 'ok' on a 1 ms grid.

    No tick lands within the type 2 tolerance of the crossing (|det J_p| >= 3e-5 at the
    ticks), so its H stays invertible there and the coast needs no torque.
    """
    result = pinfivebar.simulate(robot, pinfivebar.ComputedTorqueController(reference, 400.0,
                                                                            40.0), dt=1e-3)
    dets = [abs(np.linalg.det(robot.closure_jacobian(q)[:, robot.passive_v_idx]))
            for q in reference.sample(result.t).position]
    assert min(dets) > robot.topology.det_tolerance
    assert result.status == "ok"


def test_bad_inputs_are_refused(robot, reference):
    """Non-tree references, malformed or non-definite weights and torque() are refused."""
    joint = pinfivebar.minimum_jerk(np.zeros(2), np.ones(2), 1.0, space="joint")
    with pytest.raises(InvalidInputError, match=re.escape(
            "LQRController needs a tree-space reference (space 'tree', e.g. a "
            "planning.TreeTrajectory: every joint's angle, passive ones included), got space "
            "'joint'; valid: 'tree'")):
        LQRController(joint)
    with pytest.raises(InvalidInputError, match="R must be positive definite, got eigenvalues"):
        LQRController(reference, R=np.array([1.0, -1.0]))
    with pytest.raises(InvalidInputError, match="R must be positive definite"):
        LQRController(reference, R=0.0)
    with pytest.raises(InvalidInputError, match=re.escape(
            "Q must be a scalar, a diagonal of shape (8,) or a matrix of shape (8, 8), got "
            "shape (3,)")):
        LQRController(reference, Q=np.ones(3)).bind(robot, np.array([0.0, 1e-3]))
    with pytest.raises(InvalidInputError, match="R must be a scalar, a diagonal of shape"):
        LQRController(reference, R=np.eye(3)).bind(robot, np.array([0.0, 1e-3]))
    with pytest.raises(InvalidInputError, match="Q must be positive semi-definite"):
        LQRController(reference, Q=-1.0).bind(robot, np.array([0.0, 1e-3]))
    with pytest.raises(InvalidInputError, match="Q must be a scalar, a diagonal vector"):
        LQRController(reference, Q="big")
    controller = LQRController(reference)
    with pytest.raises(InvalidInputError, match=re.escape(
            "call tree_torque(t, q_tree, v_tree)")):
        controller.torque(0.0, np.zeros(2), np.zeros(2))
    assert controller.reads_tree_state and controller.tracks
