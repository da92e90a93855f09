"""Every subcommand answers bad arguments with one line on stderr and exit code 2.

Each case is run in-process through ``main(argv)``; one damaged-result case also runs
as a real ``pinfivebar`` process, to see that no traceback reaches the terminal. Outputs
that are devices, FIFOs or directories must be left as they were.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pinfivebar.apps.cli import main

pytestmark = [
    pytest.mark.usefixtures("backend"),  # every test here loads a robot
    pytest.mark.skipif(sys.platform == "win32", reason="POSIX devices and FIFOs"),
]


def refuse_json(constant: str):
    raise ValueError(f"bare {constant} is not JSON")


@pytest.fixture(scope="module")
def files(tmp_path_factory, general_geometry, backend):
    """Bad inputs: a damaged result, a .npy, a regular file, a FIFO, a directory, JSON files
    that are not a simulate summary and a five-bar's URDF without its sidecar.

    Made once per backend and shared by the cases: each is refused before it writes
    anything, and each checks that the FIFO, the folder and the file in its way are left
    as they were.
    """
    tmp_path = tmp_path_factory.mktemp("cli-errors")
    good = tmp_path / "run"
    assert main(["simulate", "--out", str(good), "--duration", "0.3"]) == 0
    data = (good / "result.npz").read_bytes()
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(data[: len(data) // 2])
    npy = tmp_path / "array.npy"
    np.save(npy, np.zeros(3))
    plain = tmp_path / "file.txt"
    plain.write_text("kept")
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.png"
    folder.mkdir()
    sweep_summary = tmp_path / "sweep_summary.json"
    sweep_summary.write_text(json.dumps({"inputs": {"format": "pinfivebar.sweep/1"}}))
    plain_json = tmp_path / "plain.json"
    plain_json.write_text(json.dumps({"status": "ok"}))
    # A serial tree: a URDF without its sidecar.
    general_geometry.write_urdf(tmp_path / "tree" / "general.urdf")
    return {"good": good / "result.npz", "damaged": damaged, "npy": npy, "file": plain,
            "fifo": fifo, "folder": folder, "tmp": tmp_path, "sweep_summary": sweep_summary,
            "plain_json": plain_json}


CASES = [
    # tutorial
    (["tutorial", "--out", "{file}/out", "--serial", "--no-scene"],
     "cannot write {file}/out/summary.json: {file} is a file, not a folder"),
    (["tutorial", "--out", "{tmp}/t", "--robot", "{tmp}/missing.urdf", "--serial",
      "--no-scene"], "--robot '{tmp}/missing.urdf': no such robot family or file; families: "),
    # simulate
    (["simulate", "--out", "{tmp}/s", "--dt", "1e-8"],
     "simulate(duration = 2 s, dt = 1e-08 s) with 2e+08 samples needs about "),
    (["simulate", "--out", "{file}"], "{file} is a file, not a folder"),
    (["simulate", "--out", "/dev/null"], "/dev/null is a character device, not a folder"),
    (["simulate", "--out", "{tmp}/s", "--duration", "nan"], "duration [s] must be"),
    # sweep
    (["sweep", "--out", "{file}", "--serial", "--gains", "0.02"],
     "{file} is a file, not a folder"),
    (["sweep", "--out", "{tmp}/w", "--serial", "--gains", "-1"], "gains must be"),
    # export-scene
    (["export-scene", "--result", "{damaged}", "--out", "{tmp}/a.html"],
     "{damaged} ("),
    (["export-scene", "--result", "{npy}", "--out", "{tmp}/a.html"],
     "{npy} holds a single array (a .npy file), not a saved result"),
    (["export-scene", "--result", "{folder}", "--out", "{tmp}/a.html"],
     "{folder} is a directory, not a saved result (.npz file)"),
    (["export-scene", "--result", "{good}", "--out", "{fifo}"],
     "cannot write {fifo}: it is a FIFO (named pipe)"),
    (["export-scene", "--out", "/dev/null"], "cannot write /dev/null: it is a character device"),
    (["export-scene", "--out", "{folder}"], "is a directory"),
    # workspace
    (["workspace", "--resolution", "100000", "--out", "{tmp}/ws.png"],
     "compute_workspace(resolution=100000) with 100000 x "),
    (["workspace", "--out", "{tmp}/ws.xyz"],
     "cannot write an image to {tmp}/ws.xyz: unknown extension '.xyz'; valid: "),
    (["workspace", "--out", "/dev/null"], "cannot write /dev/null: it is a character device"),
    (["workspace", "--out", "{fifo}"], "cannot write {fifo}: it is a FIFO (named pipe)"),
    (["workspace", "--out", "{folder}"], "it is a directory"),
    (["workspace", "--out", "{file}/ws.png"], "{file} is a file, not a folder"),
]


@pytest.mark.parametrize(("argv", "message"), CASES,
                         ids=[" ".join(a[:1] + a[1:3]) for a, _ in CASES])
def test_bad_arguments_give_one_line_and_exit_2(files, capsys, argv, message):
    names = {k: str(v) for k, v in files.items()}
    argv = [a.format(**names) for a in argv]
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(f"pinfivebar {argv[0]}: error: ")
    assert message.format(**names) in err
    assert "Traceback" not in err
    # Nothing in the way was replaced.
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)
    assert stat.S_ISFIFO(os.lstat(files["fifo"]).st_mode)
    assert files["folder"].is_dir() and files["file"].read_text() == "kept"


FAMILY_LIST = "['tutorial', 'dextar', 'pantograph', 'vertical', 'bordalba']"
EXACT = [
    (["simulate", "--encoder-noise", "1e-4", "--velocity-cutoff", "30"],
     "--encoder-noise and --velocity-cutoff need --encoder-counts (the encoder's counts per "
     "revolution)"),
    (["simulate", "--encoder-counts", "0"],
     "EncoderModel counts_per_revolution must be an integer >= 1 [-], got 0"),
    (["simulate", "--robot", "dextr"],
     f"--robot 'dextr': no such robot family or file; families: {FAMILY_LIST}, or the path "
     "of a URDF (its sidecar beside it) or MJCF .xml file"),
    (["sweep", "--robot", "Dextar", "--serial"],
     f"--robot 'Dextar': no such robot family or file; families: {FAMILY_LIST}, or the path "
     "of a URDF (its sidecar beside it) or MJCF .xml file"),
    (["simulate", "--gravity", "0", "nan", "0"],
     "gravity [m/s^2] must be finite, got [0.0, nan, 0.0]"),
    (["simulate", "--K", "0.03", "--kp", "0.03"],
     "give the gains as --K/--k (the tutorial's form: kp = K, kd = k K) or as --kp/--kd, not "
     "both"),
    (["simulate", "--k", "50", "--kd", "1"],
     "give the gains as --K/--k (the tutorial's form: kp = K, kd = k K) or as --kp/--kd, not "
     "both"),
    (["simulate", "--controller", "computed-torque", "--K", "0.1"],
     "--K/--k are the tutorial's PD gains; computed-torque takes --kp [1/s^2] and --kd [1/s] "
     "(default: omega_n = 20 rad/s, critically damped: --kp 400 --kd 40)"),
    (["simulate", "--from", "{tmp}/missing.json"],
     "cannot read --from {tmp}/missing.json: No such file or directory"),
    (["simulate", "--from", "{good}"], "--from {good} is not JSON (not UTF-8 text)"),
    (["simulate", "--from", "{file}"],
     "--from {file} is not JSON: Expecting value: line 1 column 1 (char 0)"),
    (["simulate", "--from", "{sweep_summary}"],
     "--from {sweep_summary} is the summary of a pinfivebar sweep run; --from reads the "
     "summary.json of a simulate run (inputs of format 'pinfivebar.simulate/1')"),
    (["simulate", "--from", "{plain_json}"],
     "--from {plain_json} is not a pinfivebar summary; --from reads the summary.json of a "
     "simulate run (inputs of format 'pinfivebar.simulate/1')"),
    (["simulate", "--robot", "{tmp}/general.urdf", "--duration", "0.1"],
     "{tmp}/general.urdf is not a five-bar (no loop closure): a reach of the endpoint needs "
     "one"),
    (["sweep", "--gains", "0.02", "--control-delay", "-1", "--serial"],
     "control_delay must be a whole number of control periods >= 0, got -1"),
    # A delay of 1e20 periods, as an integer: refused before it reaches the engine.
    (["simulate", "--control-delay", "100000000000000000000", "--duration", "0.1"],
     "control_delay = 100000000000000000000 periods of 0.001 s (1e+17 s) is not shorter than "
     "the run (0.1 s): no command would reach the motors; valid: 0 to 99 periods"),
]


@pytest.mark.parametrize(("argv", "message"), EXACT, ids=[" ".join(a) for a, _ in EXACT])
def test_bad_inputs_give_their_exact_message(files, capsys, argv, message):
    """The whole line, as a user reads it: the valid choices named, exit code 2."""
    (files["tmp"] / "general.urdf").write_text(
        (files["tmp"] / "tree" / "general.urdf").read_text())
    names = {k: str(v) for k, v in files.items()}
    argv = [a.format(**names) for a in argv]
    capsys.readouterr()
    out = files["tmp"] / "exact-out"
    assert main([*argv, "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"pinfivebar {argv[0]}: error: {message.format(**names)}\n"
    assert not (out / "summary.json").exists()


@pytest.mark.parametrize("command", ["tutorial", "sweep"])
def test_folder_subcommands_refuse_stale_outputs(tmp_path, capsys, command):
    """The tutorial and the sweep check --out before any work, as simulate does."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.npz").write_bytes(b"an older run's")
    assert main([command, "--serial", "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"pinfivebar {command}: error: --out {out} holds 1 entries this run would not write "
        "(result.npz); choose a new or empty folder, or give --force to delete the earlier "
        "pinfivebar outputs among them\n")
    assert (out / "result.npz").read_bytes() == b"an older run's"


@pytest.mark.parametrize("argv", [
    ["simulate", "--out", "x", "--dt", "fast"],
    ["simulate", "--out", "x", "--controller", "pid"],
    ["workspace", "--out", "x.png", "--resolution", "1.5"],
    ["export-scene"],
    ["sweep", "--out", "x", "--gains"],
    ["tutorial", "--robot"],
    ["simulate", "--out", "x", "--control-delay", "1e20"],
])
def test_argparse_errors_are_one_line_and_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"pinfivebar {argv[0]}: error: ")
    assert err.endswith(f"(see pinfivebar {argv[0]} --help)\n")


