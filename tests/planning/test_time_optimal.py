"""Time-optimal retiming (planning.time_optimal) against independent references.

- The duration of the tutorial reach against a linear program over s_dot^2 on a fine
  grid, built from the tutorial's handwritten model (alpha, beta, gamma and its IK).
- The torques of the returned motion at 1 kHz and at random instants, computed by the
  controllers' own path mapping (reference_samples) and Robot.motor_torque: within the
  limits everywhere, and at the limit somewhere (the motion is bang-bang).
- Friction, speed limits, payload, stops, boundary speeds and bad input.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.sparse import coo_matrix

import pinfivebar
from pinfivebar import ComputedTorqueController, FiveBarGeometry, MotorModel, simulate
from pinfivebar.control.controllers import reference_samples
from pinfivebar.exceptions import InfeasibleError, InvalidInputError
from pinfivebar.planning import Path
from pinfivebar.planning.time_optimal import TimedPath, time_optimal

START, GOAL = np.array([0.273, 0.273]), np.array([0.073, 0.173])
LIMIT = 0.5  # [N m] per motor


def _needed_torque(robot, timed: TimedPath, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|tau| and |v| along the timed path, through the controllers' mapping and motor_torque."""
    ref = reference_samples(robot, timed, times)
    tau = np.array([robot.motor_torque(q, v, a) for q, v, a in zip(ref.q, ref.v, ref.a,
                                                                     strict=True)])
    return np.abs(tau), np.abs(ref.v)


def _lp_duration(model, start, goal, limit, n=1500):
    """Time-optimal duration of a straight reach by a linear program (the tutorial's model).

    Variables x_i = s_dot^2 at n + 1 points of the arc length s; u_i = (x_{i+1} - x_i) / 2 ds
    on each interval; |a u_i + b x_i| <= limit at both ends of each interval (toppra's
    interpolation scheme, written here again); x_0 = x_n = 0; maximise sum x (the
    maximal profile dominates every feasible one, so it maximises the sum).
    """
    length = float(np.linalg.norm(goal - start))
    direction = (goal - start) / length
    s = np.linspace(0.0, length, n + 1)
    ds = s[1] - s[0]
    a_rows, b_rows = [], []
    for si in s:
        q = model.inverse_kinematics(start + si * direction)
        jac = model.jacobian(q)
        dq = np.linalg.solve(jac, direction)
        ddq = np.linalg.solve(jac, -model.jacobian_derivative(q, dq) @ dq)
        h = model.mass_matrix(q)
        a_rows.append(h @ dq)
        b_rows.append(h @ ddq + model.coriolis_forces(q, dq))
    a, b = np.array(a_rows), np.array(b_rows)
    rows, cols, vals, rhs = [], [], [], []
    r = 0
    for i in range(n):
        for point in (i, i + 1):  # the interval's torque at both of its ends
            for k in range(2):
                for sign in (1.0, -1.0):
                    # sign * (a u_i + b x_point) <= limit, u_i = (x_{i+1} - x_i) / (2 ds)
                    entries = {i: -a[point, k] / (2 * ds), i + 1: a[point, k] / (2 * ds)}
                    entries[point] += b[point, k]
                    for col, val in entries.items():
                        rows.append(r)
                        cols.append(col)
                        vals.append(sign * val)
                    rhs.append(limit)
                    r += 1
    matrix = coo_matrix((vals, (rows, cols)), shape=(r, n + 1)).tocsr()
    bounds = [(0.0, 0.0)] + [(0.0, None)] * (n - 1) + [(0.0, 0.0)]
    res = linprog(-np.ones(n + 1), A_ub=matrix, b_ub=np.array(rhs), bounds=bounds,
                  method="highs")
    assert res.status == 0, res.message
    sd = np.sqrt(np.maximum(res.x, 0.0))
    return float(np.sum(2 * ds / (sd[:-1] + sd[1:])))


def test_duration_against_a_linear_program_on_the_analytic_model(tutorial_robot,
                                                                  tutorial_model):
    reference = _lp_duration(tutorial_model, START, GOAL, LIMIT)
    # The interpolation scheme is conservative by O(1 / grid): it converges from above.
    fine = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT, grid=400)
    assert reference * 0.999 <= fine.duration <= reference * 1.005, (fine.duration, reference)
    coarse = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT)
    assert fine.duration <= coarse.duration <= reference * 1.02, (coarse.duration, reference)


