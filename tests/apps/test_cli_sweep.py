"""``pinfivebar sweep`` at any scale, ``sweep --from`` and ``--end-time`` (issue 26).

Item 2 and the last bullet of item 6, each case first as it failed, then fixed:

- the vertical robot with the tutorial's k = 100 s: the sweep ran its 92 runs, then
  stopped with "error: the sampled loop is unstable for every K in [0.001, 10] ...",
  writing nothing; now it writes its files, exits 0 and says why there is no threshold
  and which k to try;
- k = 0.03 s: "predicted unstable above K = inf" while its 100 Hz runs broke near 90;
  now the threshold found by the eigenvalues, and the runs below it ok, above it not;
- computed torque could not be swept (``--controllers`` refused it); now its natural
  frequency is swept, each row the run of ``ComputedTorqueController(w^2, 2 w)``;
- a sweep's summary could not be replayed; now ``sweep --from`` gives identical rows;
- ``--duration`` also ended the run; now ``--end-time`` sets the run's length, recorded.

Every run goes through ``main(argv)`` in-process on the backend of the test and is
compared with the library called by hand: ``simulate`` with the same controller and
gains, the eigenvalue search of :mod:`pinfivebar.control.stability`.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import pinfivebar
from pinfivebar import (
    ComputedTorqueController,
    FiveBarGeometry,
    PDController,
    SimulationResult,
    minimum_jerk,
    simulate,
)
from pinfivebar.apps.cli import main
from pinfivebar.apps.inputs import CT_SWEEP_FREQUENCIES
from pinfivebar.control.stability import critical_gain, find_critical_gain
from pinfivebar.planning import Path, save_timed_path, time_optimal
from pinfivebar.simulation.sweep import SerialExecutor, gain_sweep

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

PERIOD = 0.01  # the sweep's sampled loop, 100 Hz [s]
VERTICAL_START = [0.0, -0.1466]  # the vertical family's default reach [m]
VERTICAL_GOAL = [-0.0122, -0.2443]
TUTORIAL_START = np.array([0.273, 0.273])
TUTORIAL_GOAL = TUTORIAL_START + np.array([-0.2, -0.1])
SWEEP_FILES = {"sweep.json", "gain_sweep.png", "summary.json"}


def run_main(*argv: str) -> tuple[int, str]:
    """``main(argv)``: its exit code and what it printed on stdout."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(list(argv))
    return code, printed.getvalue()


def refuse(constant: str):
    """``parse_constant`` of strict JSON: a bare NaN or Infinity is an error."""
    raise ValueError(f"bare {constant} in a JSON output")


def read(path) -> dict:
    """A JSON output, strictly (no bare NaN or Infinity)."""
    return json.loads(path.read_text(), parse_constant=refuse)


def one_line_error(capsys, command: str) -> str:
    """The error on stderr (one line, no traceback), without its prefix."""
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, err
    prefix = f"pinfivebar {command}: error: "
    assert err.startswith(prefix), err
    return err[len(prefix):].strip()


@pytest.fixture(scope="module")
def vertical(tmp_path_factory):
    """The vertical family's robot and the motor angles of its reach's start [rad]."""
    urdf = FiveBarGeometry.vertical().write_urdf(tmp_path_factory.mktemp("v") / "v.urdf")
    robot = pinfivebar.load_robot(urdf)
    return robot, robot.inverse_kinematics(VERTICAL_START)


