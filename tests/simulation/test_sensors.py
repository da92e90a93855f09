"""Encoders: the controller reads quantised, noisy angles and speeds estimated from them.

References: the readings recomputed here from the true angles of the result (rounding to
the encoder's lines, the backward difference, the low-pass recursion), the noise's sample
statistics, and a fine noise-free encoder against the true-state controller that
differentiates the angles itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pinfivebar as pf
from pinfivebar.exceptions import InvalidInputError

REACH = pf.minimum_jerk([0.273, 0.273], [0.073, 0.173], duration=2.0)
PERIOD = 0.01  # the tutorial's 100 Hz controller
EVERY = 10     # integration steps per control period (dt = 1 ms)


def run(robot, sensor, controller=pf.PDController, K=0.01, **kwargs):
    ctl = controller.from_tutorial_gains(REACH, K=K, k=100, **kwargs)
    return pf.simulate(robot, ctl, control_period=PERIOD, sensor=sensor)


def test_readings_are_the_true_angles_rounded_to_the_lines(tutorial_robot):
    sensor = pf.EncoderModel(counts_per_revolution=20000)
    result = run(tutorial_robot, sensor)
    assert result.status == "ok", result.reason
    ticks = np.arange(0, len(result.t) - 1, EVERY)
    step = 2.0 * math.pi / 20000
    expected = step * np.round(result.q[ticks] / step)
    np.testing.assert_array_equal(result.q_measured[ticks], expected)
    assert np.abs(result.q_measured[ticks] - result.q[ticks]).max() <= step / 2 * (1 + 1e-12)
    # Held until the next tick.
    np.testing.assert_array_equal(result.q_measured[ticks + EVERY - 1], expected)
    # The speed: backward difference of the readings, 0 at the first tick.
    speed = np.vstack([np.zeros(2), np.diff(expected, axis=0) / PERIOD])
    np.testing.assert_allclose(result.v_measured[ticks], speed, rtol=0, atol=1e-12)


def test_low_pass_speed_estimate(tutorial_robot):
    cutoff = 15.0
    result = run(tutorial_robot, pf.EncoderModel(4096, velocity_cutoff=cutoff))
    ticks = np.arange(0, len(result.t) - 1, EVERY)
    raw = np.vstack([np.zeros(2), np.diff(result.q_measured[ticks], axis=0) / PERIOD])
    alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff * PERIOD)
    filtered = np.zeros_like(raw)
    for k in range(len(raw)):
        previous = filtered[k - 1] if k else np.zeros(2)
        filtered[k] = previous + alpha * (raw[k] - previous)
    np.testing.assert_allclose(result.v_measured[ticks], filtered, rtol=0, atol=1e-12)


def test_noise_has_the_stated_spread_and_the_seed_repeats_it(tutorial_robot):
    sensor = pf.EncoderModel(2 ** 40, noise_std=2e-4, seed=7)
    first, again = run(tutorial_robot, sensor), run(tutorial_robot, sensor)
    np.testing.assert_array_equal(first.q_measured, again.q_measured)
    np.testing.assert_array_equal(first.q, again.q)
    ticks = np.arange(0, len(first.t) - 1, EVERY)
    jitter = (first.q_measured[ticks] - first.q[ticks]).ravel()
    assert abs(np.mean(jitter)) < 4 * 2e-4 / math.sqrt(len(jitter))
    assert np.std(jitter) == pytest.approx(2e-4, rel=0.1)
    other = run(tutorial_robot, pf.EncoderModel(2 ** 40, noise_std=2e-4, seed=8))
    assert not np.array_equal(other.q_measured, first.q_measured)


def test_a_fine_encoder_is_the_backward_difference_controller(tutorial_robot):
    fine = run(tutorial_robot, pf.EncoderModel(2 ** 30))
    true_state = pf.simulate(tutorial_robot, pf.PDController.from_tutorial_gains(
        REACH, K=0.01, k=100, velocity_estimate="backward_difference"), control_period=PERIOD)
    assert fine.status == true_state.status == "ok"
    np.testing.assert_allclose(fine.q, true_state.q, rtol=0, atol=1e-7)
    assert true_state.q_measured.shape == (0, 2)


def test_coarse_encoders_track_worse(tutorial_robot):
    errors = [run(tutorial_robot, pf.EncoderModel(counts), controller=pf.FeedforwardPDController
                  ).tracking_error().max for counts in (2 ** 20, 1024, 128)]
    assert errors[0] < errors[1] < errors[2]


def test_model_based_controllers_use_the_readings(tutorial_robot):
    result = run(tutorial_robot, pf.EncoderModel(512, noise_std=1e-3, seed=1),
                 controller=pf.FeedforwardPDController)
    assert result.status in ("ok", "unstable")
    ideal = run(tutorial_robot, None, controller=pf.FeedforwardPDController)
    assert np.abs(result.tau_commanded - ideal.tau_commanded).max() > 1e-4


def test_both_backends_read_the_same(tmp_path):
    sensor = pf.EncoderModel(1024, noise_std=5e-4, seed=3, velocity_cutoff=30.0)
    runs = [run(pf.load_robot(backend=b), sensor, controller=pf.FeedforwardPDController)
            for b in ("python", "compiled")]
    np.testing.assert_array_equal(runs[0].q_measured, runs[1].q_measured)
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=0, atol=1e-12)


def test_saved_result_keeps_the_readings(tutorial_robot, tmp_path):
    result = run(tutorial_robot, pf.EncoderModel(1024, noise_std=1e-4, seed=2))
    loaded = pf.SimulationResult.load(result.save(tmp_path / "r.npz"))
    np.testing.assert_array_equal(loaded.q_measured, result.q_measured)
    np.testing.assert_array_equal(loaded.v_measured, result.v_measured)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"counts_per_revolution": 0},
     "EncoderModel counts_per_revolution must be an integer >= 1 [-], got 0"),
    ({"counts_per_revolution": 10.5},
     "EncoderModel counts_per_revolution must be an integer >= 1 [-], got 10.5"),
    ({"counts_per_revolution": 10, "noise_std": -1.0},
     "EncoderModel noise_std must be finite and >= 0 [rad], got -1.0"),
    ({"counts_per_revolution": 10, "seed": -3},
     "EncoderModel seed must be None or an integer >= 0, got -3"),
    ({"counts_per_revolution": 10, "velocity_cutoff": 0.0},
     "EncoderModel velocity_cutoff must be None or finite and > 0 [Hz], got 0.0"),
])
def test_bad_encoder_parameters(kwargs, message):
    with pytest.raises(InvalidInputError) as info:
        pf.EncoderModel(**kwargs)
    assert str(info.value) == message


def test_a_sensor_must_be_an_encoder_model(tutorial_robot):
    with pytest.raises(InvalidInputError) as info:
        pf.simulate(tutorial_robot, pf.PDController(REACH, 0.01, 1.0), sensor=4096)
    assert str(info.value) == "sensor must be None or a pinfivebar.EncoderModel, got int"


def test_chatter_from_a_coarse_encoder_is_not_instability(tutorial_robot):
    """Readings' noise shakes the command but the loop is stable; K = 0.2 is not."""
    sensor = pf.EncoderModel(2000)
    stable = run(tutorial_robot, sensor, K=0.01)
    assert stable.status == "ok", stable.reason
    ticks = np.arange(0, len(stable.t) - 1, EVERY)
    d2 = np.diff(stable.tau_commanded[ticks], 2, axis=0)
    assert np.sqrt(np.mean(d2 ** 2)) > 0.1 * np.abs(stable.tau_commanded).max()  # it chatters
    unstable = run(tutorial_robot, sensor, K=0.2)
    assert unstable.status == "unstable", unstable.reason
