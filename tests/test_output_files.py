"""Every file the package writes: atomic, only onto a regular file, strict JSON, no leftovers.

The writers go through :mod:`pinfivebar._io`; these tests check what it refuses (the
destination is left as it was), what it leaves behind when a write is interrupted
(nothing, on an exception, SIGINT or SIGTERM, each in a real process) and that no writer
in the package bypasses it.
"""

from __future__ import annotations

import ast
import json
import math
import os
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from pinfivebar._io import atomic_write, atomic_write_json, atomic_write_text, json_text
from pinfivebar.exceptions import InvalidInputError, OutputPathError, PinFiveBarError

SRC = Path(__file__).resolve().parents[1] / "src" / "pinfivebar"

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX files and signals")


def leftovers(folder: Path) -> list[str]:
    """Hidden temporary files left in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def refuse_json(constant: str):
    raise ValueError(f"bare {constant} is not JSON")


# ---------------------------------------------------------------- what is refused
def test_write_onto_a_directory_is_refused(tmp_path):
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "kept.txt").write_text("kept")
    with pytest.raises(OutputPathError, match=r"^cannot write .*folder: it is a directory; an "
                                              r"output must be a regular file or a new path$"):
        atomic_write_text(folder, "text")
    assert folder.is_dir() and (folder / "kept.txt").read_text() == "kept"
    assert leftovers(tmp_path) == []


def test_write_onto_a_character_device_is_refused(tmp_path):
    device = Path(os.devnull)
    assert stat.S_ISCHR(os.stat(device).st_mode)
    with pytest.raises(OutputPathError, match=r"^cannot write /dev/null: it is a character "
                                              r"device; an output must be a regular file"):
        atomic_write_text(device, "text")
    assert stat.S_ISCHR(os.stat(device).st_mode)


def test_write_onto_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputPathError, match=r"it is a FIFO \(named pipe\)"):
        atomic_write_text(fifo, "text")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert leftovers(tmp_path) == []


def test_write_onto_a_socket_is_refused(tmp_path):
    path = tmp_path / "s.sock"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        server.bind(str(path))
        with pytest.raises(OutputPathError, match=r"it is a socket;"):
            atomic_write_text(path, "text")
        assert stat.S_ISSOCK(os.lstat(path).st_mode)
    finally:
        server.close()


def test_write_through_a_link_to_a_device_is_refused(tmp_path):
    link = tmp_path / "out.png"
    link.symlink_to(os.devnull)
    with pytest.raises(OutputPathError, match=r"it is a character device \(a link to /dev/null\)"):
        atomic_write_text(link, "text")
    assert link.is_symlink() and stat.S_ISCHR(os.stat(link).st_mode)


def test_write_through_a_link_to_a_file_replaces_the_file_and_keeps_the_link(tmp_path):
    target = tmp_path / "real" / "data.txt"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "data.txt"
    link.symlink_to(target)
    assert atomic_write_text(link, "new") == link
    assert link.is_symlink() and target.read_text() == "new"
    assert leftovers(tmp_path) == [] and leftovers(target.parent) == []


def test_write_replaces_a_regular_file(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("old")
    atomic_write_text(path, "new")
    assert path.read_text() == "new" and leftovers(tmp_path) == []


@pytest.mark.parametrize("parts", [("file.txt", "x.npz"), ("file.txt", "sub", "x.npz")])
def test_write_under_a_regular_file_is_refused(tmp_path, parts):
    blocker = tmp_path / "file.txt"
    blocker.write_text("kept")
    path = tmp_path.joinpath(*parts)
    with pytest.raises(OutputPathError,
                       match=rf"^cannot write .*x\.npz: .*file\.txt is a file, not a folder$"):
        atomic_write_text(path, "text")
    assert blocker.read_text() == "kept"


def test_write_under_a_device_is_refused():
    with pytest.raises(OutputPathError, match=r"/dev/null is a character device, not a folder$"):
        atomic_write_text(Path(os.devnull) / "x.json", "text")


@pytest.mark.parametrize(("path", "message"), [
    (None, "an output path must be a file path (str or os.PathLike), got None"),
    (3, "an output path must be a file path (str or os.PathLike), got 3"),
    ("", "an output path must name a file, got an empty path"),
])
def test_write_to_a_non_path_is_refused(path, message):
    with pytest.raises(OutputPathError, match=f"^{message.replace('(', '.').replace(')', '.')}$"):
        atomic_write_text(path, "text")


def test_output_path_error_is_the_package_s_invalid_input():
    assert issubclass(OutputPathError, InvalidInputError)
    assert issubclass(OutputPathError, PinFiveBarError) and issubclass(OutputPathError, ValueError)


def test_write_in_a_folder_without_permission_is_refused(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes anywhere")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match=r"cannot create a file in .*locked "
                                                  r"\(Permission denied\)$"):
            atomic_write_text(locked / "a.txt", "text")
    finally:
        locked.chmod(0o700)


def test_failed_write_leaves_no_temporary_and_no_destination(tmp_path):
    def fail(tmp: str) -> None:
        Path(tmp).write_text("half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(tmp_path / "a.txt", fail)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- interrupted writes
SLOW_WRITER = textwrap.dedent("""
    import signal, sys, time
    from pinfivebar._io import atomic_write

    def write(tmp):
        with open(tmp, "wb") as f:
            for _ in range(10_000):
                f.write(b"x" * 4096)
                f.flush()
                print("writing", flush=True)
                time.sleep(0.005)

    if sys.argv[2] == "own-handler":
        def stop(signum, frame):
            sys.exit(7)
        signal.signal(signal.SIGTERM, stop)
    atomic_write(sys.argv[1], write)
