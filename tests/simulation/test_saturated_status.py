"""A run whose motors sit at their limits and miss the reference ends ``"saturated"``.

The case of issue 23, on a lab five-bar written here (0.118 m between the motors,
0.22/0.28 m links, gravity in the plane, 6 N m motors): computed torque with stiff gains
on a 0.1 s reach across the workspace, which needs five times the motors' torque.

- It is ``"saturated"``, not ok, through the API (both backends, the same reason) and
  through the CLI (non-zero exit code, the reason printed); the numbers in the reason
  are recomputed here from the result's arrays.
- The same reach in 1 s is ``"ok"``; so is one in 0.22 s that saturates for a while but
  tracks to a fraction of a millimetre (the error, not the saturation alone, decides).
- The rule's two thresholds, in task and in joint space, on results built here.
- ``"unstable"`` keeps its precedence over ``"saturated"``.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import pinfivebar
from pinfivebar import (
    ComputedTorqueController,
    FiveBarGeometry,
    Link,
    PDController,
    SimulationResult,
    minimum_jerk,
    simulate,
)
from pinfivebar.apps.cli import main
from pinfivebar.planning.feasibility import check_feasible
from pinfivebar.simulation.result import (
    SATURATION_ERROR_TOLERANCE,
    SATURATION_FRACTION,
    SATURATION_JOINT_ERROR_TOLERANCE,
    STATUSES,
    saturation_reason,
)
from pinfivebar.tutorial import tutorial_reference

START, GOAL = [-0.1525, 0.325], [0.1525, 0.325]  # the reach [m]
KP, KD = 3948.0, 125.7  # the gains: 10 Hz critically damped [1/s^2], [1/s]


@pytest.fixture(scope="module")
def lab_urdf(tmp_path_factory):
    """The lab robot of the issue, without its gearboxes: 6 N m motors, vertical."""
    proximal, distal = Link.uniform_bar(0.22, 0.4), Link.uniform_bar(0.28, 0.6)
    geometry = FiveBarGeometry(0.118, proximal, distal, proximal, distal,
                               gravity=(0.0, -9.81, 0.0), motor_effort_limit=6.0,
                               name="lab_fivebar")
    return geometry.write_urdf(tmp_path_factory.mktemp("lab") / "lab_fivebar.urdf")


@pytest.fixture(scope="module")
def lab_robot(lab_urdf, backend):
    """The lab robot on the backend under test."""
    robot = pinfivebar.load_robot(lab_urdf)
    np.testing.assert_array_equal(robot.effort_limit, [6.0, 6.0])
    return robot


def run(robot, duration):
    """Computed torque with the issue's gains on its reach of ``duration`` [s]."""
    return simulate(robot, ComputedTorqueController(minimum_jerk(START, GOAL, duration), KP, KD))


def reason_numbers(res) -> tuple[str, str, str]:
    """The saturated share and the RMS and max endpoint error [mm] as the reason prints them."""
    fraction = np.mean(np.any(np.abs(res.tau_commanded) > 6.0, axis=1))
    err = np.linalg.norm(res.x - res.x_desired, axis=1) * 1e3
    return (f"{fraction:.1%} of the samples", f"RMS {np.sqrt(np.mean(err**2)):.1f} mm",
            f"max {err.max():.1f} mm")


# ------------------------------------------------------------------------ the API
def test_too_fast_a_reach_is_saturated(lab_robot, tmp_path):
    """The 0.1 s reach: infeasible by planning's check, saturated and off by > 10 mm."""
    reach = minimum_jerk(START, GOAL, 0.1)
    assert check_feasible(lab_robot, reach).torque_ratio > 2.0
    res = run(lab_robot, 0.1)
    assert res.status == "saturated" and not res.ok
    assert np.isnan(res.diverged_at) and res.t[-1] == pytest.approx(0.1)  # it ran to the end
    fraction, rms, worst = reason_numbers(res)
    assert np.mean(np.any(res.saturated, axis=1)) > 0.9
    assert res.tracking_error().max > 0.1
    assert res.reason.startswith(f"the torque was saturated at {fraction} (>= 5%) and the run "
                                 f"missed its reference: endpoint error {rms}, {worst} > 10 mm")
    assert res.summary()["status"] == "saturated"
    again = SimulationResult.load(res.save(tmp_path / "saturated.npz"))
    assert (again.status, again.reason) == (res.status, res.reason) and not again.ok


def test_the_status_is_the_same_on_both_backends(lab_urdf):
    """Decided from the arrays: the same status and reason (to the printed digit)."""
    results = [run(pinfivebar.load_robot(lab_urdf, backend=name), 0.1)
               for name in ("python", "compiled")]
    assert [r.status for r in results] == ["saturated", "saturated"]
    assert results[0].reason == results[1].reason


def test_the_same_reach_slowly_is_ok(lab_robot):
    """In 1 s the reach fits the motors: tracked to < 0.1 mm, "ok"."""
    reach = minimum_jerk(START, GOAL, 1.0)
    assert check_feasible(lab_robot, reach)
    res = run(lab_robot, 1.0)
    assert res.status == "ok" and res.ok and res.reason == ""
    assert res.tracking_error().max < 1e-4