#: Recorded arguments edited to the wrong type, and what the option takes.
EDITED = [
    ("robot", 5, "--robot", "text"),
    ("path", 7, "--path", "text"),
    ("gravity", "down", "--gravity", "a list of 3 values, each a number"),
    ("start", [0.2, "b"], "--start", "a list of 2 values, each a number"),
    ("kd", [1, 2, 3], "--kd", "a number"),
    ("dt", "small", "--dt", "a number"),
    ("control_delay", 1.5, "--control-delay", "a whole number"),
    ("control_delay", 1e20, "--control-delay", "a whole number"),
    ("saturate", "yes", "--no-saturate", "true or false"),
    ("torque_limit", "t", "--torque-limit", "a list of one or more values, each a number"),
    ("integrator", 4, "--integrator", "one of ['euler', 'rk4', 'semi-implicit-euler']"),
    ("encoder_counts", "c", "--encoder-counts", "a whole number"),
]


@pytest.mark.parametrize(("name", "value", "option", "valid"), EDITED,
                         ids=[f"{n}={v!r}" for n, v, _, _ in EDITED])
def test_an_edited_summary_of_the_wrong_type_is_one_line_and_exit_2(files, capsys, name, value,
                                                                    option, valid):
    """A recorded value of the wrong type used to reach the code as it was (a raw TypeError
    or ValueError for --robot 5, --path 7, --torque-limit "t", --encoder-counts "c")."""
    summary = json.loads((files["good"].parent / "summary.json").read_text())
    summary["inputs"]["arguments"][name] = value
    edited = files["tmp"] / f"edited-{name}.json"
    edited.write_text(json.dumps(summary))
    out = files["tmp"] / "edited-out"
    capsys.readouterr()
    assert main(["simulate", "--from", str(edited), "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"pinfivebar simulate: error: --from {edited}: its recorded {name!r} (option {option}) "
        f"is {json.dumps(value)}; valid: {valid}\n")
    assert not out.exists()


def test_ctrl_c_is_one_line_and_exit_130(capsys, monkeypatch, tmp_path):
    """Ctrl-C during the tutorial's work (here raised inside it) ends the command with the
    line "interrupted" and code 130, no traceback."""
    import pinfivebar.apps.cli as cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "run_tutorial", interrupted)
    assert main(["tutorial", "--out", str(tmp_path / "t"), "--serial", "--no-scene"]) == 130
    assert capsys.readouterr().err == "pinfivebar tutorial: interrupted\n"


