"""TreeTrajectory: the quintic Hermite between knots, against its own definition.

The references are written here: the knot values themselves, central finite differences
of the positions and speeds, and the quintic through the knots solved as a 6 x 6 linear
system of its end conditions.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinfivebar.exceptions import InvalidInputError
from pinfivebar.planning import TreeTrajectory


@pytest.fixture
def trajectory(rng):
    times = np.array([0.0, 0.2, 0.5, 0.6])
    q, v, a = (rng.normal(size=(4, 3)) for _ in range(3))
    return TreeTrajectory(times, q, v, a, torque=rng.normal(size=(4, 2)))


def test_the_knots_are_matched(trajectory):
    s = trajectory.sample(trajectory.times)
    np.testing.assert_allclose(s.position, trajectory.q, rtol=0, atol=1e-14)
    np.testing.assert_allclose(s.velocity, trajectory.v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.acceleration, trajectory.a, rtol=0, atol=1e-10)


def test_speeds_and_accelerations_are_the_derivatives(trajectory):
    t = np.linspace(0.01, 0.59, 37)
    t = t[np.min(np.abs(t[:, None] - trajectory.times), axis=1) > 1e-3]  # off the knots
    h = 1e-6
    plus, minus, mid = (trajectory.sample(t + d) for d in (h, -h, 0.0))
    np.testing.assert_allclose((plus.position - minus.position) / (2 * h), mid.velocity,
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose((plus.velocity - minus.velocity) / (2 * h), mid.acceleration,
                               rtol=0, atol=1e-4)


def test_a_segment_is_the_quintic_of_its_end_conditions(trajectory):
    k, (t0, t1) = 1, trajectory.times[1:3]
    rows = []
    for t in (t0, t1):  # p, p', p'' of sum c_j t^j at both ends
        rows += [[t**j for j in range(6)],
                 [j * t ** (j - 1) if j else 0.0 for j in range(6)],
                 [j * (j - 1) * t ** (j - 2) if j > 1 else 0.0 for j in range(6)]]
    rhs = np.stack([trajectory.q[k], trajectory.v[k], trajectory.a[k],
                    trajectory.q[k + 1], trajectory.v[k + 1], trajectory.a[k + 1]])
    coefficients = np.linalg.solve(np.array(rows), rhs)
    t = np.linspace(t0, t1, 9)
    want = np.array([[tt**j for j in range(6)] for tt in t]) @ coefficients
    np.testing.assert_allclose(trajectory.sample(t).position, want, rtol=0, atol=1e-9)


def test_outside_it_holds_its_ends_at_rest(trajectory):
    before, after = trajectory.sample(-1.0), trajectory.sample(2.0)
    np.testing.assert_array_equal(before.position, trajectory.q[0])
    np.testing.assert_array_equal(after.position, trajectory.q[-1])
    for s in (before, after):
        assert not s.velocity.any() and not s.acceleration.any()
    np.testing.assert_allclose(trajectory.feedforward(0.1),
                               0.5 * (trajectory.torque[0] + trajectory.torque[1]), atol=1e-15)


def test_then_joins_two_motions(trajectory, rng):
    nxt = TreeTrajectory(trajectory.end_time + np.array([0.0, 0.3, 0.4]),
                         np.vstack([trajectory.q[-1], rng.normal(size=(2, 3))]),
                         np.vstack([trajectory.v[-1], rng.normal(size=(2, 3))]),
                         np.vstack([trajectory.a[-1], rng.normal(size=(2, 3))]),
                         torque=rng.normal(size=(3, 2)))
    joined = trajectory.then(nxt)
    assert len(joined.times) == 6 and joined.end_time == nxt.end_time
    t_first, t_next = np.linspace(0.0, 0.55, 12), np.linspace(0.65, 1.0, 8)
    np.testing.assert_array_equal(joined.sample(t_first).position,
                                  trajectory.sample(t_first).position)
    np.testing.assert_array_equal(joined.sample(t_next).position, nxt.sample(t_next).position)
    np.testing.assert_array_equal(joined.feedforward(t_next), nxt.feedforward(t_next))
    with pytest.raises(InvalidInputError, match="off by"):
        trajectory.then(trajectory)  # starts at 0 s, not where it ends
    with pytest.raises(InvalidInputError, match="same tree"):
        trajectory.then("next")


@pytest.mark.parametrize("change, message", [
    ({"times": [0.0, 0.0, 0.5, 0.6]}, "strictly increasing"),
    ({"q": np.zeros((3, 3))}, r"shape \(4, nq\)"),
    ({"v": np.zeros((4, 2))}, "one shape"),
    ({"a": np.full((4, 3), np.nan)}, "finite"),
    ({"torque": np.zeros((3, 2))}, "torque must be finite with shape"),
])
def test_bad_knots_are_refused(trajectory, change, message):
    values = {"times": trajectory.times, "q": trajectory.q, "v": trajectory.v,
              "a": trajectory.a, "torque": trajectory.torque, **change}
    with pytest.raises(InvalidInputError, match=message):
        TreeTrajectory(**values)
    with pytest.raises(InvalidInputError, match="no torques"):
        TreeTrajectory(trajectory.times, trajectory.q, trajectory.v, trajectory.a).feedforward(0)