def test_torques_within_limits_at_1khz_and_anywhere(tutorial_robot, rng):
    timed = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT)
    times = np.concatenate([np.arange(timed.start_time, timed.end_time, 1e-3),
                            rng.uniform(timed.start_time, timed.end_time, 300)])
    tau, _ = _needed_torque(tutorial_robot, timed, np.sort(times))
    assert tau.max() <= LIMIT * (1 + 1e-6)
    assert tau.max() >= 0.98 * LIMIT  # time-optimal: a motor is at its limit
    # At rest at both ends, at the path's ends.
    start, goal = timed.sample(timed.start_time), timed.sample(timed.end_time)
    np.testing.assert_allclose(start.position, START, atol=1e-12)
    np.testing.assert_allclose(goal.position, GOAL, atol=1e-12)
    assert np.allclose(start.velocity, 0.0) and np.allclose(goal.velocity, 0.0)


def test_samples_are_consistent_derivatives(tutorial_robot):
    timed = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT)
    t = np.linspace(timed.start_time + 0.01, timed.end_time - 0.01, 57)
    h = 1e-6
    plus, minus, mid = timed.sample(t + h), timed.sample(t - h), timed.sample(t)
    np.testing.assert_allclose((plus.position - minus.position) / (2 * h), mid.velocity,
                               atol=1e-6)
    # The acceleration jumps at grid points: compare away from them, one-sided.
    np.testing.assert_allclose((timed.sample(t + h).velocity - mid.velocity) / h,
                               timed.sample(t + h / 2).acceleration, atol=2e-3)


def test_speed_limit_is_met_and_reached(tutorial_robot):
    timed = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT,
                         speed_limit=1.0)
    times = np.arange(timed.start_time, timed.end_time, 1e-3)
    _, speed = _needed_torque(tutorial_robot, timed, times)
    assert speed.max() <= 1.0 + 1e-6
    assert speed.max() >= 0.99
    free = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT)
    assert timed.duration > free.duration


def test_friction_is_included(tutorial_robot, tutorial_urdf, backend):
    motor = MotorModel(viscous_friction=0.05, coulomb_friction=0.05)
    robot = tutorial_robot.with_motors(motor)
    timed = time_optimal(robot, Path.line(START, GOAL), torque_limit=LIMIT)
    times = np.arange(timed.start_time, timed.end_time, 1e-3)
    tau, _ = _needed_torque(robot, timed, times[1:])  # motor_torque: sliding state
    assert tau.max() <= LIMIT * (1 + 1e-6)
    assert tau.max() >= 0.95 * LIMIT
    free = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT)
    assert timed.duration > free.duration * 1.05


def test_payload_slows_the_motion_and_is_the_robots(tutorial_robot):
    path = Path.line(START, GOAL)
    free = time_optimal(tutorial_robot, path, torque_limit=LIMIT)
    loaded = time_optimal(tutorial_robot, path, torque_limit=LIMIT, payload=0.5)
    assert loaded.duration > free.duration * 1.05
    robot = tutorial_robot.with_payload(0.5)
    same = time_optimal(robot, path, torque_limit=LIMIT)
    assert same.duration == pytest.approx(loaded.duration, rel=1e-12)
    tau, _ = _needed_torque(robot, loaded, np.arange(0.0, loaded.end_time, 1e-3))
    assert tau.max() <= LIMIT * (1 + 1e-6)


def test_stops_and_blends(tutorial_robot):
    corner = np.array([0.273, 0.173])
    stopped = time_optimal(tutorial_robot, Path.through([START, corner, GOAL]),
                           torque_limit=LIMIT)
    blended = time_optimal(tutorial_robot, Path.through([START, corner, GOAL], blend=0.03),
                           torque_limit=LIMIT)
    # At the unblended corner the motion is at rest; a blend is faster.
    i = int(np.argmin(np.abs(stopped.s - 0.1)))
    assert stopped.s[i] == pytest.approx(0.1, abs=1e-12) and stopped.speed[i] == 0.0
    assert blended.duration < stopped.duration
    assert np.all(blended.speed[1:-1] > 0)
    for timed in (stopped, blended):
        tau, _ = _needed_torque(tutorial_robot, timed,
                                np.arange(timed.start_time, timed.end_time, 1e-3))
        assert tau.max() <= LIMIT * (1 + 1e-6)