@pytest.mark.parametrize("error", [MemoryError(), MemoryError("out of memory"),
                                   OSError(28, "No space left on device"),
                                   PermissionError(13, "Permission denied")])
def test_memory_and_os_errors_are_one_line_and_exit_2(tmp_path, capsys, monkeypatch, error):
    import pinfivebar.viz.workspace_plot as workspace_plot

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(workspace_plot, "save_workspace_figure", fail)
    assert main(["workspace", "--out", str(tmp_path / "ws.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"pinfivebar workspace: error: {type(error).__name__}: ")


def test_sweep_json_is_strict_json_with_null_for_no_divergence(tmp_path):
    out = tmp_path / "sweep"
    assert main(["sweep", "--out", str(out), "--serial", "--gains", "0.02"]) == 0
    text = (out / "sweep.json").read_text()
    data = json.loads(text, parse_constant=refuse_json)
    assert "NaN" not in text
    for row in data["rows"]:
        # A run that did not diverge has no divergence time: null, not NaN.
        assert (row["status"] == "ok") == (row["diverged_at"] is None)


def test_summary_json_is_strict_json(tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", "--out", str(out), "--duration", "0.3"]) == 0
    summary = json.loads((out / "summary.json").read_text(), parse_constant=refuse_json)
    assert summary["status"] == "ok" and summary["diverged_at_s"] is None


def test_damaged_result_in_a_real_process_is_one_line_and_exit_2(files, tmp_path):
    command = [sys.executable, "-m", "pinfivebar.apps.cli", "export-scene", "--result",
               str(files["damaged"]), "--out", str(tmp_path / "scene.html")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr
    assert lines[0].startswith(f"pinfivebar export-scene: error: {files['damaged']} (")
    assert "is not a readable .npz archive (truncated, corrupted or of another format)" in lines[0]
    assert not Path(tmp_path / "scene.html").exists()


def test_simulate_prints_status_reason_and_saturation(tmp_path, capsys):
    """The one-line outcome names the status, its reason and the saturated fraction."""
    from pinfivebar.apps.cli import main

    assert main(["simulate", "--kp", "0.3", "--kd", "30", "--control-period", "0.01",
                 "--out", str(tmp_path / "a")]) == 0
    line = capsys.readouterr().out
    assert line.startswith("unstable (the torque command of motor ")
    assert "; torque saturated at 9" in line  # 90 %+ of the samples at 5 N m
    # 0.01 N m motors cannot make the reach: "saturated", exit code 1.
    assert main(["simulate", "--torque-limit", "0.01", "--integrator", "euler",
                 "--out", str(tmp_path / "b")]) == 1
    line = capsys.readouterr().out
    assert line.startswith("saturated (the torque was saturated at 9")
    assert "; torque saturated at 99% of the samples" in line