@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_sweep_without_a_threshold_writes_its_runs_and_says_why(tmp_path, vertical):
    """Vertical robot, k = 100 s: exit 0, every file, the reason and a k to try.

    Old: exit 2, "error: the sampled loop is unstable for every K in [0.001, 10] ...",
    no sweep.json. The feedback loop has no stable K (gravity needs more stiffness than
    the derivative gain allows at 100 Hz); feedforward adds gravity at the measured
    angles and has one: each is the search of the library, by controller.
    """
    robot, q = vertical
    out = tmp_path / "sweep"
    code, printed = run_main("sweep", "--robot", "vertical", "--gains", "0.02", "0.05",
                             "--serial", "--out", str(out))
    assert code == 0
    assert SWEEP_FILES <= {p.name for p in out.iterdir()}
    data, summary = read(out / "sweep.json"), read(out / "summary.json")
    assert len(data["rows"]) == 2 * 2 * 2
    none = find_critical_gain(robot, q, PERIOD, 100.0)
    assert not none.found and none.suggested_k == 2.0
    fed = critical_gain(robot, q, PERIOD, 100.0, gravity_compensated=True)
    feedback, feedforward = data["predictions"]["feedback"], data["predictions"]["feedforward"]
    assert (feedback["found"], feedback["threshold"], feedback["message"],
            feedback["suggested_k"]) == (False, None, none.message, 2.0)
    assert feedforward["found"] and feedforward["threshold"] == pytest.approx(fed, rel=1e-9)
    assert data["predicted_threshold_K"] is None  # the two loops do not share one
    assert summary["predictions"] == data["predictions"]
    assert summary["predicted_threshold_K"] is None
    assert f"feedback: no predicted threshold: {none.message} (try --k 2)\n" in printed
    assert (f"feedforward: 100 Hz loop predicted unstable above K = {fed:.4f} N m/rad at the "
            "start pose (eigenvalues)\n") in printed


def test_sweep_finds_the_threshold_above_the_old_bound(tmp_path, vertical):
    """Vertical robot, k = 0.03 s: K* ~ 82 found; 100 Hz runs ok below it, not above.

    Old: "sampled loop predicted unstable above K = inf". The runs at every step (1 kHz)
    stay ok at both gains, their threshold being ten times higher.
    """
    robot, q = vertical
    threshold = critical_gain(robot, q, PERIOD, 0.03)
    assert 50.0 < threshold < 120.0
    gains = [round(0.9 * threshold, 3), round(1.25 * threshold, 3)]
    out = tmp_path / "sweep"
    code, printed = run_main("sweep", "--robot", "vertical", "--k", "0.03", "--controllers",
                             "feedback", "--gains", *map(str, gains), "--serial",
                             "--out", str(out))
    assert code == 0
    data = read(out / "sweep.json")
    assert data["predicted_threshold_K"] == pytest.approx(threshold, rel=1e-9)
    assert (f"feedback: 100 Hz loop predicted unstable above K = {threshold:.4f} N m/rad"
            in printed)
    status = {(r["control_period"], r["gain"]): r["status"] for r in data["rows"]}
    assert status == {(0.0, gains[0]): "ok", (0.0, gains[1]): "ok",
                      (PERIOD, gains[0]): "ok", (PERIOD, gains[1]): status[(PERIOD, gains[1])]}
    assert status[(PERIOD, gains[1])] in ("unstable", "diverged")


