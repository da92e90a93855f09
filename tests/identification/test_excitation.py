"""Excitation trajectories: the series, its constraints checked densely, its optimisation.

- the analytic speeds and accelerations against central differences of the angles, and
  the period;
- at 4000 samples of a period (the optimisation saw 36): the loop closes, type 1 and
  |type 2| measures (``singularity_measures``) stay above the margin with the centre's
  working and assembly modes, the endpoint round-trips through the robot's inverse
  kinematics, speeds and nominal torques stay within the URDF limits;
- explicit speed and acceleration bounds are met;
- the optimisation lowers the condition number, and the number reported is the one of
  the stacked base regressor (recomputed here);
- as a controller reference it samples the series.
"""

from __future__ import annotations

import numpy as np
import pytest

import pinfivebar
from pinfivebar.identification import (
    DerivativeFilter,
    ExcitationPath,
    MotorRegressor,
    base_parameters,
    excitation_trajectory,
    friction_regressor,
)


def test_analytic_derivatives_and_period(case):
    ex = case.excitation
    t = np.linspace(0.0, ex.period, 97)
    h = 1e-5
    s = ex.sample(t)
    np.testing.assert_allclose(s.velocity, (ex.q(t + h) - ex.q(t - h)) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.acceleration, (ex.v(t + h) - ex.v(t - h)) / (2 * h),
                               atol=1e-5)
    np.testing.assert_allclose(ex.q(t + ex.period), s.position, atol=1e-12)
    grid = np.arange(400) * ex.period / 400
    np.testing.assert_allclose(ex.q(grid).mean(axis=0), ex.centre, atol=1e-12)  # centred
    one = ex.sample(0.3)
    assert one.position.shape == (2,)
    np.testing.assert_array_equal(one.position, ex.q(np.array([0.3]))[0])


def test_excitation_stays_in_the_workspace_away_from_singularities(case):
    robot, ex = case.nominal, case.excitation
    margin = 0.2  # excitation_trajectory's default
    s = ex.sample(np.linspace(0.0, ex.period, 4000, endpoint=False))
    centre = pinfivebar.singularity_measures(robot, ex.centre)
    signs = np.sign([*centre.legs, centre.type2])
    for k, q in enumerate(s.position):
        m = pinfivebar.singularity_measures(robot, q)
        assert m.type1 >= margin and abs(m.type2) >= margin, (k, m)
        np.testing.assert_array_equal(np.sign([*m.legs, m.type2]), signs)
        if k % 40 == 0:
            back = robot.inverse_kinematics(robot.endpoint(q))
            np.testing.assert_allclose(np.angle(np.exp(1j * (back - q))), 0.0, atol=1e-8)
    assert np.all(np.abs(s.velocity) <= robot.velocity_limit)
    tau = np.array([robot.inverse_dynamics(*state) for state in zip(*s, strict=True)])
    assert np.all(np.abs(tau) <= robot.effort_limit)


def test_explicit_bounds_are_met(case):
    ex = excitation_trajectory(case.nominal, 4.0, 3, max_speed=0.8, max_acceleration=2.0,
                               margin=0.3, max_evaluations=60, seed=4)
    s = ex.sample(np.linspace(0.0, ex.period, 3000))
    assert np.abs(s.velocity).max() <= 0.8 and np.abs(s.acceleration).max() <= 2.0
    for q in s.position[::10]:
        m = pinfivebar.singularity_measures(case.nominal, q)
        assert m.type1 >= 0.3 and abs(m.type2) >= 0.3


def test_optimisation_lowers_the_condition_number(case):
    ex = case.excitation
    assert ex.condition_number < 0.8 * ex.initial_condition_number
    # The reported number is that of [W_B | friction] stacked on the optimisation grid.
    t = np.arange(12 * ex.harmonics) * ex.period / (12 * ex.harmonics)
    s = ex.sample(t)
    base = base_parameters(case.nominal)
    w = MotorRegressor(case.nominal)(*s)[..., base.columns]
    stacked = np.concatenate([w, friction_regressor(s.velocity)], axis=2).reshape(
        -1, base.rank + 4)
    assert np.linalg.cond(stacked) == pytest.approx(ex.condition_number, rel=1e-9)


def test_reference_for_controllers(case):
    ex = case.excitation
    ref = ex.reference(2)
    assert isinstance(ref, ExcitationPath) and isinstance(ref, pinfivebar.MinimumJerkPath)
    assert ref.space == "joint" and ref.duration == pytest.approx(2 * ex.period)
    t = np.linspace(0.0, 2 * ex.period, 50)
    for got, want in zip(ref.sample(t), ex.sample(t), strict=True):
        np.testing.assert_array_equal(got, want)
    after = ref.sample(3 * ex.period)
    np.testing.assert_array_equal(after.position, ex.q(2 * ex.period))
    np.testing.assert_array_equal(ref.goal, ex.q(2 * ex.period))
    assert ex.derivative_filter() == DerivativeFilter(cutoff=10.0 * ex.harmonics / ex.period)
