"""``pinfivebar plan`` and ``pinfivebar simulate --path``, checked against the Python API.

Every run goes through ``main(argv)`` in-process, on the backend of the test, and is
compared with something independent of the command line: the planner, the feasibility
check and the simulator called by hand with the same inputs, the motor torques the saved
path needs evaluated at 1 kHz with ``Robot.motor_torque``, the endpoint error recomputed
from the result's arrays, the PNG signature. The robot is the tutorial's (5 N m motors)
planned at 0.5 N m per motor, a 0.84 s reach.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import re

import numpy as np
import pytest

import pinfivebar
from pinfivebar import ComputedTorqueController, SimulationResult, simulate
from pinfivebar.apps import cli
from pinfivebar.apps.cli import main
from pinfivebar.control.controllers import reference_samples
from pinfivebar.exceptions import InfeasibleError
from pinfivebar.planning import Path, check_feasible, load_timed_path, time_optimal

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

#: The tutorial's reach, written out: (0.273, 0.273) m moved by (-0.2, -0.1) m.
START = np.array([0.273, 0.273])
GOAL = START + np.array([-0.2, -0.1])
LIMIT = 0.5  # [N m] per motor, a tenth of the tutorial robot's
#: Computed torque's default error dynamics: omega_n = 20 rad/s, critically damped.
KP, KD = 20.0**2, 2 * 20.0
ARRAYS = ("t", "q", "v", "tau", "tau_commanded", "saturated", "x", "q_desired", "v_desired",
          "x_desired", "q_full", "closure_residual")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run_main(*argv: str) -> tuple[int, str]:
    """``main(argv)``: its exit code and what it printed on stdout."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(list(argv))
    return code, printed.getvalue()


def same_run(a: SimulationResult, b: SimulationResult) -> None:
    """Every saved array, the status and the settings are identical (bit for bit)."""
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.status, a.reason, a.controller, a.dt, a.control_period) == (
        b.status, b.reason, b.controller, b.dt, b.control_period)


def one_line_error(capsys, command: str) -> str:
    """The error message on stderr (one line, no traceback), without its prefix."""
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, err
    prefix = f"pinfivebar {command}: error: "
    assert err.startswith(prefix) and "Traceback" not in err, err
    return err[len(prefix):].strip()


@pytest.fixture(scope="module")
def planned(tmp_path_factory, backend):
    """``plan --torque-limit 0.5`` on the tutorial robot, once per backend.

    The plan of its default reach: the output folder, the exit code and the printed text.
    """
    out = tmp_path_factory.mktemp(f"plan-{backend}")
    code, printed = run_main("plan", "--torque-limit", str(LIMIT), "--out", str(out))
    return out, code, printed


@pytest.fixture(scope="module")
def api_timed(backend):
    """The same plan through the API: the tutorial reach's straight line at 0.5 N m."""
    return time_optimal(pinfivebar.load_robot(), Path.line(START, GOAL), torque_limit=LIMIT)


def test_plan_saves_the_time_optimal_path_of_the_api(planned, api_timed):
    """Exit 0; the saved path loads, with the API's duration, timing and samples."""
    out, code, printed = planned
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["limits.png", "timed_path.json"]
    saved = load_timed_path(out / "timed_path.json")
    assert saved.duration == api_timed.duration
    assert 0.5 < saved.duration < 2.0  # the 2 s tutorial reach needs about 0.23 N m
    np.testing.assert_array_equal(saved.path.points, [START, GOAL])
    for name in ("s", "speed", "times"):
        np.testing.assert_array_equal(getattr(saved, name), getattr(api_timed, name))
    t = np.linspace(-0.1, saved.end_time + 0.1, 97)
    for got, want in zip(saved.sample(t), api_timed.sample(t), strict=True):
        np.testing.assert_array_equal(got, want)
    verdict = check_feasible(pinfivebar.load_robot(), api_timed, torque_limit=LIMIT)
    lines = printed.splitlines()
    assert lines[0].startswith(f"time-optimal duration {api_timed.duration:.4f} s, planned in ")
    assert lines[1] == f"feasibility: {verdict}"
    assert bool(verdict) and lines[1].startswith("feasibility: within the limits")


