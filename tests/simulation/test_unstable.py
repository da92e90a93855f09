"""Runs that end but are not stable get status "unstable"; torque limits given per run.

The references: the sampled loop's stability bound (K ~ 0.091 at 100 Hz, ~0.045 with a
one-sample delay, tests/simulation/test_thresholds.py), the same runs without saturation
(which blow up), and a robot whose URDF carries the limit that ``torque_limit`` imposes.
"""

from __future__ import annotations

import numpy as np
import pytest

import pinfivebar
from pinfivebar import (FeedforwardPDController, FiveBarGeometry, InvalidInputError,
                        PDController, simulate)
from pinfivebar.tutorial import tutorial_reference
from pinfivebar.simulation.sweep import SerialExecutor, gain_sweep


def pd(gain):
    return PDController(tutorial_reference(), gain, 100.0 * gain)


@pytest.mark.parametrize("gain", [0.2, 0.3])
def test_saturated_limit_cycle_above_the_bound_is_unstable(tutorial_robot, gain):
    """K = 0.2, 0.3 at 100 Hz with the URDF's 5 N m: a limit cycle, no longer "ok"."""
    res = simulate(tutorial_robot, pd(gain), control_period=0.01)
    assert res.status == "unstable" and not res.ok
    assert res.reason.startswith("the torque command of motor")
    assert res.t[-1] == pytest.approx(2.0)  # it ran to the end
    assert np.isnan(res.diverged_at)
    assert res.summary()["saturated_fraction"] > 0.9
    # without the clipping the same loop blows up within 0.3 s
    free = simulate(tutorial_robot, pd(gain), control_period=0.01, saturate=False)
    assert free.status == "diverged" and free.diverged_at < 0.3


def test_delayed_loop_above_its_bound_is_unstable(tutorial_robot):
    """K = 0.07 at 100 Hz with a one-sample delay (bound ~0.045), over 6 s."""
    res = simulate(tutorial_robot, pd(0.07), control_period=0.01, control_delay=1,
                   duration=6.0)
    assert res.status == "unstable"


@pytest.mark.parametrize("controller, period, delay", [
    ("feedback", 0.01, 0), ("feedback", None, 0), ("feedforward", 0.01, 0),
    ("feedforward", None, 0), ("feedback", 0.01, 1)])
def test_tutorial_runs_below_the_bound_stay_ok(tutorial_robot, controller, period, delay):
    """The tutorial's K = 0.02 (and K = 0.08 at 100 Hz, just below 0.091) stay "ok"."""
    cls = {"feedback": PDController, "feedforward": FeedforwardPDController}[controller]
    for gain in (0.02, 0.08 if delay == 0 and period else 0.02):
        res = simulate(tutorial_robot, cls(tutorial_reference(), gain, 100.0 * gain),
                       control_period=period, control_delay=delay)
        assert res.status == "ok", res.reason


@pytest.mark.usefixtures("backend")
def test_sweep_rows_report_unstable_and_saturation(tutorial_urdf):
    """gain_sweep saturates by default like simulate, and says so in each row."""
    rows = gain_sweep(tutorial_urdf, tutorial_reference(), [0.02, 0.3], controllers=["feedback"],
                      control_periods=[0.01], executor=SerialExecutor()).rows
    assert [r.status for r in rows] == ["ok", "unstable"]
    assert rows[0].saturated_fraction == 0.0 and rows[1].saturated_fraction > 0.9


def test_torque_limit_equals_a_urdf_limit(tmp_path, tutorial_robot):
    """torque_limit = 0.01 N m gives the run of a robot whose URDF limit is 0.01 N m."""
    tut = FiveBarGeometry.tutorial()
    weak = FiveBarGeometry(tut.base_separation, tut.proximal_left, tut.distal_left,
                           tut.proximal_right, tut.distal_right, motor_effort_limit=0.01)
    robot = pinfivebar.load_robot(weak.write_urdf(tmp_path / "weak.urdf"))
    want = simulate(robot, pd(0.02))
    got = simulate(tutorial_robot, pd(0.02), torque_limit=0.01)
    assert got.saturated.any() and np.max(np.abs(got.tau)) <= 0.01
    np.testing.assert_array_equal(got.q, want.q)
    np.testing.assert_array_equal(got.tau, want.tau)


def test_torque_limit_per_motor_and_infinite(tutorial_robot):
    """One limit per motor clips each motor at its own; inf is no limit at all."""
    got = simulate(tutorial_robot, pd(0.02), torque_limit=[0.01, np.inf])
    assert np.max(np.abs(got.tau[:, 0])) <= 0.01 and got.saturated[:, 0].any()
    assert not got.saturated[:, 1].any()
    free = simulate(tutorial_robot, pd(0.02), torque_limit=np.inf)
    unlimited = simulate(tutorial_robot, pd(0.02), saturate=False)
    np.testing.assert_array_equal(free.q, unlimited.q)


@pytest.mark.parametrize("kwargs, message", [
    ({"torque_limit": 0.0}, r"torque_limit must be > 0 \[N m\] \(inf: none\), got 0.0"),
    ({"torque_limit": -1.0}, r"torque_limit must be > 0"),
    ({"torque_limit": float("nan")}, r"torque_limit must be > 0"),
    ({"torque_limit": [1.0, 2.0, 3.0]}, r"torque_limit must be one number or 2 numbers"),
    ({"torque_limit": "strong"}, r"torque_limit must be one number or 2 numbers"),
    ({"torque_limit": 1.0, "saturate": False}, r"torque_limit = 1.0 needs saturate=True"),
    ({"saturate": "yes"}, r"saturate must be True or False, got 'yes'"),
])
def test_bad_torque_limits_are_refused(tutorial_robot, kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        simulate(tutorial_robot, pd(0.02), **kwargs)


def test_transient_instability_without_limits_is_unstable(tutorial_robot):
    """K = 0.07 at 100 Hz, one-sample delay, no torque limit, 6 s: the loop is above its
    bound at the start pose (~0.045) and calms down later as the inertia grows; it used to
    end "ok" with a 129 mm error. The error is the evidence: far above the tutorial's."""
    res = simulate(tutorial_robot, pd(0.07), control_period=0.01, control_delay=1,
                   duration=6.0, saturate=False)
    assert res.status == "unstable"
    assert res.tracking_error().max > 0.05
    calm = simulate(tutorial_robot, pd(0.04), control_period=0.01, control_delay=1,
                    duration=6.0, saturate=False)
    assert calm.status == "ok" and calm.tracking_error().max < 0.01