""")


def interrupt_slow_write(folder: Path, sig: int, mode: str = "default"
                         ) -> subprocess.CompletedProcess:
    """Start a process writing folder/big.bin slowly, send it ``sig`` mid-write."""
    proc = subprocess.Popen([sys.executable, "-c", SLOW_WRITER, str(folder / "big.bin"), mode],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(5):  # a few chunks are on disk: the temporary file exists
        assert proc.stdout.readline() == "writing\n"
    assert len(leftovers(folder)) == 1
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_sigterm_during_a_write_leaves_no_temporary(tmp_path):
    done = interrupt_slow_write(tmp_path, signal.SIGTERM)
    assert done.returncode == -signal.SIGTERM, done.stderr  # still ended by the signal
    assert list(tmp_path.iterdir()) == []


def test_sigint_during_a_write_leaves_no_temporary(tmp_path):
    done = interrupt_slow_write(tmp_path, signal.SIGINT)
    assert done.returncode in (1, -signal.SIGINT) and "KeyboardInterrupt" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_sigterm_with_the_program_s_own_handler_leaves_no_temporary(tmp_path):
    """A handler of the program's own is kept; it raises, and the write cleans up."""
    done = interrupt_slow_write(tmp_path, signal.SIGTERM, "own-handler")
    assert done.returncode == 7, done.stderr
    assert list(tmp_path.iterdir()) == []


def test_sigterm_handler_is_restored_after_a_write(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    seen = []
    atomic_write(tmp_path / "a.txt",
                 lambda tmp: seen.append(signal.getsignal(signal.SIGTERM)) or
                 Path(tmp).write_text("x"))
    assert signal.getsignal(signal.SIGTERM) is before
    if before is signal.SIG_DFL:
        assert seen[0] is not signal.SIG_DFL  # a cleanup handler during the write


# ---------------------------------------------------------------- strict JSON
def test_json_writes_null_for_non_finite_numbers(tmp_path):
    content = {"nan": math.nan, "inf": -math.inf, "numpy": np.float64("nan"),
               "array": np.array([1.5, np.nan]), "nested": [{"x": (math.inf, 2)}],
               "int": np.int64(3), "flag": np.bool_(True), "finite": 0.25}
    path = atomic_write_json(tmp_path / "s.json", content)
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    parsed = json.loads(text, parse_constant=refuse_json)
    assert parsed == {"nan": None, "inf": None, "numpy": None, "array": [1.5, None],
                      "nested": [{"x": [None, 2]}], "int": 3, "flag": True, "finite": 0.25}
    assert json_text(content) == text


# ---------------------------------------------------------------- every writer
WRITE_CALLS = {"savefig", "savez", "savez_compressed", "save", "write_text", "write_bytes",
               "dump", "tofile"}


def _writes_a_file(node: ast.Call) -> bool:
    """A call that writes a file: ``open(..., "w"/"wb"/"a"/"x")`` or a saver above."""
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    if name == "open":
        modes = [a for a in node.args[1:2]] + [k.value for k in node.keywords if k.arg == "mode"]
        return any(isinstance(m, ast.Constant) and set(str(m.value)) & set("wax+")
                   for m in modes)
    if name in WRITE_CALLS and isinstance(func, ast.Attribute):
        owner = ast.unparse(func.value)
        return not (name == "save" and owner not in ("np", "numpy"))
    return False


def direct_writes(source: str) -> list[str]:
    """Calls in ``source`` that write a file outside a callback of atomic_write.

    Each call that writes a file must sit in a function or lambda whose first parameter
    is ``tmp``: the callback handed to :func:`pinfivebar._io.atomic_write`.
    """
    tree = ast.parse(source)
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and _writes_a_file(node)):
            continue
        scope = parents.get(node)
        while scope is not None and not isinstance(
                scope, ast.FunctionDef | ast.Lambda | ast.AsyncFunctionDef):
            scope = parents.get(scope)
        params = [a.arg for a in scope.args.args] if scope is not None else []
        if params[:1] != ["tmp"]:
            found.append(f"{node.lineno} {ast.unparse(node)}")
    return found


