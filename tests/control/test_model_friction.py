"""Model-based controllers use the robot's whole model by default, friction included.

Issue 26, item 3: computed torque on a robot with geared motors and friction left the
friction out unless ``model=robot`` was passed (0.671 mm against 0.071 mm). Now the
built-in law (one backend call, on both backends) adds the joints' friction at the
measured speeds, so it commands what ``model=robot`` -- the robot's own
``motor_torque``, evaluated per tick by a different path -- commands; ``model="nominal"``
keeps the rigid-body law.
"""

from __future__ import annotations

import numpy as np
import pytest

import pinfivebar
from pinfivebar import ComputedTorqueController, FeedforwardPDController, MotorModel
from pinfivebar.exceptions import InvalidInputError

MOTOR = MotorModel(rotor_inertia=2e-5, gear_ratio=10.0, viscous_friction=0.05,
                   coulomb_friction=0.08)


@pytest.fixture(scope="module")
def geared(tutorial_urdf, backend):
    return pinfivebar.load_robot(tutorial_urdf, backend=backend).with_motors(MOTOR)


def _reach():
    return pinfivebar.minimum_jerk([0.273, 0.273], [0.073, 0.173], 0.8)


def test_computed_torque_default_is_the_whole_model(geared):
    default = pinfivebar.simulate(geared, ComputedTorqueController(_reach(), 400.0, 40.0),
                                  duration=1.0)
    per_tick = pinfivebar.simulate(
        geared, ComputedTorqueController(_reach(), 400.0, 40.0, model=geared), duration=1.0)
    nominal = pinfivebar.simulate(
        geared, ComputedTorqueController(_reach(), 400.0, 40.0, model="nominal"),
        duration=1.0)
    assert default.ok and per_tick.ok and nominal.ok
    np.testing.assert_allclose(default.tau_commanded, per_tick.tau_commanded, atol=1e-9)
    np.testing.assert_allclose(default.q, per_tick.q, atol=1e-10)
    assert default.tracking_error().max < 0.2 * nominal.tracking_error().max


def test_feedforward_default_compensates_friction(geared):
    ff = pinfivebar.simulate(geared, FeedforwardPDController(_reach(), 0.02, 2.0), duration=1.0)
    nominal = pinfivebar.simulate(
        geared, FeedforwardPDController(_reach(), 0.02, 2.0, model="nominal"), duration=1.0)
    assert ff.tracking_error().max < 0.5 * nominal.tracking_error().max
    # The command is H a_ff + b + pd plus the friction at the measured speed.
    i = 300
    q, v = ff.q[i], ff.v[i]
    controller = FeedforwardPDController(_reach(), 0.02, 2.0)
    controller.bind(geared, ff.t)
    np.testing.assert_allclose(controller.torque(ff.t[i], q, v), ff.tau_commanded[i],
                               atol=1e-9)
    nominal_controller = FeedforwardPDController(_reach(), 0.02, 2.0, model="nominal")
    nominal_controller.bind(geared, ff.t)
    np.testing.assert_allclose(
        controller.torque(ff.t[i], q, v) - nominal_controller.torque(ff.t[i], q, v),
        geared.friction_torque(q, v), atol=1e-12)


@pytest.mark.parametrize("make", [
    lambda: ComputedTorqueController(_reach(), 1.0, 1.0, model="exact"),
    lambda: FeedforwardPDController(_reach(), 1.0, 1.0, model=None),
])
def test_bad_model(make):
    with pytest.raises(InvalidInputError, match="model must be one of"):
        make()