def test_plan_records_its_inputs_in_the_saved_file(planned, api_timed):
    """The file's info: the robot, the points, the limits used, payload, grid, verdict."""
    out, _, _ = planned
    info = json.loads((out / "timed_path.json").read_text())["info"]
    robot = pinfivebar.load_robot()
    assert info["robot"]["name"] == "tutorial"
    assert info["space"] == "task" and info["blend"] == 0.0
    np.testing.assert_array_equal(info["points"], [START, GOAL])
    assert info["limits"] == {"torque_limit_N_m": [LIMIT, LIMIT],
                              "speed_limit_rad_s": robot.velocity_limit.tolist(),
                              "acceleration_limit_m_s2": None}
    assert info["payload_kg"] == 0.0 and info["grid"] == 100
    assert info["duration_s"] == api_timed.duration
    verdict = check_feasible(robot, api_timed, torque_limit=LIMIT)
    assert info["feasible"] is True and info["feasibility"] == str(verdict)


def test_saved_path_torques_stay_within_the_limit_at_1khz(planned):
    """Inverse dynamics plus friction along the saved path at 1 kHz: within 0.5 N m."""
    out, _, _ = planned
    timed = load_timed_path(out / "timed_path.json")
    robot = pinfivebar.load_robot()
    times = np.append(np.arange(timed.start_time, timed.end_time, 1e-3), timed.end_time)
    samples = reference_samples(robot, timed, times)
    tau = np.array([robot.motor_torque(q, v, a)
                    for q, v, a in zip(samples.q, samples.v, samples.a, strict=True)])
    assert np.max(np.abs(tau)) <= LIMIT * (1 + 1e-9)
    assert np.max(np.abs(tau)) > 0.97 * LIMIT  # time-optimal: it rides the limit
    assert np.all(np.abs(samples.v) <= robot.velocity_limit)


def test_limits_figure_is_a_png(planned):
    """limits.png is a PNG image (its signature), of a figure's size."""
    out, _, _ = planned
    data = (out / "limits.png").read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000


@pytest.mark.parametrize(("sim_limit", "status"), [(1.1 * LIMIT, "ok"),
                                                   (0.6 * LIMIT, "saturated")])
@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_plan_simulate_checks_the_path_with_computed_torque(tmp_path, sim_limit, status):
    """--simulate follows the plan with computed torque, as ``simulate`` by hand does.

    Within a 10 % larger limit the error stays sub-millimetre (exit 0); at 60 % of the
    planned limit the motors cannot follow (status "saturated", exit 1).
    """
    out = tmp_path / "plan"
    code, printed = run_main("plan", "--torque-limit", str(LIMIT), "--simulate",
                             "--sim-torque-limit", str(sim_limit), "--out", str(out))
    assert code == (0 if status == "ok" else 1)
    res = SimulationResult.load(out / "result.npz")
    by_hand = simulate(pinfivebar.load_robot(),
                       ComputedTorqueController(load_timed_path(out / "timed_path.json"),
                                                KP, KD), torque_limit=sim_limit)
    same_run(res, by_hand)
    assert res.status == status
    error = np.max(np.linalg.norm(res.x - res.x_desired, axis=1))
    if status == "ok":
        assert error < 1e-3
    else:
        assert error > 1e-2
    assert printed.splitlines()[2].startswith(f"computed-torque: {status}")
    assert f"max {error * 1e3:.4f} mm tracking error" in printed
    for figure in ("joint_angles.png", "endpoint_path.png", "limits.png"):
        assert (out / figure).read_bytes().startswith(PNG_SIGNATURE)


