"""singularity_crossing: a five-bar from one assembly mode to the other, consistently.

References, none from the planner's own numbers:

- the dynamic consistency condition at the crossing (Briot & Arakelian, IJRR 2008),
  ``n^T (M_p a + b_p) = 0`` with ``n`` spanning ker J_p, evaluated with ``pin.crba``,
  ``pin.rnea`` and the closure frames' Jacobians written here, at the crossing time found
  by the sign change of the distal links' cross product on densely sampled ``sample(t)``;
  and the same residual of a naive crossing (a minimum-jerk motor path out to the
  singularity and back, its passive angles from the closed-form geometry here);
- the inverse-dynamics torques of the sampled motion, least squares on
  ``[E, J_c^T] [u; lambda] = M a + b``, against the torque limit and the plan's torques;
- the loop closure at the knots (Pinocchio's frame placements);
- an open-loop simulation under the plan's feed-forward alone, which must cross once.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

import pinfivebar as pf
from pinfivebar import FiveBarGeometry
from pinfivebar.exceptions import InvalidInputError, PlanningError
from pinfivebar.model.legs import ARRAYS
from pinfivebar.planning import TreeTrajectory, singularity_crossing

#: Motor angles (q_L, q_R) [rad] of the out-and-back example, and its duration [s].
MOTORS = (1.9, 1.1)
DURATION = 0.6
LIMIT = 1.4  # the bordalba motors' [N m]


@pytest.fixture(scope="module")
def bordalba(tmp_path_factory, backend) -> pf.Robot:
    """Bordalba's five-bar, lying flat, on the backend under test."""
    urdf = FiveBarGeometry.bordalba().write_urdf(tmp_path_factory.mktemp("b") / "b.urdf")
    return pf.load_robot(urdf, backend=backend)


@pytest.fixture(scope="module")
def endpoints(bordalba):
    """The start (assembly mode '+') and goal ('-') at the same motor angles."""
    q = np.array(MOTORS)
    return (bordalba.with_modes(assembly_mode="+").full_configuration(q),
            bordalba.with_modes(assembly_mode="-").full_configuration(q))


@pytest.fixture(scope="module")
def plan(bordalba, endpoints) -> TreeTrajectory:
    """One planned crossing per backend."""
    return singularity_crossing(bordalba, *endpoints, DURATION)


# ----------------------------------------------------------------- references
def closure_jacobian(robot, data, q) -> np.ndarray:
    """d(p_a - p_b)/dq (x, y rows) of the two closure frames, from Pinocchio [m/rad]."""
    fa, fb = robot.topology.frame_ids
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return (pin.getFrameJacobian(robot.model, data, fa, lwa)[:2]
            - pin.getFrameJacobian(robot.model, data, fb, lwa)[:2])


