"""The threshold search of the sampled loop: it finds the threshold or says why there is none.

Issue 26, item 2. ``critical_gain`` used to scan K only up to ``gain_max = 10`` N m/rad
and return ``inf`` when it saw no instability there: on the vertical five-bar with
k = 0.03 s it reported "unstable above K = inf" while its own 100 Hz runs broke near
K = 80. With k = 100 s no K is stable at all, and the search only said so.

Each claim of the search is checked here against what it summarises:

- the eigenvalues themselves (:func:`sampled_loop_stability` at gains on either side of
  the threshold, and across the whole range when it says none is stable);
- closed forms computed here: the derivative limit ``2 lambda_min(H) / (k T)`` of a PD
  loop on an inertia, the gravity stiffness ``-min eig(dg/dq)`` from finite differences of
  ``gravity_forces`` (not of the forward dynamics the search linearises), and the sampled
  double integrator of computed torque, written here as a 2x2 (or 3x3) matrix;
- the nonlinear simulation (:func:`is_sampled_loop_unstable` and ``simulate``) just
  below and just above the predicted thresholds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinfivebar import (
    ComputedTorqueController,
    FiveBarGeometry,
    GravityCompensatedPDController,
    InvalidInputError,
    load_robot,
    minimum_jerk,
    simulate,
)
from pinfivebar.control.stability import (
    GAIN_SEARCH_RANGE,
    computed_torque_critical_frequency,
    critical_gain,
    find_critical_frequency,
    find_critical_gain,
    sampled_loop_stability,
)
from pinfivebar.simulation.thresholds import is_sampled_loop_unstable, simulated_critical_gain

PERIOD = 0.01  # the 100 Hz loop [s]
VERTICAL_START = np.array([0.0, -0.1466])  # the vertical family's default reach start [m]


@pytest.fixture(scope="module")
def vertical(tmp_path_factory, backend):
    """The vertical five-bar (gravity in its plane) and the motor angles of its start [rad]."""
    urdf = FiveBarGeometry.vertical().write_urdf(tmp_path_factory.mktemp("v") / "v.urdf")
    robot = load_robot(urdf)
    return robot, robot.inverse_kinematics(VERTICAL_START)


def smallest_inertia(robot, q) -> float:
    """lambda_min of the mass matrix in motor coordinates [kg m^2]."""
    return float(np.linalg.eigvalsh(robot.mass_matrix(q))[0])


def gravity_floor(robot, q, eps=1e-6) -> float:
    """-min eig(dg/dq) [N m/rad], by central differences of the gravity torques."""
    n = robot.n_motors
    stiffness = np.empty((n, n))
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = eps
        stiffness[:, j] = (robot.gravity_forces(q + dq) - robot.gravity_forces(q - dq)) / (2 * eps)
    return max(0.0, -float(np.min(np.linalg.eigvalsh(0.5 * (stiffness + stiffness.T)))))


def grew(res, v0: float = 1e-6) -> bool:
    """The run held a pose from a speed ``v0`` [rad/s]: did it end faster, or not "ok"?"""
    if res.status != "ok":
        return True
    late = res.v[-max(1, len(res.t) // 10):]  # the last 10 % of the samples
    return bool(np.max(np.abs(late)) > v0)


def radius(robot, q, gain, k, **kwargs) -> float:
    """Spectral radius of the loop at Kp = K, Kd = k K, from its eigenvalues."""
    return sampled_loop_stability(robot, q, gain, k * gain, PERIOD, **kwargs).spectral_radius


def test_the_threshold_above_the_old_bound_is_found(vertical):
    """With k = 0.03 s the threshold near 82 N m/rad is found; the old bound of 10 says none.

    Old: ``critical_gain(..., k=0.03)`` returned ``inf`` (stable up to 10). New: the
    default search reaches 1e6 N m/rad and finds the z = -1 crossing of the derivative
    limit 2 lambda_min / (k T); the eigenvalues are inside the unit circle just below it
    and outside just above it; with ``gain_max = 10`` it raises, saying none lies below 10.
    """
    robot, q = vertical
    k = 0.03
    threshold = critical_gain(robot, q, PERIOD, k)
    assert math.isfinite(threshold)
    # Gravity's stiffness shifts the pure-inertia closed form by a part in a thousand.
    assert threshold == pytest.approx(2 * smallest_inertia(robot, q) / (k * PERIOD), rel=2e-3)
    assert radius(robot, q, threshold * (1 - 1e-4), k) < 1.0 < radius(robot, q,
                                                                     threshold * (1 + 1e-4), k)
    search = find_critical_gain(robot, q, PERIOD, k)
    assert search.found and search.gain == threshold
    # Below the lowest stable gain gravity wins: its edge is gravity's stiffness.
    assert search.stable_from == pytest.approx(gravity_floor(robot, q), rel=1e-4)
    assert radius(robot, q, 0.99 * search.stable_from, k) > 1.0
    assert radius(robot, q, 1.01 * search.stable_from, k) < 1.0
    assert (search.gain_min, search.gain_max) == GAIN_SEARCH_RANGE
    assert search.message.startswith(f"the 100 Hz loop is unstable above K = {threshold:.4g} "
                                     "N m/rad (k = 0.03 s, T = 0.01 s, at q = [")
    with pytest.raises(InvalidInputError, match=(
            r"^the sampled loop is stable for every K from 0\.222 to 10 N m/rad, the search's "
            r"bound \(k = 0\.03 s, T = 0\.01 s, at q = \[.*\] rad\): no threshold below 10 "
            r"N m/rad$")):
        critical_gain(robot, q, PERIOD, k, gain_max=10.0)


def test_the_vertical_robots_100_hz_loop_breaks_at_the_predicted_threshold(vertical):
    """Simulated at 100 Hz holding its start, the loop is stable below K*, unstable above."""
    robot, q = vertical
    k = 0.03
    threshold = critical_gain(robot, q, PERIOD, k)
    assert not is_sampled_loop_unstable(robot, q, 0.95 * threshold, PERIOD, k)
    assert is_sampled_loop_unstable(robot, q, 1.05 * threshold, PERIOD, k)


def test_no_stable_gain_is_explained_with_a_k_that_works(vertical):
    """With k = 100 s no K is stable on the vertical robot: the search says why, what k works.

    Every K of a grid across the range (offset from the search's own) has an eigenvalue
    outside the unit circle. The reason printed is the comparison of the derivative
    limit 2 lambda_min / (k T) with gravity's stiffness; the k suggested is the nearest
    1-2-5 value to 100 s whose stable range is at least a factor 4 wide.
    """
    robot, q = vertical
    search = find_critical_gain(robot, q, PERIOD, 100.0)
    assert not search.found and math.isnan(search.gain) and math.isnan(search.stable_from)
    low, high = GAIN_SEARCH_RANGE
    for gain in np.geomspace(low, high, 97) * 1.037:
        assert radius(robot, q, gain, 100.0) > 1.0, gain
    ceiling = 2 * smallest_inertia(robot, q) / (100.0 * PERIOD)
    floor = gravity_floor(robot, q)
    assert ceiling < floor
    assert search.suggested_k == 2.0
    stable = find_critical_gain(robot, q, PERIOD, 2.0)
    assert stable.found and stable.gain >= 4 * stable.stable_from
    nearer = find_critical_gain(robot, q, PERIOD, 5.0, hint=False)  # the next candidate up
    assert not nearer.found or nearer.gain < 4 * nearer.stable_from
    assert search.message == (
        f"the sampled loop is unstable for every K in [1e-06, 1e+06] N m/rad (k = 100 s, "
        f"T = 0.01 s, at q = [{q[0]:.4g}, {q[1]:.4g}] rad): no threshold to report; with "
        f"k = 100 s the derivative gain k K alone destabilises the 100 Hz loop above "
        f"K = {ceiling:.3g} N m/rad, below the K = {floor:.3g} N m/rad that gravity needs to "
        f"hold the pose; with k = 2 s it is stable for K from {stable.stable_from:.3g} to "
        f"{stable.gain:.3g} N m/rad")
    with pytest.raises(InvalidInputError) as info:
        critical_gain(robot, q, PERIOD, 100.0)
    assert str(info.value) == search.message


def test_gravity_compensation_cancels_the_floor(vertical):
    """A law adding g(q) has a threshold at k = 100 s: the derivative limit, as simulated.

    pd+gravity holding the start at 100 Hz: a small speed decays at 0.9 K* and grows at
    1.1 K*.
    """
    robot, q = vertical
    threshold = critical_gain(robot, q, PERIOD, 100.0, gravity_compensated=True)
    assert threshold == pytest.approx(2 * smallest_inertia(robot, q) / (100.0 * PERIOD),
                                      rel=1e-2)
    hold = minimum_jerk(q, q, 2.0, space="joint")
    v0 = 1e-6 * np.array([1.0, -0.5])
    for factor, grows in ((0.9, False), (1.1, True)):
        gain = factor * threshold
        res = simulate(robot, GravityCompensatedPDController(hold, gain, 100.0 * gain),
                       duration=2.0, control_period=PERIOD, v0=v0, saturate=False)
        assert grew(res) is grows, (factor, res.status)


def test_stable_up_to_the_bound_is_said_never_inf(tutorial_robot):
    """A range below the threshold: not found, stable up to its bound; critical_gain raises."""
    q = tutorial_robot.inverse_kinematics([0.273, 0.273])
    search = find_critical_gain(tutorial_robot, q, PERIOD, 100.0, gain_max=0.05)
    assert not search.found and math.isnan(search.gain)
    assert search.stable_from == GAIN_SEARCH_RANGE[0]
    assert radius(tutorial_robot, q, 0.05, 100.0) < 1.0
    assert "stable for every K from 1e-06 to 0.05 N m/rad, the search's bound" in search.message
    with pytest.raises(InvalidInputError, match="no threshold below 0.05 N m/rad$"):
        critical_gain(tutorial_robot, q, PERIOD, 100.0, gain_max=0.05)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"gain_max": 1e-7}, r"^the search range needs gain_min < gain_max, got \[1e-06, 1e-07\] "
                         r"N m/rad$"),
    ({"gain_max": math.inf}, r"^gain_max \[N m/rad\] must be finite, got inf$"),
    ({"gain_min": 0.0}, r"^gain_min \[N m/rad\] must be > 0, got 0.0$"),
    ({"k": -1.0}, r"^k \[s\] must be finite and >= 0, got -1.0$"),
])
def test_bad_search_arguments(tutorial_robot, kwargs, message):
    """A bad range or k is refused with its value."""
    q = tutorial_robot.inverse_kinematics([0.273, 0.273])
    with pytest.raises(InvalidInputError, match=message):
        find_critical_gain(tutorial_robot, q, PERIOD, **kwargs)


def double_integrator_threshold(period: float, estimate: str, delay: int) -> float:
    """omega_n at which q'' = -omega_n^2 q_k - 2 omega_n v_k (held over T) turns unstable.

    Written here for one joint: state (q, v), plus q_{k-1} for the backward difference,
    plus the command in flight for a delay of one period; found by bisection on the
    spectral radius from a stable 1 rad/s and an unstable 10 / T.
    """
    t = period
    phi = np.array([[1.0, t], [0.0, 1.0]])
    gamma = np.array([[t * t / 2.0], [t]])

    def rho(w: float) -> float:
        if estimate == "measured":
            a, b, f = phi, gamma, np.array([[w * w, 2.0 * w]])
        else:  # kd on (q_k - q_{k-1}) / T
            a = np.zeros((3, 3))
            a[:2, :2] = phi
            a[2, 0] = 1.0
            b = np.vstack([gamma, [[0.0]]])
            f = np.array([[w * w + 2.0 * w / t, 0.0, -2.0 * w / t]])
        if delay == 0:
            m = a - b @ f
        else:
            nz = a.shape[0]
            m = np.zeros((nz + 1, nz + 1))
            m[:nz, :nz] = a
            m[:nz, nz:] = b
            m[nz:, :nz] = -f
        return float(np.max(np.abs(np.linalg.eigvals(m))))

    lo, hi = 1.0, 10.0 / t
    assert rho(lo) < 1.0 < rho(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if rho(mid) > 1.0 else (mid, hi)
    return hi


@pytest.mark.parametrize(("estimate", "delay"), [("measured", 0), ("measured", 1),
                                                 ("backward_difference", 0)])
def test_computed_torque_threshold_is_the_sampled_double_integrators(tutorial_robot, estimate,
                                                                     delay):
    """On the tutorial robot (no gravity in its plane) the law leaves the double integrator.

    With measured speeds it breaks at kd T = 2, omega_n = 1 / T.
    """
    q = tutorial_robot.inverse_kinematics([0.273, 0.273])
    got = computed_torque_critical_frequency(tutorial_robot, q, PERIOD, estimate, delay)
    assert got == pytest.approx(double_integrator_threshold(PERIOD, estimate, delay), rel=1e-4)
    if (estimate, delay) == ("measured", 0):
        assert got == pytest.approx(1.0 / PERIOD, rel=1e-4)


@pytest.mark.parametrize("robot_name", ["tutorial", "vertical"])
def test_computed_torque_runs_break_at_the_predicted_frequency(tutorial_robot, vertical,
                                                                robot_name):
    """Computed torque holding the start at 100 Hz: stable at 0.9 omega*, not at 1.1 omega*.

    On the vertical robot the law also cancels gravity's stiffness, so its threshold is
    that of the double integrator too, to a part in a thousand.
    """
    if robot_name == "tutorial":
        robot, q = tutorial_robot, tutorial_robot.inverse_kinematics([0.273, 0.273])
    else:
        robot, q = vertical
    omega = computed_torque_critical_frequency(robot, q, PERIOD)
    assert omega == pytest.approx(1.0 / PERIOD, rel=1e-3)
    search = find_critical_frequency(robot, q, PERIOD)
    assert search.found and search.gain == omega
    hold = minimum_jerk(q, q, 1.0, space="joint")
    v0 = 1e-6 * np.array([1.0, -0.5])
    for factor, grows in ((0.9, False), (1.1, True)):
        w = factor * omega
        res = simulate(robot, ComputedTorqueController(hold, w * w, 2.0 * w), duration=1.0,
                       control_period=PERIOD, v0=v0, saturate=False)
        assert grew(res) is grows, (factor, res.status)


def test_simulated_threshold_without_a_bracket(vertical):
    """simulated_critical_gain brackets around the prediction, and widens a stable high.

    k = 0.03 s on the vertical robot, whose threshold (~82 N m/rad) lies far above the
    old default bracket [1e-3, 1]: found by simulation within 2 % of the eigenvalues'.
    A ``high`` that is stable is doubled until unstable; up to a bound below the
    threshold, the search says that none lies below it.
    """
    robot, q = vertical
    k = 0.03
    predicted = critical_gain(robot, q, PERIOD, k)
    assert simulated_critical_gain(robot, q, PERIOD, k) == pytest.approx(predicted, rel=2e-2)
    assert simulated_critical_gain(robot, q, PERIOD, k, low=10.0, high=20.0, rtol=1e-2) == \
        pytest.approx(predicted, rel=3e-2)
    with pytest.raises(InvalidInputError, match=(
            r"^the sampled loop is stable in simulation for every K tried from 10 to the "
            r"search's bound 40 N m/rad: no threshold below it$")):
        simulated_critical_gain(robot, q, PERIOD, k, low=10.0, high=20.0, gain_max=40.0)
    with pytest.raises(InvalidInputError, match=r"^no bracket for the simulated threshold: "
                                                r"the sampled loop is unstable for every K"):
        simulated_critical_gain(robot, q, PERIOD, 100.0)