@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_plan_with_payload_plans_for_the_loaded_robot(tmp_path):
    """--payload: the API's plan for ``with_payload``; the check run carries it too."""
    out = tmp_path / "plan"
    points = ["0.273", "0.273", "0.173", "0.273", "0.073", "0.173"]
    code, _ = run_main("plan", "--points", *points, "--blend", "0.02", "--payload", "0.2",
                       "--torque-limit", str(LIMIT), "--simulate", "--sim-torque-limit",
                       str(1.1 * LIMIT), "--out", str(out))
    assert code == 0
    carried = pinfivebar.load_robot().with_payload(0.2)
    api = time_optimal(carried, Path.through(np.reshape(np.array(points, dtype=float), (3, 2)),
                                             blend=0.02), torque_limit=LIMIT)
    saved = load_timed_path(out / "timed_path.json")
    assert saved.duration == api.duration
    assert json.loads((out / "timed_path.json").read_text())["info"]["payload_kg"] == 0.2
    res = SimulationResult.load(out / "result.npz")
    same_run(res, simulate(carried, ComputedTorqueController(saved, KP, KD),
                           torque_limit=1.1 * LIMIT))


def test_simulate_path_follows_the_saved_path_as_the_api(planned, tmp_path):
    """``simulate --path`` is ``simulate(robot, controller(load_timed_path(file)))``."""
    file = planned[0] / "timed_path.json"
    out = tmp_path / "sim"
    code, _ = run_main("simulate", "--path", str(file), "--controller", "computed-torque",
                       "--out", str(out))
    assert code == 0
    res = SimulationResult.load(out / "result.npz")
    timed = load_timed_path(file)
    same_run(res, simulate(pinfivebar.load_robot(), ComputedTorqueController(timed, KP, KD)))
    assert res.t[-1] == pytest.approx(timed.end_time, abs=1e-3)
    inputs = json.loads((out / "summary.json").read_text())["inputs"]
    assert inputs["path"] == str(file.resolve())
    assert inputs["arguments"]["path"] == str(file.resolve())
    assert inputs["reach"] == {"start_m": START.tolist(), "goal_m": GOAL.tolist(),
                               "duration_s": timed.duration}


@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_simulate_from_repeats_a_path_run_exactly(planned, tmp_path):
    """``simulate --from`` a --path run's summary follows the same path: the same result."""
    file = planned[0] / "timed_path.json"
    first, again = tmp_path / "first", tmp_path / "again"
    assert run_main("simulate", "--path", str(file), "--duration", "1.0", "--controller",
                    "computed-torque", "--out", str(first))[0] == 0
    assert run_main("simulate", "--from", str(first / "summary.json"), "--out", str(again))[0] == 0
    a, b = (SimulationResult.load(f / "result.npz") for f in (first, again))
    same_run(a, b)
    assert a.t[-1] == pytest.approx(1.0, abs=1e-9)  # --duration: the run's length


def test_simulate_from_refuses_a_changed_path_file(planned, tmp_path, capsys):
    """A path file rewritten since the recorded run is refused: it would not repeat."""
    file = tmp_path / "timed_path.json"
    content = json.loads((planned[0] / "timed_path.json").read_text())
    file.write_text(json.dumps(content))
    first = tmp_path / "first"
    assert main(["simulate", "--path", str(file), "--duration", "0.1", "--out", str(first)]) == 0
    recorded = json.loads((first / "summary.json").read_text())["inputs"]["path_sha256"]
    content["info"]["note"] = "edited"
    file.write_text(json.dumps(content))
    capsys.readouterr()
    summary = first / "summary.json"
    assert main(["simulate", "--from", str(summary), "--out", str(tmp_path / "again")]) == 2
    now = hashlib.sha256(file.read_bytes()).hexdigest()
    assert one_line_error(capsys, "simulate") == (
        f"the timed path {file} is not the one of {summary}: sha256 {now} != {recorded} "
        "recorded (give --path to follow another)")


