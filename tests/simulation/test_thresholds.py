"""Stability thresholds found by simulation, against the eigenvalue analysis.

:func:`~pinfivebar.simulation.thresholds.simulated_critical_gain` bisects on nonlinear
runs; :func:`~pinfivebar.control.stability.critical_gain` reads the threshold off the
eigenvalues of the linearised sampled loop (tested against closed forms in
``tests/control/test_stability.py``). The two methods share no code, so their
agreement checks both. At the tutorial's start pose the undelayed threshold is
``K = 2 lambda_min / (k T)`` ~ 0.09 N m/rad at T = 10 ms, k = 100 s, and ten times
higher at T = 1 ms.
"""

from __future__ import annotations

import pytest
from tutorial_formulas import smallest_inertia, start_angles

from pinfivebar import InvalidInputError
from pinfivebar.control.stability import critical_gain
from pinfivebar.simulation.thresholds import is_sampled_loop_unstable, simulated_critical_gain

PERIOD = 0.01  # the tutorial's 100 Hz loop [s]
K_RATIO = 100.0  # the tutorial's k = Kd / Kp [s]


@pytest.fixture(scope="module")
def q_start():
    """The tutorial's start angles [rad]."""
    return start_angles()


def test_simulated_threshold_matches_prediction(tutorial_robot, q_start):
    """Bisection on simulated runs finds the eigenvalue threshold within 2 %."""
    predicted = critical_gain(tutorial_robot, q_start, PERIOD, K_RATIO)
    simulated = simulated_critical_gain(tutorial_robot, q_start, PERIOD, K_RATIO,
                                        low=0.05, high=0.2, rtol=1e-3)
    assert simulated == pytest.approx(predicted, rel=0.02)
    assert simulated == pytest.approx(2 * smallest_inertia(q_start) / (K_RATIO * PERIOD),
                                      rel=0.02)


def test_sampled_loop_stable_at_tutorial_gain_unstable_at_large(tutorial_robot, q_start):
    """At 100 Hz, K = 0.02 decays and K = 0.15 grows, by simulation."""
    assert not is_sampled_loop_unstable(tutorial_robot, q_start, 0.02, PERIOD, K_RATIO)
    assert is_sampled_loop_unstable(tutorial_robot, q_start, 0.15, PERIOD, K_RATIO)
    # Controlled at 1 kHz the same large gain is stable (the threshold is 10 times higher).
    assert not is_sampled_loop_unstable(tutorial_robot, q_start, 0.15, 0.001, K_RATIO)


def test_one_sample_delay_simulated_threshold_matches_prediction(tutorial_robot, q_start):
    """With the command applied one period late, simulation and eigenvalues agree (2 %)."""
    delayed = critical_gain(tutorial_robot, q_start, PERIOD, K_RATIO, delay=1)
    simulated = simulated_critical_gain(tutorial_robot, q_start, PERIOD, K_RATIO, low=0.005,
                                        high=0.5, delay=1)
    assert simulated == pytest.approx(delayed, rel=0.02)


def test_bracket_without_the_threshold(tutorial_robot, q_start):
    """A bracket whose low end is already unstable raises InvalidInputError."""
    with pytest.raises(InvalidInputError,
                       match=r"^the bracket \[0.15, 0.2\] N m/rad does not contain the "
                             r"stability threshold$"):
        simulated_critical_gain(tutorial_robot, q_start, PERIOD, K_RATIO, low=0.15, high=0.2)
