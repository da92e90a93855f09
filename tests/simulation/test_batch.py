"""simulate_batch: the results of simulate() run one after the other, in order."""

from __future__ import annotations

import numpy as np
import pytest

import pinfivebar
from pinfivebar import (FeedforwardPDController, InvalidInputError, PDController, simulate,
                        simulate_batch)
from pinfivebar.tutorial import tutorial_reference


def controllers(gains):
    return [(FeedforwardPDController if i % 2 else PDController)(tutorial_reference(), g, 100 * g)
            for i, g in enumerate(gains)]


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_batch_equals_sequential_runs(tutorial_robot, threads):
    gains = [0.01, 0.02, 0.03, 0.05, 0.08]
    options = [{"control_period": 0.01 if i % 3 else None} for i in range(len(gains))]
    got = simulate_batch(tutorial_robot, controllers(gains), threads=threads, options=options,
                         duration=0.5)
    want = [simulate(tutorial_robot, c, duration=0.5, **o)
            for c, o in zip(controllers(gains), options, strict=True)]
    assert [r.controller for r in got] == [r.controller for r in want]
    for a, b in zip(got, want, strict=True):
        assert (a.status, a.reason, a.control_period) == (b.status, b.reason, b.control_period)
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.tau, b.tau)


def test_empty_batch(tutorial_robot):
    assert simulate_batch(tutorial_robot, []) == []


@pytest.mark.parametrize("kwargs, message", [
    ({"threads": 0}, r"threads must be a whole number >= 1, got 0"),
    ({"threads": 1.5}, r"threads must be a whole number >= 1, got 1.5"),
    ({"options": [{}]}, r"options has 1 entries for 2 controllers"),
])
def test_bad_batch_arguments(tutorial_robot, kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        simulate_batch(tutorial_robot, controllers([0.02, 0.03]), **kwargs)


def test_a_failing_run_raises_its_error(tutorial_robot):
    with pytest.raises(InvalidInputError, match=r"unknown integrator 'x'"):
        simulate_batch(tutorial_robot, controllers([0.02, 0.03]), threads=2, integrator="x")


def test_not_a_robot_is_refused():
    with pytest.raises(InvalidInputError, match=r"simulate_batch needs a loaded Robot, got str"):
        simulate_batch("robots/fivebar.urdf", [])


@pytest.mark.parametrize("velocity_estimate", ["measured", "backward_difference"])
def test_one_controller_given_several_times(tutorial_robot, velocity_estimate):
    """Issue 27 theme 1: the same controller object in a batch gives its serial run."""
    controller = pinfivebar.GravityCompensatedPDController(
        tutorial_reference(), 0.02, 2.0, velocity_estimate=velocity_estimate)
    options = [{"duration": d} for d in (0.3, 0.4, 0.3, 0.5)]
    got = simulate_batch(tutorial_robot, [controller] * len(options), threads=4,
                         options=options)
    for result, o in zip(got, options, strict=True):
        want = simulate(tutorial_robot, controller, **o)
        np.testing.assert_array_equal(result.q, want.q)
        np.testing.assert_array_equal(result.tau, want.tau)


#: simulate's keyword arguments, as its documentation lists them.
SIMULATE_KEYWORDS = ("duration, dt, control_period, control_delay, q0, v0, free_v0, "
                     "saturate, torque_limit, max_speed, max_error, integrator, sensor, "
                     "endpoint_force, force_frame")


@pytest.mark.parametrize("kwargs, message", [
    ({"executor": 5},  # used to be simulate's raw TypeError
     "simulate_batch: unknown keyword argument 'executor' (simulate_batch runs on threads of "
     "its own: give threads=<count>; gain_sweep takes an executor); valid: threads, options "
     f"and simulate's {SIMULATE_KEYWORDS}"),
    ({"durration": 0.1},
     "simulate_batch: unknown keyword argument 'durration' (did you mean 'duration'?); valid: "
     f"threads, options and simulate's {SIMULATE_KEYWORDS}"),
    ({"options": [{}, {"dtt": 1e-3}]},
     "simulate_batch: options[1] has unknown keyword argument 'dtt' (did you mean 'dt'?); "
     f"valid: simulate's {SIMULATE_KEYWORDS}"),
])
def test_an_unknown_keyword_is_named_with_the_valid_ones(tutorial_robot, kwargs, message):
    with pytest.raises(InvalidInputError) as info:
        simulate_batch(tutorial_robot, controllers([0.02, 0.03]), **kwargs)
    assert str(info.value) == message