def test_saturating_while_tracking_is_ok(lab_robot):
    """0.22 s needs a little more than 6 N m: clipped at >= 5 % of the samples, still on track."""
    assert not check_feasible(lab_robot, minimum_jerk(START, GOAL, 0.22))
    res = run(lab_robot, 0.22)
    assert np.mean(np.any(res.saturated, axis=1)) >= SATURATION_FRACTION
    assert res.tracking_error().max < SATURATION_ERROR_TOLERANCE
    assert res.status == "ok" and saturation_reason(res) == ""


@pytest.mark.usefixtures("backend")
def test_unstable_keeps_its_precedence(tutorial_urdf):
    """K = 0.3 at 100 Hz: a saturated limit cycle, off by > 10 mm, is "unstable"."""
    res = simulate(tutorial_urdf, PDController.from_tutorial_gains(tutorial_reference(), 0.3, 100),
                   control_period=0.01)
    assert res.status == "unstable" and res.reason.startswith("the torque command of motor ")
    assert saturation_reason(res) != ""  # it would be "saturated" were it stable


# ---------------------------------------------------------------------- the rule
def synthetic(n_samples=1000, saturated=0, error=0.0, joint=False) -> SimulationResult:
    """A result with ``saturated`` clipped samples and a constant ``error`` [m] or [rad]."""
    t = np.linspace(0.0, 1.0, n_samples)
    q = np.zeros((n_samples, 2))
    clipped = np.zeros((n_samples, 2), dtype=bool)
    clipped[:saturated, 1] = True
    x = np.zeros((n_samples, 2))
    x_desired = x + [error, 0.0]
    q_desired = q.copy()
    if joint:
        x = x_desired = np.full((n_samples, 2), np.nan)
        q_desired = q + [0.0, error]
    return SimulationResult(
        t=t, q=q, v=q, tau=q, tau_commanded=q, saturated=clipped, x=x, q_desired=q_desired,
        v_desired=q, x_desired=x_desired, q_full=np.zeros((n_samples, 4)),
        closure_residual=np.zeros(n_samples), status="ok", diverged_at=np.nan, reason="",
        controller="test", dt=1e-3, control_period=1e-3, robot_source="",
        q_measured=np.empty((0, 2)), v_measured=np.empty((0, 2)))


@pytest.mark.parametrize("joint, tolerance, errors", [
    (False, SATURATION_ERROR_TOLERANCE, "endpoint error RMS 10.1 mm, max 10.1 mm > 10 mm"),
    (True, SATURATION_JOINT_ERROR_TOLERANCE,
     "joint error RMS 0.0505 rad, max 0.0505 rad > 0.05 rad"),
])
def test_the_rule_needs_both_saturation_and_error(joint, tolerance, errors):
    """>= 5 % of the samples clipped and an error above the tolerance; either alone is ok."""
    assert (SATURATION_FRACTION, SATURATION_ERROR_TOLERANCE,
            SATURATION_JOINT_ERROR_TOLERANCE) == (0.05, 0.01, 0.05)
    big, small = 1.01 * tolerance, 0.99 * tolerance
    assert saturation_reason(synthetic(saturated=50, error=big, joint=joint)).startswith(
        f"the torque was saturated at 5.0% of the samples (>= 5%) and the run missed its "
        f"reference: {errors} (the motors, at their limits, could not follow it")
    assert saturation_reason(synthetic(saturated=49, error=big, joint=joint)) == ""
    assert saturation_reason(synthetic(saturated=1000, error=small, joint=joint)) == ""
    assert saturation_reason(synthetic(saturated=0, error=100 * tolerance, joint=joint)) == ""


def test_saturated_is_a_status_a_file_may_hold(tmp_path):
    """A saved "saturated" result loads back (the status is among STATUSES)."""
    assert STATUSES == ("ok", "saturated", "unstable", "diverged")
    res = dataclasses.replace(synthetic(saturated=500, error=0.05), status="saturated",
                              reason="r")
    again = SimulationResult.load(res.save(tmp_path / "r.npz"))
    assert again.status == "saturated" and not again.ok


# ------------------------------------------------------------------- the command line
@pytest.mark.usefixtures("backend")
def test_cli_exits_non_zero_for_a_saturated_run(lab_urdf, tmp_path, capsys):
    """The issue's command: the status and reason printed, exit code 1, outputs written."""
    argv = ["simulate", "--robot", str(lab_urdf), "--start", *map(str, START), "--goal",
            *map(str, GOAL), "--controller", "computed-torque", "--kp", str(KP), "--kd", str(KD)]
    out = tmp_path / "fast"
    assert main([*argv, "--duration", "0.1", "--out", str(out)]) == 1
    line = capsys.readouterr().out
    res = SimulationResult.load(out / "result.npz")
    fraction, rms, worst = reason_numbers(res)
    assert line.startswith(f"saturated (the torque was saturated at {fraction} (>= 5%) and "
                           f"the run missed its reference: endpoint error {rms}, {worst} > 10 mm")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "saturated" and summary["reason"] == res.reason
    assert main([*argv, "--duration", "1.0", "--out", str(tmp_path / "slow")]) == 0
    assert capsys.readouterr().out.startswith("ok; torque saturated at 0% of the samples")
