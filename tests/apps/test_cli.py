"""The ``pinfivebar`` command line, called in-process through ``pinfivebar.apps.cli.main``."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from pinfivebar import SimulationResult, default_robot_path
from pinfivebar.apps.cli import main
from pinfivebar.tutorial.account import console_lines
from pinfivebar.tutorial.app import tutorial_outputs

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

ROBOT = ("--robot", "--gravity", "--working-mode", "--assembly-mode")
REACH = ("--start", "--goal", "--duration")
LOOP = ("--dt", "--control-period", "--control-delay", "--torque-limit", "--no-saturate",
        "--integrator")
SUBCOMMANDS = {
    "tutorial": ("--out", "--force", *ROBOT, "--no-scene", "--serial"),
    "simulate": ("--out", "--force", "--from", *ROBOT, *REACH, "--controller", "--K", "--k",
                 "--kp", "--kd", *LOOP),
    "sweep": ("--out", "--force", *ROBOT, *REACH, "--controllers", "--gains", "--k", *LOOP,
              "--serial"),
    "export-scene": ("--out", *ROBOT, "--result"),
    "workspace": ("--out", *ROBOT, "--resolution"),
}


MISSING_ROBOT = ("--robot 'missing.urdf': no such robot family or file; families: ['tutorial', "
                 "'dextar', 'pantograph', 'vertical', 'bordalba'], or the path of a URDF (its sidecar "
                 "beside it) or MJCF .xml file")


def has(module: str, name: str) -> bool:
    """True if ``module`` exists and defines ``name``."""
    try:
        spec = importlib.util.find_spec(module)
    except ModuleNotFoundError:
        return False
    return spec is not None and hasattr(importlib.import_module(module), name)


def one_line_error(capsys, command: str) -> str:
    """The error message on stderr, which must be a single line."""
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(f"pinfivebar {command}: error: ")
    return err.strip()


def test_top_level_help(capsys):
    """``pinfivebar --help`` lists every subcommand and exits 0."""
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in SUBCOMMANDS:
        assert command in out


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_subcommand_help(capsys, command):
    """``pinfivebar <command> --help`` exits 0 and documents its options."""
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: pinfivebar {command}")
    for option in SUBCOMMANDS[command]:
        assert option in out, option


def test_simulate_feedforward(tmp_path, capsys):
    """``simulate --controller feedforward`` writes its result, summary and figures."""
    out = tmp_path / "run"
    assert main(["simulate", "--out", str(out), "--controller", "feedforward"]) == 0
    for name in ("result.npz", "summary.json", "joint_angles.png", "endpoint_path.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "feedforward" and summary["status"] == "ok"
    result = SimulationResult.load(out / "result.npz")
    err = np.linalg.norm(result.x - result.x_desired, axis=1)
    assert summary["max_endpoint_error_m"] == pytest.approx(err.max())
    assert err.max() < 1e-4  # the tutorial's feedforward tracks to micrometres
    np.testing.assert_allclose(result.x_desired[0], [0.273, 0.273], atol=1e-15)
    np.testing.assert_allclose(result.x_desired[-1], [0.073, 0.173], atol=1e-15)
    stdout = capsys.readouterr().out
    assert stdout.startswith("ok; torque saturated at 0% of the samples: RMS error") and str(out) in stdout


def test_simulate_options(tmp_path):
    """Start, goal, duration, step and controller period reach the simulation."""
    out = tmp_path / "run"
    assert main(["simulate", "--out", str(out), "--controller", "computed-torque", "--kp", "400",
                 "--kd", "40", "--start", "0.25", "0.2", "--goal", "0.2", "0.25",
                 "--duration", "0.5", "--dt", "0.002", "--control-period", "0.01"]) == 0
    result = SimulationResult.load(out / "result.npz")
    assert result.controller == "computed-torque"
    assert result.dt == 0.002 and result.control_period == 0.01
    assert len(result.t) == 251
    np.testing.assert_allclose(result.x_desired[[0, -1]], [[0.25, 0.2], [0.2, 0.25]], atol=1e-15)


def test_sweep(tmp_path, capsys):
    """``sweep --gains 0.02 0.05 --serial`` writes 8 rows and the 100 Hz threshold."""
    out = tmp_path / "sweep"
    assert main(["sweep", "--gains", "0.02", "0.05", "--serial", "--out", str(out)]) == 0
    assert (out / "gain_sweep.png").stat().st_size > 0
    data = json.loads((out / "sweep.json").read_text())
    assert data["k"] == 100.0
    assert len(data["rows"]) == 2 * 2 * 2
    assert {(r["controller"], r["gain"], r["control_period"]) for r in data["rows"]} == {
        (c, g, p) for c in ("feedback", "feedforward") for g in (0.02, 0.05) for p in (0.0, 0.01)}
    assert all(r["status"] == "ok" for r in data["rows"])
    # 2 lambda_min / (k T) with lambda_min = alpha - |beta| at the tutorial's start angles.
    b = math.acos(math.hypot(0.273, 0.273) / 0.4)
    lam = 0.08 - abs(0.04 * math.cos(-2 * b))
    assert data["predicted_threshold_K"] == pytest.approx(2 * lam / (100 * 0.01), rel=1e-3)
    assert "predicted unstable above K = " in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "message"), [
    (["simulate", "--robot", "missing.urdf"], MISSING_ROBOT),
    (["simulate", "--dt", "-1"], "dt [s] must be > 0, got -1.0"),
    (["simulate", "--control-period", "0.0015"],
     "control_period = 0.0015 s must be a positive multiple of dt = 0.001 s (ratio 1.5)"),
    (["simulate", "--kp", "-1"], "kp must be >= 0, got [-1.0]"),
    (["simulate", "--goal", "0.5", "0.5"], "the path leaves the workspace at t = "),
    (["sweep", "--gains", "-0.1", "--serial"], "gains must be finite and >= 0, got [-0.1]"),
    (["workspace", "--robot", "missing.urdf"], MISSING_ROBOT),
    (["export-scene", "--result", "missing.npz"], "result file not found: missing.npz"),
])
def test_errors_exit_2_with_one_line(tmp_path, capsys, argv, message):
    """A pinfivebar error is one line on stderr and exit code 2, no traceback."""
    command = argv[0]
    out = tmp_path / ("out.html" if command == "export-scene" else
                      "out.png" if command == "workspace" else "out")
    assert main([*argv, "--out", str(out)]) == 2
    line = one_line_error(capsys, command)
    assert message in line


def test_argparse_errors_exit_2(capsys):
    """Unknown choices and missing arguments are argparse's usage errors (exit 2)."""
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--out", "x", "--controller", "pid"])
    assert info.value.code == 2
    assert "invalid choice: 'pid'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["sweep"])
    assert info.value.code == 2
    assert "--out" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2


