"""Minimum-jerk trajectories against references written here.

- The profile s(w) = 10 w^3 - 15 w^4 + 6 w^5 as a ``numpy.polynomial.Polynomial``, whose
  derivatives numpy takes (not the planner's hand-written s', s'').
- The rest-to-rest boundary conditions and the closed-form peak speed 1.875 |D| / T.
- Central finite differences of the sampled position and velocity.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from pinfivebar import InvalidInputError, MinimumJerkPath, minimum_jerk, minimum_jerk_path

START = np.array([0.273, 0.273])
GOAL = np.array([0.073, 0.173])
#: The minimum-jerk profile of Flash & Hogan (1985), written independently of the planner.
PROFILE = Polynomial([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])


def reference_sample(start, goal, duration, t, start_time=0.0):
    """Position, velocity, acceleration of one segment from the polynomial profile."""
    w = np.clip((np.asarray(t) - start_time) / duration, 0.0, 1.0)
    inside = ((np.asarray(t) > start_time) & (np.asarray(t) < start_time + duration))
    delta = np.asarray(goal) - np.asarray(start)
    pos = np.asarray(start) + np.multiply.outer(PROFILE(w), delta)
    vel = np.multiply.outer(PROFILE.deriv(1)(w) * inside / duration, delta)
    acc = np.multiply.outer(PROFILE.deriv(2)(w) * inside / duration**2, delta)
    return pos, vel, acc


def test_profile_matches_polynomial_reference(rng):
    """Position, velocity and acceleration equal the polynomial's at random times."""
    t0, duration = 0.5, 2.0
    traj = minimum_jerk(START, GOAL, duration, start_time=t0)
    times = rng.uniform(t0 - 0.5, t0 + duration + 0.5, 200)
    sample = traj.sample(times)
    for got, want in zip(sample, reference_sample(START, GOAL, duration, times, t0), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)