def dynamics_terms(robot, data, q, v, a):
    """M a (nv,), b (nv,) [N m] and J_c (2, nv) at a tree state."""
    mass = pin.crba(robot.model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pin.rnea(robot.model, data, q, v, np.zeros(robot.model.nv))
    return mass @ a, bias, closure_jacobian(robot, data, q)


def consistency(robot, q, v, a) -> tuple[float, float]:
    """|n^T (M_p a + b_p)| and |M_p a| + |b_p| [N m] (n spanning ker J_p)."""
    data = robot.model.createData()
    ma, bias, jc = dynamics_terms(robot, data, q, v, a)
    p = np.asarray(robot.passive_v_idx)
    n = np.linalg.svd(jc[:, p])[2][-1]
    return float(abs(n @ (ma[p] + bias[p]))), float(np.linalg.norm(ma[p]) + np.linalg.norm(bias[p]))


def id_torques(robot, q, v, a) -> np.ndarray:
    """Least-squares motor torques of [E, J_c^T] [u; lambda] = M a + b [N m], (N, n)."""
    data = robot.model.createData()
    n = robot.n_motors
    e = np.zeros((robot.model.nv, n))
    e[np.asarray(robot.motor_v_idx), np.arange(n)] = 1.0
    out = []
    for qk, vk, ak in zip(q, v, a, strict=True):
        ma, bias, jc = dynamics_terms(robot, data, qk, vk, ak)
        out.append(np.linalg.lstsq(np.hstack([e, jc.T]), ma + bias, rcond=None)[0][:n])
    return np.array(out)


def distal_sine(robot, q) -> np.ndarray:
    """The assembly sign's sine of a tree path (N, nq) (Legs.distal_cross)."""
    return robot.legs.distal_cross(q[:, robot.motor_v_idx], q[:, robot.passive_v_idx], ARRAYS)


def crossing_times(robot, trajectory, samples: int = 60001) -> np.ndarray:
    """Times [s] where the sampled distal sine changes sign (linear between samples)."""
    t = np.linspace(trajectory.start_time, trajectory.end_time, samples)
    s = distal_sine(robot, trajectory.sample(t).position)
    k = np.flatnonzero(np.sign(s[1:]) != np.sign(s[:-1]))
    return t[k] + s[k] / (s[k] - s[k + 1]) * (t[k + 1] - t[k])


def naive_crossing(geometry: FiveBarGeometry, duration: float):
    """A minimum-jerk motor path out to the singularity and back, and its tree path.

    The motors turn apart along (+1, -1) until the elbows are as far apart as the two
    distal links are long (the distal links aligned), with a minimum-jerk profile
    out and back; the passive angles follow from the closed-form geometry, in mode '+'
    before the midpoint and '-' after it. Returns ``tree(t) -> (nq,)`` in the joint order
    (motor_left, passive_left, motor_right, passive_right).
    """
    h = geometry.base_separation / 2.0
    l1, l2 = geometry.proximal_left.length, geometry.distal_left.length
    r1, r2 = geometry.proximal_right.length, geometry.distal_right.length
    motors = (np.array([-h, 0.0]), np.array([h, 0.0]))

    def elbows(q):
        return (motors[0] + l1 * np.array([math.cos(q[0]), math.sin(q[0])]),
                motors[1] + r1 * np.array([math.cos(q[1]), math.sin(q[1])]))

    def gap(s):
        el, er = elbows(np.array(MOTORS) + s * np.array([1.0, -1.0]))
        return float(np.linalg.norm(er - el) - (l2 + r2))

    s_star = brentq(gap, 0.0, 0.5, xtol=1e-15)

    def tree(t):
        x = 2.0 * t / duration if t <= duration / 2 else 2.0 - 2.0 * t / duration
        sigma = 10 * x**3 - 15 * x**4 + 6 * x**5
        q = np.array(MOTORS) + s_star * sigma * np.array([1.0, -1.0])
        el, er = elbows(q)
        d = er - el
        dist = np.linalg.norm(d)
        cos_t = min(1.0, (l2**2 + dist**2 - r2**2) / (2.0 * l2 * dist))
        side = 1.0 if t <= duration / 2 else -1.0
        phi = math.atan2(d[1], d[0]) + side * math.acos(cos_t)
        p = el + l2 * np.array([math.cos(phi), math.sin(phi)])
        phi_r = math.atan2(p[1] - er[1], p[0] - er[0])
        return np.array([q[0], phi - q[0], q[1], phi_r - q[1]])

    return tree


# ----------------------------------------------------------------- the tests
def test_consistent_at_the_crossing_and_a_naive_crossing_is_not(bordalba, plan):
    """|n^T (M_p a + b_p)| < 1e-4 (|M_p a| + |b_p|) at the plan's crossing, > 0.1 naive.

    Measured: 5e-17 N m of 5.5e-4 N m for the plan (the crossing is a knot, where the
    collocation holds the dynamics), 4.2e-5 N m of 4.2e-5 N m (all of it) for the naive
    minimum-jerk motor path.
    """
    times = crossing_times(bordalba, plan)
    assert len(times) == 1
    t_star = float(times[0])
    sample = plan.sample(t_star)
    residual, scale = consistency(bordalba, sample.position, sample.velocity, sample.acceleration)
    assert scale > 0.0
    print(f"\nplan: t* = {t_star:.6f} s, residual {residual:.3g} N m of {scale:.3g} N m")
    assert residual < 1e-4 * scale

    tree = naive_crossing(FiveBarGeometry.bordalba(), DURATION)
    t0, dt = DURATION / 2, 1e-4
    q = tree(t0)
    v = (tree(t0 + dt) - tree(t0 - dt)) / (2 * dt)
    a = (tree(t0 + dt) - 2 * q + tree(t0 - dt)) / dt**2
    assert bordalba.closure_residual(q) < 1e-9
    naive, naive_scale = consistency(bordalba, q, v, a)
    print(f"naive: residual {naive:.3g} N m of {naive_scale:.3g} N m")
    assert naive > 0.1 * naive_scale
    assert naive / naive_scale > 1e3 * residual / scale


def test_inverse_dynamics_torques_are_bounded_through_the_crossing(bordalba, plan):
    """Least-squares torques within the limit + 2 %, equal to the plan's at the knots.

    Sampled every 0.5 ms and 10 us to 1 ms either side of the crossing; measured peak
    0.60 N m (the plan's knots: 0.58 N m).
    """
    t_star = float(crossing_times(bordalba, plan)[0])
    near = t_star + np.array([-1e-3, -1e-4, -1e-5, 1e-5, 1e-4, 1e-3])
    t = np.sort(np.concatenate([np.linspace(0.0, DURATION, 1201), near]))
    s = plan.sample(t)
    tau = id_torques(bordalba, s.position, s.velocity, s.acceleration)
    peak = float(np.max(np.abs(tau)))
    print(f"\npeak least-squares torque {peak:.4f} N m (limit {LIMIT})")
    assert peak <= 1.02 * LIMIT
    knots = plan.sample(plan.times)
    at_knots = id_torques(bordalba, knots.position, knots.velocity, knots.acceleration)
    # At the crossing knot [E, J_c^T] is singular: the motion fixes the torques only up to
    # an internal force of the aligned links, so there the plan's torques must leave a
    # residual M a + b - E u that a closure force J_c^T lambda balances.
    mid = int(np.argmin(np.abs(plan.times - t_star)))
    assert abs(plan.times[mid] - t_star) < 1e-6
    others = np.arange(len(plan.times)) != mid
    np.testing.assert_allclose(at_knots[others], plan.torque[others], atol=1e-6)
    ma, bias, jc = dynamics_terms(bordalba, bordalba.model.createData(), knots.position[mid],
                                  knots.velocity[mid], knots.acceleration[mid])
    rest = ma + bias
    rest[np.asarray(bordalba.motor_v_idx)] -= plan.torque[mid]
    lam = np.linalg.lstsq(jc.T, rest, rcond=None)[0]
    assert np.linalg.norm(jc.T @ lam - rest) < 1e-6


def test_knots_closed_at_rest_from_start_to_goal_across_modes(bordalba, endpoints, plan):
    """Closure <= 1e-9 m at every knot, v = a = 0 at both ends, modes '+' then '-'."""
    start, goal = endpoints
    model, data = bordalba.model, bordalba.model.createData()
    fa, fb = bordalba.topology.frame_ids
    for q in plan.q:
        pin.framesForwardKinematics(model, data, q)
        assert np.linalg.norm(data.oMf[fa].translation - data.oMf[fb].translation) <= 1e-9
    np.testing.assert_allclose(plan.q[0], start, atol=1e-12)
    np.testing.assert_allclose(plan.q[-1], goal, atol=1e-12)
    for k in (0, -1):
        np.testing.assert_array_equal(plan.v[k], 0.0)
        np.testing.assert_array_equal(plan.a[k], 0.0)
    sine = distal_sine(bordalba, plan.q[[0, -1]])
    assert sine[0] > 0 > sine[1]
    assert np.all(np.abs(plan.torque) <= LIMIT + 1e-9)
    report = plan.report
    assert report is not None and report.constraint_violation <= 1e-9
    print(f"\n{report}")


class Feedforward(pf.Controller):
    """The plan's feed-forward torques alone, no feedback."""

    name = "feedforward"
    uses_model = False

    def torque(self, t, q, v):  # noqa: D102
        return self.reference.feedforward(t)


def test_open_loop_feedforward_crosses_once_and_follows_the_plan_at_first(bordalba, plan):
    """One crossing, within 2 ms of the plan's; within 2 mrad of the plan over 40 %.

    Open loop the motion drifts from the plan (the feed-forward is linear between knots
    and held over each 1 ms step); measured: 1.2 mrad over the first 40 % and overall,
    the crossing 0.4 ms late.
    """
    result = pf.simulate(bordalba, Feedforward(plan, 0.0, 0.0), duration=DURATION, dt=1e-3)
    assert len(result.crossings) == 1, result.crossings
    crossing = result.crossings[0]
    assert (crossing.before, crossing.after) == ("+", "-")
    early = result.t <= 0.4 * DURATION
    drift = np.max(np.abs(result.q_full[early] - plan.sample(result.t[early]).position))
    total = np.max(np.abs(result.q_full - plan.sample(result.t).position))
    print(f"\nopen loop: crossing {crossing}, drift {drift:.3g} rad over the first 40 %, "
          f"{total:.3g} rad overall")
    assert drift < 2e-3
    assert total < 1e-2
    t_star = float(crossing_times(bordalba, plan)[0])
    assert abs(crossing.time - t_star) < 2e-3


def test_lqr_tracks_the_plan_through_the_crossing_and_computed_torque_cannot(bordalba, plan):
    """LQR: on the plan (< 1e-4 rad) with its inverse-dynamics torques; CT: H singular.

    The LQR's torques are compared with the least-squares inverse dynamics of the plan at
    the run's samples (not the plan's own torques); measured 2e-5 rad, torques within
    0.013 N m of them 20 ms or more from the crossing, peak 0.576 N m. Computed torque
    inverts H, singular at the crossing: next to it the torque it commands reaches
    1.5e4 N m, the motors clip it and it leaves the plan 30 times farther (6e-4 rad).
    """
    lqr = pf.simulate(bordalba, pf.LQRController(plan), dt=1e-3)
    assert lqr.status == "ok", lqr.reason
    t_star = float(crossing_times(bordalba, plan)[0])
    assert [(c.before, c.after) for c in lqr.crossings] == [("+", "-")]
    assert abs(lqr.crossings[0].time - t_star) < 2e-3
    s = plan.sample(lqr.t)
    error = np.abs(lqr.q_full - s.position).max()
    tau = id_torques(bordalba, s.position, s.velocity, s.acceleration)
    # [E, J_c^T] is singular at the crossing: there the least-squares torques of the
    # interpolated motion are ill-conditioned (0.06 N m off the knots' 2 ms away).
    away = np.abs(lqr.t - t_star) > 0.02
    mismatch = np.abs(lqr.tau[away] - tau[away]).max()
    print(f"\nLQR: tree error {error:.3g} rad, peak {np.abs(lqr.tau).max():.3f} N m, "
          f"{mismatch:.3g} N m from the inverse dynamics")
    assert error < 1e-4
    assert mismatch < 0.03
    assert np.abs(lqr.tau).max() <= 1.05 * np.abs(tau).max() <= LIMIT

    ct = pf.simulate(bordalba, pf.ComputedTorqueController(plan, 400.0, 40.0), dt=1e-3)
    assert len(ct.crossings) == 1
    commanded = np.abs(ct.tau_commanded).max(axis=1)
    print(f"computed torque: commanded up to {commanded.max():.3g} N m, tree error "
          f"{np.abs(ct.q_full - s.position).max():.3g} rad")
    assert commanded.max() > 100.0 * LIMIT
    assert abs(ct.t[np.argmax(commanded)] - t_star) < 0.02
    assert np.abs(ct.tau).max() <= LIMIT + 1e-12
    assert np.abs(ct.q_full - s.position).max() > 10.0 * error


def test_a_failed_solve_raises_planning_error(bordalba, endpoints):
    """Too few iterations: PlanningError with the solver's message and the violation."""
    with pytest.raises(PlanningError, match=r"failed after 3 iterations: .*largest "
                                            r"constraint violation") as info:
        singularity_crossing(bordalba, *endpoints, DURATION, max_iterations=3)
    assert info.value.violation > 1e-9


def test_bad_inputs_are_refused(bordalba, endpoints):
    """Same-mode pairs, off-loop configurations, bad durations, serial robots."""
    start, goal = endpoints
    other = bordalba.with_modes(assembly_mode="+").full_configuration(np.array([1.8, 1.2]))
    with pytest.raises(InvalidInputError, match="different assembly modes"):
        singularity_crossing(bordalba, start, other, DURATION)
    off = start + np.array([0.0, 0.01, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="goal is not on the loop"):
        singularity_crossing(bordalba, start, off, DURATION)
    with pytest.raises(InvalidInputError, match=r"shape \(4,\)"):
        singularity_crossing(bordalba, start[:3], goal, DURATION)
    for duration in (0.0, -1.0, float("nan")):
        with pytest.raises(InvalidInputError, match="duration"):
            singularity_crossing(bordalba, start, goal, duration)
    with pytest.raises(InvalidInputError, match="knots must be an odd integer >= 9"):
        singularity_crossing(bordalba, start, goal, DURATION, knots=20)
    with pytest.raises(InvalidInputError, match="torque_limit must be > 0"):
        singularity_crossing(bordalba, start, goal, DURATION, torque_limit=-1.0)


def test_a_serial_robot_is_refused(bordalba, endpoints, tmp_path):
    """A URDF without its sidecar is a serial tree: no loop, no modes to cross between."""
    alone = tmp_path / "alone" / "b.urdf"
    alone.parent.mkdir()
    shutil.copy(bordalba.source, alone)
    with pytest.warns(UserWarning, match="has no sidecar"):
        serial = pf.load_robot(alone, backend=bordalba.backend)
    assert not serial.is_closed
    with pytest.raises(InvalidInputError, match="needs a five-bar .* is a serial tree"):
        singularity_crossing(serial, *endpoints, DURATION)


def test_collocation_jacobians_equal_finite_differences(bordalba, endpoints, rng):
    """The constraints' sparse Jacobian and the cost's gradient and Hessian, at 9 knots."""
    from pinfivebar.planning.crossing import _initial_guess, _Problem

    problem = _Problem(bordalba, *endpoints, DURATION, 9, np.full(2, LIMIT))
    z = problem.pack(_initial_guess(problem, *endpoints))
    z = z + 1e-2 * rng.standard_normal(z.shape)
    jac = problem.constraints(z)[1].toarray()
    eps = 1e-6
    steps = np.eye(len(z)) * eps
    fd = np.array([(problem.constraints(z + e, False)[0] - problem.constraints(z - e, False)[0])
                   / (2 * eps) for e in steps]).T
    np.testing.assert_allclose(jac, fd, atol=1e-7 * np.max(np.abs(jac)))
    grad = problem.cost(z)[1]
    fd_grad = np.array([(problem.cost(z + e)[0] - problem.cost(z - e)[0]) / (2 * eps)
                        for e in steps])
    np.testing.assert_allclose(grad, fd_grad, atol=1e-6 * np.max(np.abs(grad)))
    fd_hess = np.array([(problem.cost(z + e)[1] - problem.cost(z - e)[1]) / (2 * eps)
                        for e in steps])
    hess = problem.cost_hessian().toarray()
    np.testing.assert_allclose(hess, fd_hess, atol=1e-6 * np.max(np.abs(hess)))