@pytest.mark.skipif(not has("pinfivebar.viz.scene", "export_scene"),
                    reason="pinfivebar.viz.scene.export_scene is not available")
def test_export_scene(tmp_path):
    """``export-scene`` writes a non-empty HTML scene of the robot and of a saved result."""
    scene = tmp_path / "robot.html"
    assert main(["export-scene", "--out", str(scene)]) == 0
    assert scene.stat().st_size > 0
    run = tmp_path / "run"
    assert main(["simulate", "--out", str(run), "--duration", "0.3"]) == 0
    animated = tmp_path / "reach.html"
    assert main(["export-scene", "--result", str(run / "result.npz"), "--out", str(animated)]) == 0
    assert animated.stat().st_size > 0
    assert "<html" in animated.read_text(errors="replace").lower()


@pytest.mark.skipif(not has("pinfivebar.viz.workspace_plot", "save_workspace_figure"),
                    reason="pinfivebar.viz.workspace_plot.save_workspace_figure is not available")
def test_workspace(tmp_path):
    """``workspace`` writes a non-empty PNG."""
    path = tmp_path / "ws.png"
    assert main(["workspace", "--out", str(path), "--resolution", "40"]) == 0
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_tutorial(tmp_path, capsys):
    """``tutorial --serial --no-scene``: the README's main job, figures and summary (~30 s)."""
    out = tmp_path / "tutorial"
    assert main(["tutorial", "--out", str(out), "--serial", "--no-scene"]) == 0, \
        capsys.readouterr().err
    for name in ("joint_angles.png", "endpoint_xy.png", "endpoint_path.png", "gain_sweep.png",
                 "summary.json", "feedback.npz", "feedforward.npz", "replay_joint_angles.png",
                 "replay_vs_accurate.png", "onset_table.json", "onset_table.md"):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "scene.html").exists()
    summary = json.loads((out / "summary.json").read_text())
    fb, ff = summary["controllers"]["feedback"], summary["controllers"]["feedforward"]
    assert ff["max_endpoint_error_m"] < fb["max_endpoint_error_m"]
    stdout = capsys.readouterr().out
    # The console is the tutorial's account (tutorial.account.console_lines), then the files.
    assert stdout == "\n".join([*console_lines(summary),
                                f"wrote {len(summary['files']) + 1} files to {out}", ""])
    assert stdout.startswith("start angles: 60.16 deg, 29.84 deg\n")
    assert stdout.index("the tutorial's K ~ 0.06 lies between the onsets") < stdout.index(
        "the accurate 100 Hz loop is unstable above K = ")
    replayed = summary["worked_solution"]["replay"]["feedback"]["max_endpoint_error_m"]
    assert f"worked solution replayed, feedback: max error {replayed * 1e3:.4f} mm" in stdout
    # Its inputs are recorded: the embedded robot by its files' hashes, reach, gains, sweep.
    inputs = summary["inputs"]
    urdf = default_robot_path()
    assert inputs["format"] == "pinfivebar.tutorial/1"
    assert inputs["robot"]["name"] == "tutorial"
    assert inputs["robot"]["files_sha256"] == {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in (urdf, urdf.with_suffix(".yaml"))}
    np.testing.assert_allclose([inputs["reach"]["start_m"], inputs["reach"]["goal_m"]],
                               [[0.273, 0.273], [0.073, 0.173]], rtol=0, atol=1e-15)
    assert inputs["reach"]["duration_s"] == 2.0
    assert inputs["controllers"]["feedback"]["K"] == 0.02
    assert inputs["controllers"]["feedforward"]["k"] == 100.0
    assert inputs["sweep"]["control_periods_s"] == [0.0, 0.01]
    assert inputs["sweep"]["saturate"] is False
    assert inputs["versions"]["pinfivebar"] == metadata.version("pinfivebar")
    written = sorted(p.name for p in out.iterdir())
    assert written == sorted([*summary["files"].values(), "summary.json"])
    assert written == sorted(tutorial_outputs(scene=False))