@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_sweep_of_computed_torque_sweeps_its_natural_frequency(tmp_path):
    """``--controllers computed-torque``: each row is the run of kp = w^2, kd = 2 w.

    Old: argparse refused the controller. Its 100 Hz loop is predicted unstable from
    omega_n = 1 / T = 100 rad/s: the run at 90 rad/s is ok, at 110 rad/s not.
    """
    out = tmp_path / "ct"
    code, printed = run_main("sweep", "--controllers", "computed-torque", "--gains", "50", "90",
                             "110", "--serial", "--out", str(out))
    assert code == 0
    data, summary = read(out / "sweep.json"), read(out / "summary.json")
    robot = pinfivebar.load_robot()
    ref = minimum_jerk(TUTORIAL_START, TUTORIAL_GOAL, 2.0)
    for r in data["rows"]:
        w = r["gain"]
        res = simulate(robot, ComputedTorqueController(ref, w * w, 2 * w),
                       control_period=r["control_period"] or None)
        err = res.tracking_error()
        assert (r["controller"], r["status"], r["rms_error"], r["max_error"]) == (
            "computed-torque", res.status, err.rms, err.max)
    sampled = {r["gain"]: r["status"] for r in data["rows"] if r["control_period"] == PERIOD}
    assert sampled[50.0] == sampled[90.0] == "ok" and sampled[110.0] != "ok"
    assert data["k"] is None
    assert data["gain"] == {"name": "omega_n", "unit": "rad/s",
                            "meaning": "kp = omega_n^2 [1/s^2], kd = 2 omega_n [1/s]"}
    assert data["predicted_threshold_omega_n"] == pytest.approx(1.0 / PERIOD, rel=1e-3)
    assert "computed-torque: 100 Hz loop predicted unstable above omega_n = 100.0" in printed
    assert summary["inputs"]["gains_omega_n"] == [50.0, 90.0, 110.0]
    assert summary["inputs"]["units"] == {"omega_n": "rad/s", "kp": "1/s^2", "kd": "1/s"}
    assert (out / "gain_sweep.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_computed_torque_defaults_and_refusals(tmp_path, capsys):
    """Its default frequencies; with the PD family or --k it is refused, saying why."""
    assert CT_SWEEP_FREQUENCIES == tuple(float(w) for w in range(10, 160, 10))
    out = tmp_path / "ct"
    assert main(["sweep", "--controllers", "computed-torque", "--duration", "0.1", "--serial",
                 "--out", str(out)]) == 0
    rows = read(out / "sweep.json")["rows"]
    assert sorted({r["gain"] for r in rows}) == list(CT_SWEEP_FREQUENCIES)
    capsys.readouterr()
    assert main(["sweep", "--controllers", "computed-torque", "feedback", "--serial",
                 "--out", str(tmp_path / "mixed")]) == 2
    assert one_line_error(capsys, "sweep") == (
        "computed-torque sweeps its natural frequency omega_n [rad/s], the PD family K "
        "[N m/rad]: sweep computed-torque on its own")
    assert main(["sweep", "--controllers", "computed-torque", "--k", "5", "--serial",
                 "--out", str(tmp_path / "k")]) == 2
    assert one_line_error(capsys, "sweep") == (
        "--k is the PD family's k = kd / kp; computed-torque sweeps omega_n [rad/s], "
        "critically damped (kp = omega_n^2, kd = 2 omega_n)")
    ref = minimum_jerk(TUTORIAL_START, TUTORIAL_GOAL, 0.1)
    with pytest.raises(pinfivebar.InvalidInputError, match=(
            r"^computed-torque's gains are natural frequencies omega_n \[rad/s\], those of "
            r"feedback are K \[N m/rad\]: sweep computed-torque on its own$")):
        gain_sweep(pinfivebar.load_robot(), ref, [10.0], controllers=["computed-torque",
                                                                      "feedback"])


def test_gain_sweep_of_computed_torque_is_its_runs():
    """The API: a row of computed torque at omega_n is simulate() with w^2 and 2 w."""
    robot = pinfivebar.load_robot()
    ref = minimum_jerk(TUTORIAL_START, TUTORIAL_GOAL, 0.2)
    sweep = gain_sweep(robot, ref, [30.0], controllers=["computed-torque"],
                       control_periods=[PERIOD], executor=SerialExecutor())
    (row,) = sweep.rows
    res = simulate(robot, ComputedTorqueController(ref, 900.0, 60.0), control_period=PERIOD)
    assert (row.gain, row.status, row.max_error) == (30.0, res.status,
                                                      res.tracking_error().max)


SWEEP_ARGV = ("--robot", "dextar", "--start", "0.0", "-0.15", "--goal", "-0.02", "-0.2",
              "--duration", "0.2", "--end-time", "0.3", "--controllers", "feedback",
              "pd+gravity", "--gains", "0.02", "0.06", "--k", "50", "--control-period",
              "0.005", "--control-delay", "1", "--torque-limit", "0.3", "--integrator", "euler",
              "--serial")


@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_sweep_from_its_summary_repeats_the_rows(tmp_path):
    """``sweep --from summary.json`` gives identical rows; options beside it win.

    Old: ``sweep`` had no --from. The recorded run's rows are also those of simulate()
    with the same inputs, the run lasting --end-time (0.3 s) after a 0.2 s reach.
    """
    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["sweep", *SWEEP_ARGV, "--out", str(first)]) == 0
    summary = first / "summary.json"
    assert main(["sweep", "--from", str(summary), "--serial", "--out", str(again)]) == 0
    a, b = read(first / "sweep.json"), read(again / "sweep.json")
    assert a["rows"] == b["rows"] and a["predictions"] == b["predictions"]
    s1, s2 = read(summary), read(again / "summary.json")
    assert s1["inputs"]["arguments"] == s2["inputs"]["arguments"]
    assert s2["inputs"]["from"] == str(summary)
    assert s1["inputs"]["run"] == {"end_time_s": 0.3}
    robot = pinfivebar.load_robot(first / "dextar.urdf")
    ref = minimum_jerk([0.0, -0.15], [-0.02, -0.2], 0.2)
    row = a["rows"][0]
    res = simulate(robot, PDController(ref, row["gain"], 50 * row["gain"]), duration=0.3,
                   control_period=row["control_period"] or None, control_delay=1,
                   torque_limit=0.3, integrator="euler")
    assert (row["status"], row["max_error"]) == (res.status, res.tracking_error().max)
    # A --gains given replaces the recorded gains, the rest is kept.
    third = tmp_path / "third"
    assert main(["sweep", "--from", str(summary), "--gains", "0.04", "--serial",
                 "--out", str(third)]) == 0
    a3 = read(third / "summary.json")["inputs"]["arguments"]
    assert a3["gains"] == [0.04]
    assert {k: v for k, v in a3.items() if k != "gains"} == {
        k: v for k, v in s1["inputs"]["arguments"].items() if k != "gains"}
    # Computed torque instead drops the recorded K's and k: its own frequencies.
    fourth = tmp_path / "fourth"
    assert main(["sweep", "--from", str(summary), "--controllers", "computed-torque",
                 "--serial", "--out", str(fourth)]) == 0
    a4 = read(fourth / "summary.json")["inputs"]["arguments"]
    assert (a4["gains"], a4["k"]) == (list(CT_SWEEP_FREQUENCIES), None)