def test_boundary_speeds_and_start_time(tutorial_robot):
    path = Path.line(START, GOAL)
    timed = time_optimal(tutorial_robot, path, torque_limit=LIMIT, start_speed=0.05,
                         start_time=1.5)
    assert timed.start_time == 1.5
    assert timed.speed[0] == pytest.approx(0.05, rel=1e-6)
    assert timed.speed[-1] == pytest.approx(0.0, abs=1e-9)
    assert timed.shifted(0.0).duration == pytest.approx(timed.duration)


def test_joint_space_path(tutorial_robot):
    q0, q1 = tutorial_robot.inverse_kinematics(START), tutorial_robot.inverse_kinematics(GOAL)
    timed = time_optimal(tutorial_robot, Path.line(q0, q1, space="joint"), torque_limit=LIMIT)
    assert timed.space == "joint"
    tau, _ = _needed_torque(tutorial_robot, timed,
                            np.arange(timed.start_time, timed.end_time, 1e-3))
    assert LIMIT * 0.98 <= tau.max() <= LIMIT * (1 + 1e-6)


def test_computed_torque_tracks_within_a_10_percent_larger_limit(tutorial_urdf, backend):
    robot = pinfivebar.load_robot(tutorial_urdf, backend=backend)
    timed = time_optimal(robot, Path.line(START, GOAL), torque_limit=LIMIT)
    controller = ComputedTorqueController(timed, kp=400.0, kd=40.0)
    result = simulate(robot, controller, torque_limit=1.1 * LIMIT,
                      duration=timed.duration + 0.2)
    assert result.status == "ok", result.reason
    assert result.tracking_error().max < 1e-3
    assert np.abs(result.tau).max() <= 1.1 * LIMIT + 1e-12


def test_gravity_beyond_the_limit_is_infeasible(tmp_path, backend):
    urdf = FiveBarGeometry.vertical().write_urdf(tmp_path / "vertical.urdf")
    robot = pinfivebar.load_robot(urdf, backend=backend)
    path = Path.line([-0.05, 0.25], [0.05, 0.25])
    with pytest.raises(InfeasibleError, match="gravity"):
        time_optimal(robot, path, torque_limit=0.01)
    timed = time_optimal(robot, path, torque_limit=3.0)
    tau, _ = _needed_torque(robot, timed, np.arange(timed.start_time, timed.end_time, 1e-3))
    assert tau.max() <= 3.0 * (1 + 1e-6)


@pytest.mark.parametrize("kwargs, match", [
    ({"torque_limit": -1.0}, "torque_limit"),
    ({"torque_limit": [0.5]}, "torque_limit"),
    ({"speed_limit": 0.0}, "speed_limit"),
    ({"grid": 3}, "grid"),
    ({"start_speed": -0.1}, "start_speed"),
    ({"payload": -1.0}, "payload"),
    ({"acceleration_limit": "x"}, "acceleration_limit"),
])
def test_bad_input(tutorial_robot, kwargs, match):
    args = {"torque_limit": LIMIT, **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        time_optimal(tutorial_robot, Path.line(START, GOAL), **args)


def test_no_limit_and_wrong_path(tutorial_robot):
    with pytest.raises(InvalidInputError, match="finite torque, speed or acceleration"):
        time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=np.inf,
                     speed_limit=np.inf)
    with pytest.raises(InvalidInputError, match="planning.Path"):
        time_optimal(tutorial_robot, [START, GOAL], torque_limit=LIMIT)
    with pytest.raises(InvalidInputError, match="3 coordinates|2 coordinates"):
        time_optimal(tutorial_robot, Path.line([0, 0, 0], [1, 1, 1], space="joint"),
                     torque_limit=LIMIT)


def test_acceleration_limit(tutorial_robot):
    timed = time_optimal(tutorial_robot, Path.line(START, GOAL), torque_limit=LIMIT,
                         acceleration_limit=0.5)
    t = np.arange(timed.start_time, timed.end_time, 1e-3)
    acc = timed.sample(t).acceleration
    assert np.abs(acc).max() <= 0.5 * (1 + 1e-6)
    assert np.abs(acc).max() >= 0.49
