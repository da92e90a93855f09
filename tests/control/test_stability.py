"""Stability of the sampled PD loop against closed forms derived here.

At rest in the horizontal plane the linearised plant is a pure inertia H (no gravity, the
velocity terms are quadratic), and with equal gains on both motors the loop splits into
one scalar loop per eigenvalue lambda of H. For ``lambda q'' = u`` with zero-order hold
over T and ``u_k = -Kp q_k - Kd v_k`` the closed-loop matrix is

    [[1 - Kp T^2 / 2 lambda, T - Kd T^2 / 2 lambda], [-Kp T / lambda, 1 - Kd T / lambda]]

and its characteristic polynomial at z = -1 equals 4 - 2 Kd T / lambda: Kp cancels, and
the loop leaves the unit circle at Kd T / lambda = 2 (its determinant 1 - d + p/2 stays
below one there). With Kp = K, Kd = k K the threshold is K = 2 lambda_min / (k T), with
lambda_min = alpha - |beta| from the tutorial's formulas at the start angles.

With the backward-difference speed the loop is the cubic
``z (z - 1)^2 + T^2 / (2 lambda) (z + 1) (Kp z + Kd (z - 1) / T)`` (transfer-function
form, written here), whose roots give the threshold by bisection.
"""

from __future__ import annotations

import numpy as np
import pytest
from tutorial_formulas import smallest_inertia, start_angles

from pinfivebar import InvalidInputError
from pinfivebar.control.stability import critical_gain, sampled_loop_stability

PERIOD = 0.01  # the tutorial's 100 Hz loop [s]
K_RATIO = 100.0  # the tutorial's k = Kd / Kp [s]


def bisect(unstable, lo, hi, iterations=60):
    """Smallest gain in [lo, hi] for which ``unstable`` holds."""
    assert not unstable(lo) and unstable(hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi


def backward_difference_radius(gain, lam, period=PERIOD, k=K_RATIO):
    """Largest root modulus of the backward-difference loop's cubic."""
    kp, kd = gain, k * gain
    c = period**2 / (2 * lam)
    cubic = np.polyadd(np.polymul([1.0, 0.0], [1.0, -2.0, 1.0]),
                       c * np.polymul([1.0, 1.0], [kp + kd / period, -kd / period]))
    return float(np.max(np.abs(np.roots(cubic))))


@pytest.fixture(scope="module")
def q_start():
    """The tutorial's start angles [rad]."""
    return start_angles()


def test_start_pose_inertia(tutorial_robot, q_start):
    """The start angles are ~60.16 and ~29.84 deg, and lambda_min of H is about 0.045."""
    np.testing.assert_allclose(np.degrees(q_start), [60.16, 29.84], atol=0.01)
    stab = sampled_loop_stability(tutorial_robot, q_start, 0.02, 2.0, PERIOD)
    lam = smallest_inertia(q_start)
    assert lam == pytest.approx(0.045, abs=1e-3)
    np.testing.assert_allclose(stab.mass_matrix_eigenvalues.min(), lam, rtol=1e-12)


def test_critical_gain_equals_closed_form(tutorial_robot, q_start):
    """critical_gain = 2 lambda_min / (k T) within 1e-3 relative."""
    predicted = critical_gain(tutorial_robot, q_start, PERIOD, K_RATIO)
    closed_form = 2 * smallest_inertia(q_start) / (K_RATIO * PERIOD)
    assert predicted == pytest.approx(closed_form, rel=1e-3)
    # The boundary is the z = -1 crossing: the spectral radius is 1 there.
    below = sampled_loop_stability(tutorial_robot, q_start, 0.99 * closed_form,
                                   0.99 * closed_form * K_RATIO, PERIOD)
    above = sampled_loop_stability(tutorial_robot, q_start, 1.01 * closed_form,
                                   1.01 * closed_form * K_RATIO, PERIOD)
    assert below.spectral_radius < 1.0 < above.spectral_radius
    worst = above.eigenvalues[np.argmax(np.abs(above.eigenvalues))]
    assert worst.real < -1.0 and abs(worst.imag) < 1e-9


def test_critical_gain_scales_with_period(tutorial_robot, q_start):
    """Halving the period doubles the threshold, as 2 lambda / (k T) says."""
    for period in (0.005, 0.02):
        predicted = critical_gain(tutorial_robot, q_start, period, K_RATIO)
        assert predicted == pytest.approx(2 * smallest_inertia(q_start) / (K_RATIO * period),
                                          rel=1e-3)


def test_backward_difference_threshold_matches_cubic(tutorial_robot, q_start):
    """With the digital speed estimate the threshold is the cubic's, by bisection here."""
    lam = smallest_inertia(q_start)
    want = bisect(lambda g: backward_difference_radius(g, lam) > 1.0, 1e-3, 1.0)
    got = critical_gain(tutorial_robot, q_start, PERIOD, K_RATIO, "backward_difference")
    assert got == pytest.approx(want, rel=1e-3)


def test_bad_stability_arguments(tutorial_robot, q_start):
    """Bad estimates, periods and poses raise InvalidInputError."""
    with pytest.raises(InvalidInputError, match=r"^unknown velocity_estimate 'kalman'; valid: "
                                                r"\['measured', 'backward_difference'\]$"):
        sampled_loop_stability(tutorial_robot, q_start, 0.02, 2.0, PERIOD, "kalman")
    with pytest.raises(InvalidInputError, match=r"^period \[s\] must be > 0, got 0.0$"):
        sampled_loop_stability(tutorial_robot, q_start, 0.02, 2.0, 0.0)
    with pytest.raises(InvalidInputError, match=r"^q must have shape \(2,\), got shape \(3,\)$"):
        sampled_loop_stability(tutorial_robot, [1.0, 0.5, 0.0], 0.02, 2.0, PERIOD)


def test_one_sample_delay_halves_the_threshold(tutorial_robot):
    """A command applied one period late halves the eigenvalue threshold.

    The fast mode obeys v_{k+1} = v_k - (Kd T / lambda) v_{k-1}, unstable once
    Kd T / lambda > 1 (Kp's part is O(T) smaller), so K* ~ lambda_min / (k T): half the
    undelayed 2 lambda_min / (k T).
    """
    from pinfivebar.tutorial.analytic import TutorialModel

    q0 = TutorialModel().inverse_kinematics(np.array([0.273, 0.273]))
    h = TutorialModel().mass_matrix(q0)
    lam = float(np.min(np.linalg.eigvalsh(h)))
    k, period = 100.0, 0.01
    delayed = critical_gain(tutorial_robot, q0, period, k, delay=1)
    assert delayed == pytest.approx(lam / (k * period), rel=1e-2)
    assert delayed < 0.6 * critical_gain(tutorial_robot, q0, period, k)


@pytest.mark.usefixtures("backend")
def test_critical_gain_refuses_a_pose_no_gain_stabilises(tmp_path):
    """A pose that no gain stabilises has no threshold to report.

    A vertical five-bar with Kd = 100 Kp: gravity needs Kp ~ m g l, whose Kd breaks the
    100 Hz loop, so no K is stable.
    """
    from pinfivebar import FiveBarGeometry, load_robot

    robot = load_robot(FiveBarGeometry.vertical().write_urdf(tmp_path / "v.urdf"))
    q = robot.inverse_kinematics([0.0, 0.2])
    with pytest.raises(InvalidInputError, match="unstable for every K"):
        critical_gain(robot, q, 0.01, 100.0)
