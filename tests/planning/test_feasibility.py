"""``check_feasible`` against a brute-force check written here.

The oracle samples a minimum-jerk reach of the tutorial robot itself (the profile
10 w^3 - 15 w^4 + 6 w^5 written out, the tutorial's closed-form IK and Jacobians) at
1 kHz and evaluates ``robot.inverse_dynamics + robot.friction_torque`` at each sample:

- the verdict agrees with it over a grid of durations, with and without geared motors
  with friction, and the peak ratios are its peak ratios;
- the duration factor k is the smallest that fits: the reach retimed by k fits, by
  k (1 - 1e-5) and by 0.99 k it does not;
- a speed limit gives the closed-form factor 1.875 |D| / (T v_max);
- gravity alone above the limit (a vertical robot) gives an infinite factor;
- bad limits and rates are refused with the value in the message.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from tutorial_formulas import L, analytic_ik, analytic_jacobian, start_angles

import pinfivebar
from pinfivebar import FiveBarGeometry, InvalidInputError, MotorModel, minimum_jerk
from pinfivebar.planning.feasibility import Feasibility, check_feasible

START = np.array([0.273, 0.273])  # the tutorial's reach [m]
DISPLACEMENT = np.array([-0.2, -0.1])
LIMIT = 0.5  # torque limit [N m]: the reach fits from 1.013 s (1.052 s geared) on
#: Durations [s] at least 2 % from where the verdict changes, whole milliseconds.
DURATIONS = (0.6, 0.9, 0.98, 1.03, 1.3)
GEARED = MotorModel(rotor_inertia=2e-5, gear_ratio=10.0, viscous_friction=0.05,
                    coulomb_friction=0.02)


@pytest.fixture(scope="module")
def geared_robot(tutorial_robot):
    """The tutorial robot with geared motors: armature, viscous and Coulomb friction."""
    robot = tutorial_robot.with_motors(GEARED)
    assert np.any(robot.friction_torque(start_angles(), np.array([1.0, -1.0])) != 0.0)
    return robot


@pytest.fixture(params=["tutorial", "geared"])
def robot(request, tutorial_robot, geared_robot):
    """The tutorial robot as it is, and with friction."""
    return tutorial_robot if request.param == "tutorial" else geared_robot


def minimum_jerk_samples(duration: float, count: int):
    """Endpoint x, x_dot, x_ddot of the reach over [0, duration] at ``count`` instants."""
    w = np.linspace(0.0, 1.0, count)
    s = 10 * w**3 - 15 * w**4 + 6 * w**5
    ds = (30 * w**2 - 60 * w**3 + 30 * w**4) / duration
    dds = (60 * w - 180 * w**2 + 120 * w**3) / duration**2
    return (START + s[:, None] * DISPLACEMENT, ds[:, None] * DISPLACEMENT,
            dds[:, None] * DISPLACEMENT)


def analytic_jacobian_derivative(q, v):
    """J_dot = l [[-cos q_L v_L, -cos q_R v_R], [-sin q_L v_L, -sin q_R v_R]]."""
    return L * np.array([[-np.cos(q[0]) * v[0], -np.cos(q[1]) * v[1]],
                         [-np.sin(q[0]) * v[0], -np.sin(q[1]) * v[1]]])


def brute_force(robot, duration: float, count: int | None = None, limit: float = LIMIT):
    """Largest |tau| / limit and the torques of the reach, sampled here (1 kHz default)."""
    count = round(1000 * duration) + 1 if count is None else count
    x, xd, xdd = minimum_jerk_samples(duration, count)
    q_all = analytic_ik(x)
    taus = []
    for q, x_dot, x_ddot in zip(q_all, xd, xdd, strict=True):
        jac = analytic_jacobian(q)
        v = np.linalg.solve(jac, x_dot)
        a = np.linalg.solve(jac, x_ddot - analytic_jacobian_derivative(q, v) @ v)
        taus.append(robot.inverse_dynamics(q, v, a) + robot.friction_torque(q, v))
    taus = np.array(taus)
    return float(np.max(np.abs(taus)) / limit), taus


def reach(duration: float):
    """The reach as a pinfivebar reference, of the given duration [s]."""
    return minimum_jerk(START, START + DISPLACEMENT, duration)


# ------------------------------------------------------------- verdicts and factors
@pytest.mark.parametrize("duration", DURATIONS)
def test_verdict_agrees_with_brute_force(robot, duration):
    """Same verdict, peak torque ratio and torques as the oracle's at the same instants."""
    result = check_feasible(robot, reach(duration), torque_limit=LIMIT)
    ratio, taus = brute_force(robot, duration)
    assert len(result.times) == len(taus) == round(1000 * duration) + 1
    assert abs(ratio - 1.0) > 0.02  # the grid stays clear of the boundary
    assert result.ok == (ratio <= 1.0) == bool(result)
    assert result.torque_ratio == pytest.approx(ratio, rel=1e-7)
    np.testing.assert_allclose(result.torque, taus, rtol=0, atol=1e-8)
    speed_limit = robot.velocity_limit
    assert result.speed_ratio == pytest.approx(
        np.max(np.abs(result.speed) / speed_limit), rel=1e-12)
    assert result.worst_quantity == "torque"
    i = int(np.argmin(np.abs(result.times - result.worst_time)))
    assert abs(taus[i, result.worst_motor]) / LIMIT == pytest.approx(ratio, rel=1e-7)
    if result.ok:
        assert result.duration_factor == 1.0
        assert str(result).startswith(f"within the limits: {100 * ratio:.1f} % of torque, ")
    else:
        assert 1.0 < result.duration_factor < math.inf
        assert f"needs {100 * ratio:.1f} % of the torque limit: motor " in str(result)
        assert f"a factor {result.duration_factor:.4g} (uniform time scaling)" in str(result)