@pytest.mark.parametrize("start_time", [0.0, 1.5, -0.7])
def test_boundary_conditions_and_holds(start_time):
    """At rest on the start before and at t0, at rest on the goal at and after t0 + T."""
    duration = 2.0
    traj = minimum_jerk(START, GOAL, duration, start_time=start_time)
    zero = np.zeros(2)
    for t in (start_time - 10.0, start_time - 1e-3, start_time):
        pos, vel, acc = traj.sample(t)
        np.testing.assert_array_equal(pos, START)
        np.testing.assert_array_equal(vel, zero)
        np.testing.assert_array_equal(acc, zero)
    for t in (start_time + duration, start_time + duration + 1e-3, start_time + duration + 10.0):
        pos, vel, acc = traj.sample(t)
        np.testing.assert_allclose(pos, GOAL, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(vel, zero)
        np.testing.assert_array_equal(acc, zero)
    # Velocity and acceleration vanish continuously at both ends (rest-to-rest).
    eps = 1e-6
    for t in (start_time + eps, start_time + duration - eps):
        _, vel, acc = traj.sample(t)
        assert np.linalg.norm(vel) < 1e-9
        assert np.linalg.norm(acc) < 1e-4
    assert traj.duration == duration
    assert traj.end_time == start_time + duration


def test_peak_speed_at_half_time():
    """The speed peaks at T / 2 with 1.875 |D| / T (s'(1/2) = 15/8)."""
    duration = 2.0
    traj = minimum_jerk(START, GOAL, duration)
    delta = GOAL - START
    peak = traj.sample(duration / 2).velocity
    np.testing.assert_allclose(peak, 1.875 * delta / duration, rtol=1e-15)
    times = np.linspace(0.0, duration, 4001)
    speed = np.linalg.norm(traj.sample(times).velocity, axis=1)
    assert times[np.argmax(speed)] == pytest.approx(duration / 2, abs=1e-12)
    assert speed.max() == pytest.approx(1.875 * np.linalg.norm(delta) / duration, rel=1e-15)
    # Zero acceleration at the peak (the inflection of the position).
    np.testing.assert_allclose(traj.sample(duration / 2).acceleration, 0.0, atol=1e-15)


def test_derivatives_match_central_differences(rng):
    """Velocity and acceleration equal central differences of position and velocity."""
    traj = minimum_jerk(START, GOAL, 2.0, start_time=0.3)
    times = rng.uniform(0.31, 2.29, 50)
    h = 1e-5
    plus, minus, at = traj.sample(times + h), traj.sample(times - h), traj.sample(times)
    np.testing.assert_allclose((plus.position - minus.position) / (2 * h), at.velocity,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose((plus.velocity - minus.velocity) / (2 * h), at.acceleration,
                               rtol=0, atol=1e-8)


def test_scalar_and_array_sampling_agree(rng):
    """A scalar time gives shape (n,), N times give (N, n) with the same rows."""
    traj = minimum_jerk(START, GOAL, 2.0)
    times = rng.uniform(-0.5, 2.5, 7)
    batch = traj.sample(times)
    for array in batch:
        assert array.shape == (7, 2)
    for i, t in enumerate(times):
        single = traj.sample(float(t))
        for got, rows in zip(single, batch, strict=True):
            assert got.shape == (2,)
            np.testing.assert_array_equal(got, rows[i])
    assert traj.sample(np.float64(1.0)).position.shape == (2,)
    assert traj.sample([1.0]).position.shape == (1, 2)


def test_via_point_path_is_continuous_and_rests_at_via_points():
    """Positions are continuous at the knots, the path rests on each via point."""
    points = np.array([[0.273, 0.273], [0.2, 0.3], [0.1, 0.2], [0.073, 0.173]])
    durations = np.array([1.0, 0.5, 2.0])
    t0 = 0.25
    path = minimum_jerk_path(points, durations, start_time=t0)
    knots = t0 + np.concatenate(([0.0], np.cumsum(durations)))
    assert path.duration == pytest.approx(durations.sum())
    np.testing.assert_array_equal(path.start, points[0])
    np.testing.assert_array_equal(path.goal, points[-1])
    eps = 1e-7
    for knot, point in zip(knots, points, strict=True):
        for t in (knot - eps, knot, knot + eps):
            pos, vel, acc = path.sample(t)
            np.testing.assert_allclose(pos, point, rtol=0, atol=1e-12)
            assert np.linalg.norm(vel) < 1e-10
            assert np.linalg.norm(acc) < 1e-4
    # Each segment is the single-segment reference between its two via points.
    for k in range(len(durations)):
        times = np.linspace(knots[k], knots[k + 1], 11)[1:-1]
        want = reference_sample(points[k], points[k + 1], durations[k], times, knots[k])
        for got, ref in zip(path.sample(times), want, strict=True):
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)
    # Dense sampling: no jumps anywhere (max step bounded by the peak speed times dt).
    times = np.linspace(t0 - 0.1, knots[-1] + 0.1, 20001)
    pos = path.sample(times).position
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    peak = max(1.875 * np.linalg.norm(points[k + 1] - points[k]) / durations[k]
               for k in range(len(durations)))
    assert steps.max() <= peak * (times[1] - times[0]) * (1 + 1e-9)


def test_joint_space_variant():
    """A joint-space trajectory has the same profile in [rad] and says so."""
    q0, q1 = np.array([1.05, 0.52]), np.array([1.4, -0.2])
    traj = minimum_jerk(q0, q1, 1.5, space="joint")
    assert traj.space == "joint"
    assert traj.dim == 2
    assert minimum_jerk(q0, q1, 1.5).space == "task"
    times = np.linspace(-0.2, 1.7, 41)
    for got, want in zip(traj.sample(times), reference_sample(q0, q1, 1.5, times), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    three = minimum_jerk([0.1, 0.2, 0.3], [0.0, 0.0, 0.0], 1.0, space="joint")
    assert three.sample(0.5).position.shape == (3,)


def test_path_is_immutable():
    """Points and durations cannot be changed behind the path's back."""
    path = minimum_jerk(START, GOAL, 2.0)
    with pytest.raises(ValueError):
        path.points[0, 0] = 1.0
    with pytest.raises(ValueError):
        path.durations[0] = 1.0


@pytest.mark.parametrize(("make", "message"), [
    (lambda: minimum_jerk(START, GOAL, 0.0), "duration [s] must be > 0, got 0.0"),
    (lambda: minimum_jerk(START, GOAL, -2.0), "duration [s] must be > 0, got -2.0"),
    (lambda: minimum_jerk(START, GOAL, float("nan")), "duration [s] must be finite, got nan"),
    (lambda: minimum_jerk(START, GOAL, float("inf")), "duration [s] must be finite, got inf"),
    (lambda: minimum_jerk(START, GOAL, "long"),
     "duration [s] must be a finite number, got 'long'"),
    (lambda: minimum_jerk(START, [0.1, 0.2, 0.3], 1.0),
     "goal must have shape (2,), got shape (3,)"),
    (lambda: minimum_jerk([[0.0, 0.0], [1.0, 1.0]], GOAL, 1.0),
     "start must have shape (n,), got shape (2, 2)"),
    (lambda: minimum_jerk("here", GOAL, 1.0),
     "start must be a point: finite numbers, shape (n,), got 'here'"),
    (lambda: minimum_jerk([0.1, float("nan")], GOAL, 1.0),
     "start must be a point: finite numbers, shape (n,), got [0.1, nan]"),
    (lambda: minimum_jerk(None, GOAL, 1.0),
     "start must be a point: finite numbers, shape (n,), got None"),
    (lambda: minimum_jerk(START, None, 1.0),
     "goal must be a point of shape (2,) like start, got None"),
    (lambda: minimum_jerk(START, [float("inf"), 0.0], 1.0), "goal must be finite, got [inf, 0.0]"),
    (lambda: minimum_jerk(START, GOAL, 1.0, space="polar"),
     "unknown space 'polar'; valid spaces: ['task', 'joint']"),
    (lambda: minimum_jerk(START, GOAL, 1.0, start_time=float("nan")),
     "start_time [s] must be finite, got nan"),
    (lambda: minimum_jerk(START, GOAL, 1.0, start_time="later"),
     "start_time [s] must be a finite number, got 'later'"),
    (lambda: minimum_jerk(START, GOAL, 1.0, start_time=None),
     "start_time [s] must be a finite number, got None"),
    (lambda: minimum_jerk_path([[0, 0], [1, 1]], ["long"]),
     "durations must be numbers [s], one per segment, got ['long']"),
    (lambda: minimum_jerk_path([[0, 0], [1, 1], [2, 0]], [1.0]),
     "durations must have one entry per segment (2), got shape (1,)"),
    (lambda: minimum_jerk_path([[0, 0], [1, 1], [2, 0]], [1.0, -0.5]),
     "durations[1] [s] must be > 0, got -0.5"),
    (lambda: minimum_jerk_path([0.0, 1.0, 2.0], [1.0, 1.0]),
     "points must have shape (k + 1, n) with k >= 1 segments, got (3,)"),
    (lambda: minimum_jerk_path([[0.0, 1.0]], []),
     "points must have shape (k + 1, n) with k >= 1 segments, got (1, 2)"),
    (lambda: minimum_jerk(START, GOAL, 1.0).sample([0.5, float("nan")]),
     "sample times must be finite, got [nan]"),
    (lambda: minimum_jerk(START, GOAL, 1.0).sample("soon"),
     "sample times must be numbers [s], got 'soon'"),
])
def test_bad_input_is_refused_with_the_value(make, message):
    """Bad durations, shapes, values and spaces raise InvalidInputError naming the value."""
    with pytest.raises(InvalidInputError, match=f"^{re.escape(message)}$"):
        make()


def test_scalar_start_and_goal():
    """A 1-D trajectory may be given by scalars."""
    traj = minimum_jerk(0.0, 1.0, 1.0, space="joint")
    assert isinstance(traj, MinimumJerkPath)
    np.testing.assert_allclose(traj.sample(0.5).position, [0.5])
