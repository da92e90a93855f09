"""Model-based laws run in one backend call and give the samples of the per-tick path.

The reference is the same controller called by the simulator at every tick (a subclass
whose ``torque`` is the parent's: the loop cannot hand it to the backend as data), on
the same backend; and the Python backend for the compiled one.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import pinfivebar
from pinfivebar import (ComputedTorqueController, FeedforwardPDController, FiveBarGeometry,
                        GravityCompensatedPDController, PDController, minimum_jerk, simulate)
from pinfivebar.tutorial import tutorial_reference


def per_tick(cls):
    """The same law, called at each tick (torque overridden, so not handed over as data)."""

    class PerTick(cls):
        def torque(self, t, q, v):  # noqa: D102
            return super().torque(t, q, v)

    return PerTick


@pytest.fixture(scope="module")
def vertical(tmp_path_factory, backend):
    """The DexTAR-like five-bar standing up (gravity in its plane) and a reach of it."""
    path = FiveBarGeometry.vertical().write_urdf(tmp_path_factory.mktemp("v") / "v.urdf")
    robot = pinfivebar.load_robot(path, gravity=(0.0, -9.81, 0.0))
    return robot, minimum_jerk([-0.05, 0.30], [0.08, 0.20], 2.0)


CASES = {
    "feedforward": (FeedforwardPDController, (0.02, 2.0)),
    "computed torque": (ComputedTorqueController, (400.0, 40.0)),
    "gravity pd": (GravityCompensatedPDController, (0.02, 2.0)),
    "pd": (PDController, (0.02, 2.0)),
}


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("options", [{}, {"control_period": 0.01},
                                     {"control_period": 0.005, "torque_limit": 0.05},
                                     {"integrator": "semi-implicit-euler"},
                                     {"control_delay": 1},
                                     {"control_period": 0.005, "control_delay": 2,
                                      "torque_limit": 0.05}])
def test_model_law_equals_the_per_tick_path(tutorial_robot, name, options):
    """Tutorial reach: same status, samples (1e-12 rad) and commands as per-tick calls."""
    cls, gains = CASES[name]
    controller = cls(tutorial_reference(), *gains)
    res = simulate(tutorial_robot, controller, **options)
    controller.bind(tutorial_robot, res.t)
    assert controller.model_law() is not None  # the one-call path ran
    want = simulate(tutorial_robot, per_tick(cls)(tutorial_reference(), *gains), **options)
    assert (res.status, res.reason) == (want.status, want.reason)
    np.testing.assert_allclose(res.q, want.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.v, want.v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.tau_commanded, want.tau_commanded, rtol=0, atol=1e-9)
    if "torque_limit" in options:
        assert res.saturated.any()


@pytest.mark.parametrize("name", sorted(CASES))
def test_model_law_with_gravity_in_the_plane(vertical, name):
    """The vertical five-bar: gravity terms inside the law (b(q, v), b(q, 0))."""
    robot, ref = vertical
    cls = CASES[name][0]
    gains = (400.0, 40.0) if cls is ComputedTorqueController else (50.0, 1.0)
    res = simulate(robot, cls(ref, *gains), control_period=0.002)
    want = simulate(robot, per_tick(cls)(ref, *gains), control_period=0.002)
    assert res.ok and want.ok
    np.testing.assert_allclose(res.q, want.q, rtol=0, atol=1e-12)


def test_joint_space_feedforward(tutorial_robot):
    """A joint-space reference: the law's acceleration is the reference's own."""
    q0 = tutorial_robot.inverse_kinematics([0.273, 0.273])
    q1 = tutorial_robot.inverse_kinematics([0.073, 0.173])
    ref = minimum_jerk(q0, q1, 2.0, space="joint")
    controller = FeedforwardPDController(ref, 0.02, 2.0)
    res = simulate(tutorial_robot, controller)
    assert controller.model_law().kind == "feedforward-joint"
    want = simulate(tutorial_robot, per_tick(FeedforwardPDController)(ref, 0.02, 2.0))
    np.testing.assert_allclose(res.q, want.q, rtol=0, atol=1e-12)


def test_backward_difference_speeds_stay_per_tick(tutorial_robot):
    """A law with memory (backward-difference speeds) is not handed over as data."""
    controller = ComputedTorqueController(tutorial_reference(), 400.0, 40.0,
                                          velocity_estimate="backward_difference")
    simulate(tutorial_robot, controller, control_period=0.01)
    assert controller.model_law() is None


def test_both_backends_agree(tutorial_urdf):
    """The compiled law and the Python reference backend: 1e-12 rad."""
    runs = [simulate(pinfivebar.load_robot(tutorial_urdf, backend=b),
                     FeedforwardPDController(tutorial_reference(), 0.02, 2.0), control_period=0.01)
            for b in ("python", "compiled")]
    np.testing.assert_allclose(runs[1].q, runs[0].q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs[1].tau_commanded, runs[0].tau_commanded, rtol=0, atol=1e-9)


def _numbers(text: str) -> tuple[str, list[float]]:
    """A message with its numbers taken out, and the numbers."""
    pattern = r"-?\d+\.\d+(?:e[-+]\d+)?"
    return re.sub(pattern, "#", text), [float(x) for x in re.findall(pattern, text)]


def test_task_feedforward_into_a_type1_singularity(general_geometry, tmp_path, backend):
    """A reach that stretches a leg ends diverged at the same sample on every path.

    The general five-bar's left leg, with singular_tolerance 0.2 (the path itself stays
    above the planner's 1e-2): the law meets the type 1 singularity before the end. The
    one-call run, the per-tick path and the Python backend's run end diverged at the same
    sample, the first whose |det J| / (l1_L l1_R) is below 0.2, with the same reason.
    """
    path = general_geometry.write_urdf(tmp_path / "general.urdf")
    settings = pinfivebar.Settings(singular_tolerance=0.2)
    robot = pinfivebar.load_robot(path, backend=backend, settings=settings)
    reference = pinfivebar.load_robot(path, backend="python", settings=settings)
    legs = robot.legs
    motor, out = np.asarray(legs.left.motor), np.array([np.cos(0.5), np.sin(0.5)])
    reach = legs.left.proximal + legs.left.distal
    ref = minimum_jerk(motor + 0.81 * reach * out, motor + 0.9986 * reach * out, 1.0)
    runs = [simulate(robot, FeedforwardPDController(ref, 0.5, 0.05)),
            simulate(robot, per_tick(FeedforwardPDController)(ref, 0.5, 0.05)),
            simulate(reference, FeedforwardPDController(ref, 0.5, 0.05))]
    want = runs[0]
    assert want.status == "diverged"
    assert want.reason.startswith("the controller failed: serial (type 1) singularity at q = ")
    text, values = _numbers(want.reason)
    for res in runs[1:]:
        assert (res.status, len(res.t), res.diverged_at) == (want.status, len(want.t),
                                                              want.diverged_at)
        got_text, got_values = _numbers(res.reason)
        assert got_text == text
        np.testing.assert_allclose(got_values, values, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(res.q_full, want.q_full, rtol=0, atol=1e-12)
    # Independently: the Jacobian of the robot at the samples of the last two ticks.
    scale = legs.left.proximal * legs.right.proximal
    measure = [abs(np.linalg.det(robot.jacobian(q))) / scale for q in want.q[-2:]]
    assert measure[0] >= 0.2 > measure[1]
    assert len(want.t) < len(ref.sample(np.arange(0.0, 1.0, 1e-3)).position)