@pytest.mark.parametrize("duration", [0.6, 0.98])  # far from and near the boundary
def test_duration_factor_is_the_smallest_that_fits(robot, duration):
    """Retimed by k the reach fits; by k (1 - 1e-5) or 0.99 k it does not (oracle)."""
    k = check_feasible(robot, reach(duration), torque_limit=LIMIT).duration_factor
    count = round(1000 * duration) + 1  # the same instants, stretched by k
    assert brute_force(robot, duration * k, count)[0] <= 1.0 + 1e-6
    assert brute_force(robot, duration * k * (1.0 - 1e-5), count)[0] > 1.0
    assert brute_force(robot, duration * k * 0.99)[0] > 1.0  # at 1 kHz
    retimed = check_feasible(robot, reach(duration * k), torque_limit=LIMIT, rate=1000.0 / k)
    assert retimed.ok and retimed.torque_ratio <= 1.0
    assert retimed.duration_factor == 1.0
    assert not check_feasible(robot, reach(duration * k * 0.99), torque_limit=LIMIT)


def test_friction_needs_more_time(tutorial_robot, geared_robot):
    """Friction and rotor inertia add torque: the geared robot needs a larger factor."""
    plain, geared = (check_feasible(r, reach(0.6), torque_limit=LIMIT)
                     for r in (tutorial_robot, geared_robot))
    assert geared.torque_ratio > plain.torque_ratio
    assert geared.duration_factor > plain.duration_factor > 1.0


def test_default_limits_are_the_robots(tutorial_robot):
    """Without limits the robot's effort (5 N m) and velocity (20 rad/s) limits apply."""
    result = check_feasible(tutorial_robot, reach(2.0))
    np.testing.assert_array_equal(result.torque_limit, tutorial_robot.effort_limit)
    np.testing.assert_array_equal(result.speed_limit, tutorial_robot.velocity_limit)
    ratio, _ = brute_force(tutorial_robot, 2.0, limit=float(tutorial_robot.effort_limit[0]))
    assert result.ok and result.torque_ratio == pytest.approx(ratio, rel=1e-7)


def test_per_motor_limits(tutorial_robot):
    """A limit per motor: an infinite one never binds, the other one sets the ratio."""
    _, taus = brute_force(tutorial_robot, 0.8)
    result = check_feasible(tutorial_robot, reach(0.8), torque_limit=[np.inf, 0.05])
    assert result.torque_ratio == pytest.approx(np.max(np.abs(taus[:, 1])) / 0.05, rel=1e-7)
    assert result.worst_motor == 1 and not result.ok


# ------------------------------------------------------------------------- speed
def test_speed_limit_factor_is_closed_form(tutorial_robot):
    """A joint-space reach peaks at 1.875 |D| / T at T / 2: k = that / v_max."""
    q0 = start_angles()
    step = np.array([0.4, -0.3])
    path = minimum_jerk(q0, q0 + step, 1.0, space="joint")
    result = check_feasible(tutorial_robot, path, torque_limit=np.inf, speed_limit=0.5)
    peak = 1.875 * 0.4 / 1.0
    assert not result and result.worst_quantity == "speed"
    assert (result.worst_motor, result.worst_time) == (0, pytest.approx(0.5, abs=1e-12))
    assert result.speed_ratio == pytest.approx(peak / 0.5, rel=1e-12)
    assert result.torque_ratio == 0.0
    assert result.duration_factor == pytest.approx(peak / 0.5, rel=1e-8)
    assert result.duration_factor >= peak / 0.5
    assert "needs 150.0 % of the speed limit: motor 0 (" in result.reason
    slower = minimum_jerk(q0, q0 + step, result.duration_factor, space="joint")
    assert check_feasible(tutorial_robot, slower, torque_limit=np.inf, speed_limit=0.5)
    per_motor = check_feasible(tutorial_robot, path, torque_limit=np.inf,
                               speed_limit=[np.inf, 0.5])
    assert per_motor.worst_motor == 1
    assert per_motor.speed_ratio == pytest.approx(1.875 * 0.3 / 0.5, rel=1e-12)