def test_export_scene_of_several_results(tmp_path, capsys):
    """``export-scene --result A B --labels ...`` draws both runs on one robot (issue 26).

    The page is the one the API writes for the same results and labels on the robot
    stored in the first result.
    """
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "viz"))
    from test_scene import decode_commands
    from test_scene_runs import legend_text

    from pinfivebar.io.record import RobotRecord
    from pinfivebar.simulation.result import SimulationResult
    from pinfivebar.viz.scene import export_scene

    runs = []
    for name in ("feedback", "feedforward"):
        out = tmp_path / name
        assert main(["simulate", "--out", str(out), "--duration", "0.4",
                     "--controller", name]) == 0
        runs.append(out / "result.npz")
    page = tmp_path / "both.html"
    assert main(["export-scene", "--result", *map(str, runs), "--labels", "fb", "ff",
                 "--out", str(page)]) == 0
    results = [SimulationResult.load(r) for r in runs]
    robot = RobotRecord.from_json(results[0].robot_record).build(tmp_path / "robot")
    expected = export_scene(robot, tmp_path / "api.html", results=results, labels=["fb", "ff"])
    assert len(decode_commands(page.read_text())) == len(decode_commands(expected.read_text()))
    legend = legend_text(page.read_text())
    assert legend == legend_text(expected.read_text())
    assert "fb" in legend and "ff" in legend
    capsys.readouterr()
    assert main(["export-scene", "--result", str(runs[0]), "--labels", "a", "b",
                 "--out", str(tmp_path / "bad.html")]) == 2
    assert "one label per --result: 2 labels for 1 results" in capsys.readouterr().err
