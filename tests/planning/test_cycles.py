"""Pick-and-place cycles (planning.pick_and_place) on the lab's DexTAR-like robot.

The torques of both legs are checked at 1 kHz through the controllers' own path mapping
and Robot.motor_torque (friction included), independently of the planner's terms; the
blend search is checked against cycles planned at given radii.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinfivebar.control.controllers import reference_samples
from pinfivebar.exceptions import InvalidInputError
from pinfivebar.planning.cycles import ADEPT_CYCLE, pick_and_place

HEIGHT, ACROSS = ADEPT_CYCLE
PICK, PLACE = np.array([-ACROSS / 2, 0.325]), np.array([ACROSS / 2, 0.325])


def _peak_torque(robot, reference) -> float:
    times = np.arange(reference.start_time, reference.end_time, 1e-3)[1:]
    ref = reference_samples(robot, reference, times)
    return max(float(np.max(np.abs(robot.motor_torque(q, v, a) / robot.effort_limit)))
               for q, v, a in zip(ref.q, ref.v, ref.a, strict=True))


def test_cycle_within_limits_with_stops_at_pick_and_place(lab_robot):
    cycle = pick_and_place(lab_robot, PICK, PLACE, HEIGHT, blend=0.02, grid=40)
    assert cycle.cycle_time == pytest.approx(cycle.outbound.duration + cycle.inbound.duration)
    assert cycle.inbound.start_time == pytest.approx(cycle.outbound.end_time)
    ratio = _peak_torque(lab_robot, cycle)
    assert 0.98 <= ratio <= 1 + 1e-6
    for t, point in ((cycle.start_time, PICK), (cycle.outbound.end_time, PLACE),
                     (cycle.end_time, PICK)):
        sample = cycle.sample(t)
        np.testing.assert_allclose(sample.position, point, atol=1e-12)
        np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-12)
    # The lift: the path rises HEIGHT above the pick (up is against gravity, +y).
    top = cycle.sample(np.linspace(cycle.start_time, cycle.outbound.end_time, 400)).position
    assert top[:, 1].max() == pytest.approx(PICK[1] + HEIGHT, abs=1e-9)


@pytest.mark.slow  # some 30 timings of a cycle: 25 s on the Python backend
def test_blend_search_beats_given_radii(lab_robot):
    best = pick_and_place(lab_robot, PICK, PLACE, HEIGHT, grid=40)
    assert 0.0 < best.blend <= HEIGHT
    i = int(np.argmin(best.searched[:, 1]))
    assert best.searched[i, 0] == best.blend
    # The search times each radius on a grid half as fine (20 intervals).
    for radius in (0.005, 0.0125):
        given = pick_and_place(lab_robot, PICK, PLACE, HEIGHT, blend=radius, grid=20)
        assert best.searched[i, 1] <= given.cycle_time * (1 + 1e-9)
    final = pick_and_place(lab_robot, PICK, PLACE, HEIGHT, blend=best.blend, grid=40)
    assert best.cycle_time == pytest.approx(final.cycle_time, rel=1e-12)


def test_payload_on_the_outbound_leg(lab_robot):
    empty = pick_and_place(lab_robot, PICK, PLACE, HEIGHT, blend=0.02, grid=40)
    loaded = pick_and_place(lab_robot, PICK, PLACE, HEIGHT, blend=0.02, payload=1.0, grid=40)
    assert loaded.outbound.duration > empty.outbound.duration
    assert loaded.inbound.duration == pytest.approx(empty.inbound.duration, rel=1e-9)
    assert _peak_torque(lab_robot.with_payload(1.0), loaded.outbound) <= 1 + 1e-6


@pytest.mark.parametrize("kwargs, match", [
    ({"blend": 0.03}, "blend must be <="),
    ({"blend": -0.01}, "blend"),
    ({"up": [0.0, 2.0]}, "unit vector"),
])
def test_bad_input(lab_robot, kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        pick_and_place(lab_robot, PICK, PLACE, HEIGHT, **kwargs)


def test_same_points_refused(lab_robot):
    with pytest.raises(InvalidInputError, match="must differ"):
        pick_and_place(lab_robot, PICK, PICK, HEIGHT)