# ---------------------------------------------------------------- gravity alone
@pytest.fixture(scope="module")
def vertical_robot(tmp_path_factory, backend):
    """The DexTAR-style five-bar standing up: gravity along -y, in the plane of motion."""
    path = FiveBarGeometry.vertical().write_urdf(tmp_path_factory.mktemp("vertical") / "v.urdf")
    return pinfivebar.load_robot(path)


@pytest.mark.parametrize("goal", [(0.0, 0.25), (0.06, 0.2)])
def test_gravity_alone_above_the_limit_has_no_factor(vertical_robot, goal):
    """Holding the endpoint up takes more than the limit: no slower timing helps."""
    x0 = np.array([0.0, 0.25])
    gravity = np.abs(vertical_robot.gravity_forces(vertical_robot.inverse_kinematics(x0)))
    limit = 0.5 * float(np.max(gravity))  # the start pose alone needs twice the limit
    result = check_feasible(vertical_robot, minimum_jerk(x0, goal, 1.0), torque_limit=limit)
    assert not result and result.duration_factor == math.inf
    assert result.torque_ratio >= 2.0 - 1e-9
    assert "no slower timing fits: the static torque (gravity and Coulomb friction) alone" \
        in str(result)
    assert str(result).endswith("(duration factor inf)")


def test_gravity_within_the_limit_gives_a_finite_factor(vertical_robot):
    """A fast reach whose static torque fits: finite k, and the retimed reach fits."""
    x0, goal = np.array([0.0, 0.25]), np.array([0.06, 0.2])
    limit = 4.0 * float(np.max(np.abs(vertical_robot.gravity_forces(
        vertical_robot.inverse_kinematics(x0)))))
    fast = check_feasible(vertical_robot, minimum_jerk(x0, goal, 0.05), torque_limit=limit)
    assert not fast and 1.0 < fast.duration_factor < math.inf
    slow = minimum_jerk(x0, goal, 0.05 * fast.duration_factor)
    assert check_feasible(vertical_robot, slow, torque_limit=limit,
                          rate=1000.0 / fast.duration_factor)


# ------------------------------------------------------------------- the result
def test_result_is_a_frozen_named_record(tutorial_robot):
    """Frozen, read-only arrays, truthy when it fits, at least 200 samples."""
    result = check_feasible(tutorial_robot, reach(2.0), torque_limit=LIMIT, rate=100.0)
    assert isinstance(result, Feasibility)
    assert len(result.times) == 201 and result.times[0] == 0.0 and result.times[-1] == 2.0
    assert result.torque.shape == result.speed.shape == (201, 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.ok = False  # type: ignore[misc]
    with pytest.raises(ValueError):
        result.torque[0, 0] = 1.0
    assert bool(result) is True and str(result) == result.reason
    assert len(check_feasible(tutorial_robot, reach(0.1), rate=10.0).times) == 200


# --------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, message", [
    ({"torque_limit": 0.0},
     "torque_limit must be > 0 [N m] (inf: none), one number or one per motor (2), got 0.0"),
    ({"torque_limit": [1.0, -1.0]},
     "torque_limit must be > 0 [N m] (inf: none), one number or one per motor (2), "
     "got [1.0, -1.0]"),
    ({"torque_limit": [1.0, 2.0, 3.0]},
     "torque_limit must be > 0 [N m] (inf: none), one number or one per motor (2), "
     "got [1.0, 2.0, 3.0]"),
    ({"torque_limit": "strong"},
     "torque_limit must be > 0 [N m] (inf: none), one number or one per motor (2), "
     "got 'strong'"),
    ({"speed_limit": math.nan},
     "speed_limit must be > 0 [rad/s] (inf: none), one number or one per motor (2), got nan"),
    ({"rate": 0.0}, "rate [Hz] must be > 0, got 0.0"),
    ({"rate": "fast"}, "rate [Hz] must be a finite number, got 'fast'"),
    ({"rate": 1e9}, "rate = 1000000000.0 Hz over the reference's 2.0 s asks for 2e+09 "
                    "samples; at most 2000000 (lower the rate)"),
])
def test_bad_input_names_the_value(tutorial_robot, kwargs, message):
    """Each bad limit or rate: InvalidInputError, the whole message with the value."""
    with pytest.raises(InvalidInputError) as info:
        check_feasible(tutorial_robot, reach(2.0), **kwargs)
    assert str(info.value) == message


def test_a_non_reference_is_refused(tutorial_robot):
    """A list of points is not a reference."""
    with pytest.raises(InvalidInputError, match="reference must implement the reference "
                                                "protocol"):
        check_feasible(tutorial_robot, [START, START + DISPLACEMENT])