def test_sweep_from_a_computed_torque_summary(tmp_path):
    """A computed-torque sweep replays to the same rows."""
    argv = ["sweep", "--controllers", "computed-torque", "--gains", "40", "120", "--duration",
            "0.3", "--serial"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert main(["sweep", "--from", str(tmp_path / "a" / "summary.json"), "--serial",
                 "--out", str(tmp_path / "b")]) == 0
    assert read(tmp_path / "a" / "sweep.json") == read(tmp_path / "b" / "sweep.json")


def test_sweep_from_refuses_other_summaries_and_changed_robots(tmp_path, capsys):
    """A simulate summary is named as such; a robot file edited since is refused."""
    sim = tmp_path / "sim"
    assert main(["simulate", "--duration", "0.5", "--out", str(sim)]) == 0
    capsys.readouterr()
    assert main(["sweep", "--from", str(sim / "summary.json"), "--out",
                 str(tmp_path / "x")]) == 2
    assert one_line_error(capsys, "sweep") == (
        f"--from {sim / 'summary.json'} is the summary of a pinfivebar simulate run; --from "
        "reads the summary.json of a sweep run (inputs of format 'pinfivebar.sweep/1')")
    urdf = FiveBarGeometry.tutorial().write_urdf(tmp_path / "robot" / "five.urdf")
    first = tmp_path / "first"
    assert main(["sweep", "--robot", str(urdf), "--duration", "0.1", "--gains", "0.02",
                 "--controllers", "feedback", "--serial", "--out", str(first)]) == 0
    urdf.write_text(urdf.read_text().replace("<robot", "<!-- edited -->\n<robot", 1))
    capsys.readouterr()
    assert main(["sweep", "--from", str(first / "summary.json"), "--serial",
                 "--out", str(tmp_path / "again")]) == 2
    assert one_line_error(capsys, "sweep").startswith(
        f"the robot's file five.urdf is not the one of {first / 'summary.json'}: sha256 ")


@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_simulate_end_time_runs_past_the_reach(tmp_path):
    """``simulate --end-time 3`` after the 2 s reach: 3 s of run, the goal held after 2 s.

    Old: no --end-time (--duration ended the run with the reach). The result is
    simulate(duration=3) of the same reach; --from repeats it; a new --duration on
    --from keeps the recorded end time, and without one the end follows the reach.
    """
    out = tmp_path / "long"
    assert main(["simulate", "--end-time", "3", "--out", str(out)]) == 0
    res = SimulationResult.load(out / "result.npz")
    robot = pinfivebar.load_robot()
    ref = minimum_jerk(TUTORIAL_START, TUTORIAL_GOAL, 2.0)
    want = simulate(robot, PDController(ref, 0.02, 2.0), duration=3.0)
    assert res.t[-1] == pytest.approx(3.0, abs=1e-12) and len(res.t) == 3001
    np.testing.assert_array_equal(res.q, want.q)
    np.testing.assert_allclose(res.x_desired[res.t >= 2.0], [TUTORIAL_GOAL] * 1001, atol=1e-15)
    summary = read(out / "summary.json")
    assert (summary["inputs"]["arguments"]["duration"],
            summary["inputs"]["arguments"]["end_time"]) == (2.0, 3.0)
    assert summary["inputs"]["run"] == {"end_time_s": 3.0}
    again = tmp_path / "again"
    assert main(["simulate", "--from", str(out / "summary.json"), "--out", str(again)]) == 0
    np.testing.assert_array_equal(SimulationResult.load(again / "result.npz").q, res.q)
    shorter = tmp_path / "shorter"
    assert main(["simulate", "--from", str(out / "summary.json"), "--duration", "1",
                 "--out", str(shorter)]) == 0
    assert SimulationResult.load(shorter / "result.npz").t[-1] == pytest.approx(3.0)
    plain, follows = tmp_path / "plain", tmp_path / "follows"
    assert main(["simulate", "--duration", "0.5", "--out", str(plain)]) == 0
    assert read(plain / "summary.json")["inputs"]["arguments"]["end_time"] is None
    assert main(["simulate", "--from", str(plain / "summary.json"), "--duration", "0.4",
                 "--out", str(follows)]) == 0
    assert SimulationResult.load(follows / "result.npz").t[-1] == pytest.approx(0.4)


@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_simulate_end_time_with_a_path(tmp_path, capsys):
    """With --path the run's length is --end-time (or --duration, its older spelling).

    Past the path's end the reference holds its goal; two different lengths are refused;
    --from repeats the run.
    """
    robot = pinfivebar.load_robot()
    timed = time_optimal(robot, Path.line(TUTORIAL_START, TUTORIAL_GOAL), torque_limit=0.5)
    file = save_timed_path(timed, tmp_path / "timed_path.json")
    end = round(timed.duration + 0.5, 3)
    out = tmp_path / "path"
    assert main(["simulate", "--path", str(file), "--end-time", str(end), "--controller",
                 "computed-torque", "--out", str(out)]) == 0
    res = SimulationResult.load(out / "result.npz")
    want = simulate(robot, ComputedTorqueController(timed, 400.0, 40.0), duration=end)
    np.testing.assert_array_equal(res.q, want.q)
    assert res.t[-1] == pytest.approx(end, abs=1e-12)
    arguments = read(out / "summary.json")["inputs"]["arguments"]
    assert (arguments["duration"], arguments["end_time"]) == (None, end)
    again = tmp_path / "again"
    assert main(["simulate", "--from", str(out / "summary.json"), "--out", str(again)]) == 0
    np.testing.assert_array_equal(SimulationResult.load(again / "result.npz").q, res.q)
    capsys.readouterr()
    assert main(["simulate", "--path", str(file), "--end-time", "1.5", "--duration", "1.0",
                 "--out", str(tmp_path / "both")]) == 2
    assert one_line_error(capsys, "simulate") == (
        "with --path the run's length is --end-time (--duration is its older spelling): got "
        "--end-time 1.5 and --duration 1")


def test_end_time_must_be_positive(tmp_path, capsys):
    """A bad --end-time is one line naming the option."""
    assert main(["simulate", "--end-time", "-1", "--out", str(tmp_path / "s")]) == 2
    assert one_line_error(capsys, "simulate") == "--end-time [s] must be > 0, got -1.0"
    assert main(["sweep", "--end-time", "nan", "--gains", "0.02", "--serial",
                 "--out", str(tmp_path / "w")]) == 2
    assert one_line_error(capsys, "sweep") == "--end-time [s] must be finite, got nan"