def test_plan_outputs_are_known_to_force(planned, tmp_path, capsys):
    """A plan's files in --out block another run, and --force deletes them."""
    out = tmp_path / "reused"
    out.mkdir()
    for name in ("timed_path.json", "limits.png"):
        (out / name).write_bytes((planned[0] / name).read_bytes())
    argv = ["simulate", "--controller", "computed-torque", "--duration", "0.5",
            "--out", str(out)]
    assert main(argv) == 2
    assert "holds 2 entries this run would not write (limits.png, timed_path.json)" in \
        one_line_error(capsys, "simulate")
    assert main([*argv, "--force"]) == 0
    assert not (out / "timed_path.json").exists() and not (out / "limits.png").exists()


def test_infeasible_plan_is_one_line_saying_why(tmp_path, capsys):
    """Gravity on the vertical robot needs more than 0.01 N m: the planner's error, exit 2."""
    code = main(["plan", "--robot", "vertical", "--torque-limit", "0.01",
                 "--out", str(tmp_path / "out")])
    assert code == 2
    message = one_line_error(capsys, "plan")
    assert "against gravity and friction alone, above its limit 0.01 N m" in message
    # The API says the same, on the same robot and default reach.
    from pinfivebar.apps.robots import default_reach, resolve_robot

    loaded = resolve_robot("vertical", tmp_path / "api")
    start, goal, _ = default_reach(loaded)
    with pytest.raises(InfeasibleError) as info:
        time_optimal(loaded.robot, Path.line(start, goal), torque_limit=0.01)
    assert message == " ".join(str(info.value).split())
    assert not (tmp_path / "out" / "timed_path.json").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["plan", "--points", "0.2", "0.2", "0.1"],
     "--points needs at least 2 points of 2 numbers (X Y [m]) each, got 3 numbers"),
    (["plan", "--points", "0.2", "0.2"],
     "--points needs at least 2 points of 2 numbers (X Y [m]) each, got 2 numbers"),
    (["plan", "--torque-limit", "1", "2", "3"],
     "--torque-limit takes one limit [N m] for all or one per motor (2), got 3 numbers"),
    (["simulate", "--path", "{planned}/timed_path.json", "--start", "0.2", "0.2"],
     "--path follows a saved timed path, --start/--goal set a minimum-jerk reach: give one "
     "or the other"),
    (["simulate", "--path", "{tmp}/missing.json"],
     "cannot read the timed path '{tmp}/missing.json': [Errno 2] No such file or directory: "
     "'{tmp}/missing.json'"),
], ids=["odd-points", "one-point", "three-limits", "path-and-start", "missing-path"])
def test_bad_inputs_give_one_line_and_exit_2(planned, tmp_path, capsys, argv, message):
    """The whole line, as a user reads it, and nothing written."""
    names = {"planned": str(planned[0]), "tmp": str(tmp_path)}
    argv = [a.format(**names) for a in argv]
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    assert one_line_error(capsys, argv[0]) == message.format(**names)
    assert not out.exists()


def test_plan_help_states_every_default_and_unit(capsys):
    """Each option of ``plan`` says its default (or that it is required), a number its unit."""
    with pytest.raises(SystemExit) as info:
        main(["plan", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    helps: dict[str, str] = {}
    current = None
    for line in text.splitlines():
        m = re.match(r"^  (-h, )?(--[a-zA-Z-]+)(.*)$", line)
        if m:
            current = m.group(2)
            helps[current] = m.group(3)
        elif current and line.startswith("    "):
            helps[current] += " " + line.strip()
        else:
            current = None
    helps.pop("--help")
    parser = cli._parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    actions = {a.option_strings[-1]: a for a in sub.choices["plan"]._actions
               if a.option_strings and a.dest != "help"}
    assert set(helps) == set(actions)
    for option in ("--points", "--blend", "--space", "--torque-limit", "--speed-limit",
                   "--acceleration-limit", "--payload", "--grid", "--simulate",
                   "--sim-torque-limit", "--controller", "--kp", "--kd", "--dt"):
        assert option in helps, option
    assert "(default: computed-torque)" in " ".join(helps["--controller"].split())
    for option, words in helps.items():
        words = " ".join(words.split())
        assert "(default: " in words or "(required" in words, (option, words)
        if actions[option].type in (int, float):
            assert re.search(r"\[[^\]]+\]", words), (option, words)