def test_direct_writes_are_found():
    """The check below can fail: it finds each kind of direct write."""
    source = textwrap.dedent("""
        def save(fig, path, arrays):
            fig.savefig(path)
            np.savez(path, **arrays)
            open(path, "w").write("x")
            Path(path).write_text("x")
            atomic_write(path, lambda tmp: fig.savefig(tmp))
            open(path).read()
    """)
    assert sorted(int(line.split()[0]) for line in direct_writes(source)) == [3, 4, 5, 6]


def test_every_writer_goes_through_atomic_write():
    """Outside _io.py, a file is written only to the temporary path of atomic_write."""
    offenders = [f"{path.relative_to(SRC)}:{line}" for path in sorted(SRC.rglob("*.py"))
                 if path.name != "_io.py"
                 for line in direct_writes(path.read_text(encoding="utf-8"))]
    assert not offenders, "files written around pinfivebar._io:\n" + "\n".join(offenders)


def test_no_json_is_written_with_bare_nan():
    """JSON files are written by atomic_write_json (strict), not json.dumps + write."""
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                    and node.func.id in ("atomic_write_text", "atomic_write_bytes") \
                    and "json.dump" in ast.unparse(node):
                offenders.append(f"{path.relative_to(SRC)}:{node.lineno}")
    assert not offenders, offenders


def test_slow_write_is_whole_or_absent_for_a_reader(tmp_path):
    """A reader never sees a partial file: before the rename there is none."""
    path = tmp_path / "a.bin"

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(b"x" * 1000)
            assert not path.exists()
            time.sleep(0.01)
            f.write(b"y" * 1000)

    atomic_write(path, write)
    assert path.read_bytes() == b"x" * 1000 + b"y" * 1000


def test_a_name_too_long_is_refused(tmp_path):
    name_max = os.pathconf(tmp_path, "PC_NAME_MAX")
    with pytest.raises(OutputPathError, match=r": File name too long$"):
        atomic_write_text(tmp_path / ("a" * (name_max + 1)), "text")
    assert list(tmp_path.iterdir()) == []


def test_the_longest_name_is_written_despite_the_temporary_s_suffix(tmp_path):
    name = "a" * (os.pathconf(tmp_path, "PC_NAME_MAX") - 4) + ".txt"
    atomic_write_text(tmp_path / name, "text")
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_a_loop_of_links_is_refused(tmp_path):
    (tmp_path / "one").symlink_to(tmp_path / "two")
    (tmp_path / "two").symlink_to(tmp_path / "one")
    with pytest.raises(OutputPathError, match=r"one: Too many levels of symbolic links$"):
        atomic_write_text(tmp_path / "one", "text")
    assert (tmp_path / "one").is_symlink() and (tmp_path / "two").is_symlink()


try:
    from hypothesis import given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover
    given = None

if given is not None:
    json_values = st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
        lambda inner: st.lists(inner, max_size=4)
        | st.dictionaries(st.text(max_size=4), inner, max_size=4), max_leaves=20)

    def finite_or_none(value):
        """The value JSON should hold: non-finite floats as None, tuples as lists."""
        if isinstance(value, float):
            return value if math.isfinite(value) else None
        if isinstance(value, dict):
            return {k: finite_or_none(v) for k, v in value.items()}
        if isinstance(value, list):
            return [finite_or_none(v) for v in value]
        return value

    @settings(max_examples=200, deadline=None)
    @given(json_values)
    def test_json_text_is_strict_for_any_content(value):
        assert json.loads(json_text(value), parse_constant=refuse_json) == finite_or_none(value)


def test_write_urdf_replaces_both_files_or_neither(tmp_path, monkeypatch):
    """Issue 27: a sidecar that cannot be written left the user's URDF replaced."""
    import os

    from pinfivebar import FiveBarGeometry
    from pinfivebar.exceptions import OutputPathError

    urdf = tmp_path / "robot.urdf"
    urdf.write_text("the user's URDF")
    (tmp_path / "robot.yaml").mkdir()  # the sidecar's destination is a folder
    with pytest.raises(OutputPathError, match="robot.yaml"):
        FiveBarGeometry.tutorial().write_urdf(urdf)
    assert urdf.read_text() == "the user's URDF"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.urdf", "robot.yaml"]

    # A failure while renaming (the second rename): the first file is put back.
    (tmp_path / "robot.yaml").rmdir()
    (tmp_path / "robot.yaml").write_text("the user's sidecar")
    real_replace, calls = os.replace, []

    def failing_replace(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="No space left"):
        FiveBarGeometry.tutorial().write_urdf(urdf)
    monkeypatch.setattr(os, "replace", real_replace)
    assert urdf.read_text() == "the user's URDF"
    assert (tmp_path / "robot.yaml").read_text() == "the user's sidecar"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.urdf", "robot.yaml"]

    # And when both can be written, both are replaced.
    FiveBarGeometry.tutorial().write_urdf(urdf)
    assert "<robot" in urdf.read_text() and "closed_loop" in (tmp_path / "robot.yaml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.urdf", "robot.yaml"]
