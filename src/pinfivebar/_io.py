"""Atomic file writing (private): a file is either whole or absent, never half-written.

Every file the package writes goes through :func:`atomic_write`: the content goes to a
hidden temporary file beside the destination, which is then renamed onto it. Only a
regular file (or nothing) is replaced: a directory, device, FIFO or socket at the
destination is refused with :class:`~pinfivebar.exceptions.OutputPathError`, and a
symbolic link is followed to the file it names. The temporary file is removed when the
write fails or is interrupted, by an exception, Ctrl-C (SIGINT) or SIGTERM (while the
main thread writes; nothing can remove it on SIGKILL).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import stat
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .exceptions import OutputPathError

#: Temporary files being written, by every thread (removed by the SIGTERM handler; a
#: set's add and discard are atomic, so no lock that the handler could wait on).
_PENDING: set[str] = set()

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISSOCK, "a socket"))


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it.

    Args:
        path: Final destination: a regular file (replaced), a symbolic link to one (the
            file it names is replaced) or nothing yet; missing folders are created.
        write: Function that writes the whole content to the path it is given.

    Returns:
        The destination as a :class:`~pathlib.Path` (as given).

    Raises:
        OutputPathError: If the destination is not a path, is a directory, a device, a
            FIFO or a socket (or a link to one), lies under a regular file, or its folder
            cannot be created or written to.
        OSError: If ``write`` fails to write the content (a full disk, ...).
    """
    dest, target = check_destination(path)
    _make_folder(dest, target.parent)
    with _removed_on_sigterm() as pending:
        # Registered before it exists, so that no SIGTERM can leave it behind.
        tmp = os.path.join(target.parent, f".{target.name[:120]}.{uuid.uuid4().hex[:12]}.tmp")
        pending.add(tmp)
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        except OSError as exc:
            pending.discard(tmp)
            raise OutputPathError(
                f"cannot write {dest}: cannot create a file in {target.parent} "
                f"({exc.strerror})", dest) from exc
        try:
            write(tmp)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            _check_replaceable(dest, target)
            os.replace(tmp, target)
        except BaseException:
            if os.path.lexists(tmp):
                os.unlink(tmp)
            raise
        finally:
            pending.discard(tmp)
    return dest


def check_destination(path: str | os.PathLike) -> tuple[Path, Path]:
    """Check that ``path`` may be written (see :func:`atomic_write`) without writing it.

    Returns:
        The destination as given and the file that will be replaced (the one a symbolic
        link names), as :class:`~pathlib.Path`.

    Raises:
        OutputPathError: If ``path`` is not a path, is empty, or is a directory, a device,
            a FIFO or a socket (or a link to one), or lies under a regular file.
    """
    if not isinstance(path, str | os.PathLike):
        raise OutputPathError(
            f"an output path must be a file path (str or os.PathLike), got {path!r}", path)
    if os.fspath(path) in ("", b""):
        raise OutputPathError("an output path must name a file, got an empty path", path)
    dest = Path(path)
    target = Path(os.path.realpath(dest)) if os.path.islink(dest) else dest
    _check_replaceable(dest, target)
    blocker = next((p for p in target.parents
                    if os.path.exists(p) and not os.path.isdir(p)), None)
    if blocker is not None:
        raise OutputPathError(
            f"cannot write {dest}: {blocker} is {_kind(blocker)}, not a folder", dest)
    return dest, target


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8)."""

    def _write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)

    return atomic_write(path, _write)


def atomic_write_texts(files: Sequence[tuple[str | os.PathLike, str]]) -> list[Path]:
    """Write several files as a set (UTF-8): all of them are replaced, or none.

    Every destination is checked and every text written to a temporary file beside it
    first; only then are the files renamed into place, each existing one kept in a
    backup until all are in. A failure before the renames (a destination that cannot be
    written, a full disk) replaces nothing; a failure during them puts the replaced files
    back from their backups.

    Args:
        files: (destination, text) pairs.

    Returns:
        The destinations, as given.

    Raises:
        OutputPathError: If a destination cannot be written (see :func:`atomic_write`).
        OSError: If a text cannot be written.
    """
    checked = [(*check_destination(path), text) for path, text in files]
    with _removed_on_sigterm() as pending:
        temps: list[str] = []
        backups: list[str] = []  # hard links (or copies) of the files being replaced
        replaced: list[tuple[str, Path]] = []  # (backup, target) of each file renamed in
        try:
            for dest, target, text in checked:
                _make_folder(dest, target.parent)
                tmp = os.path.join(target.parent,
                                   f".{target.name[:120]}.{uuid.uuid4().hex[:12]}.tmp")
                pending.add(tmp)
                temps.append(tmp)
                with open(tmp, "x", encoding="utf-8") as f:
                    f.write(text)
                umask = os.umask(0)
                os.umask(umask)
                os.chmod(tmp, 0o666 & ~umask)
            for dest, target, _ in checked:
                _check_replaceable(dest, target)
            for tmp, (_, target, _) in zip(temps, checked, strict=True):
                backup = ""
                if os.path.lexists(target):
                    backup = f"{tmp}.old"
                    pending.add(backup)
                    backups.append(backup)
                    try:
                        os.link(target, backup)
                    except OSError:  # a file system without hard links
                        shutil.copy2(target, backup)
                os.replace(tmp, target)
                replaced.append((backup, target))
        except BaseException:
            for backup, target in reversed(replaced):  # put the replaced files back
                if backup:
                    os.replace(backup, target)
                else:
                    os.unlink(target)  # it did not exist before
            raise
        finally:
            for name in temps + backups:
                if os.path.lexists(name):
                    os.unlink(name)
                pending.discard(name)
    return [dest for dest, _, _ in checked]


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""

    def _write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)

    return atomic_write(path, _write)


def json_text(content: object) -> str:
    """Strict JSON of ``content`` (indented, with a final newline).

    Non-finite floats (NaN, inf), which JSON has no word for, are written ``null``;
    numpy scalars and arrays are written as numbers and lists.
    """
    return json.dumps(_plain(content), indent=2, allow_nan=False) + "\n"


def atomic_write_json(path: str | os.PathLike, content: object) -> Path:
    """Write ``content`` to ``path`` as strict JSON (see :func:`json_text`), atomically."""
    return atomic_write_text(path, json_text(content))


def _plain(value: object) -> object:
    """``value`` with non-finite floats as None and numpy values as Python ones."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _check_replaceable(dest: Path, target: Path) -> None:
    """Refuse a destination that exists and is not a regular file."""
    try:
        mode = os.stat(target).st_mode
    except (FileNotFoundError, NotADirectoryError):  # new, or under a file (named later)
        return
    except OSError as exc:  # a name too long, a loop of links, no permission
        raise OutputPathError(f"cannot write {dest}: {exc.strerror}", dest) from exc
    if stat.S_ISREG(mode):
        return
    link = f" (a link to {target})" if target != dest else ""
    raise OutputPathError(
        f"cannot write {dest}: it is {_kind(target)}{link}; an output must be a regular "
        "file or a new path", dest)


def _kind(path: Path) -> str:
    """What is at ``path``, in words ("a directory", "a character device", ...)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return "not a folder"
    if stat.S_ISREG(mode):
        return "a file"
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _make_folder(dest: Path, folder: Path) -> None:
    """Create the destination's folder, or say which part of it is in the way."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        blocker = next((p for p in (folder, *folder.parents)
                        if os.path.exists(p) and not os.path.isdir(p)), folder)
        raise OutputPathError(
            f"cannot write {dest}: {blocker} is {_kind(blocker)}, not a folder", dest) from exc
    except OSError as exc:
        raise OutputPathError(
            f"cannot write {dest}: cannot create the folder {folder} ({exc.strerror})",
            dest) from exc


@contextmanager
def _removed_on_sigterm() -> Iterator[set[str]]:
    """Context: temporary files added to its set are removed if SIGTERM ends the process.

    In the main thread, while SIGTERM has its default action (ending the process), a
    handler is installed for the duration that removes every pending temporary file and
    then ends the process by SIGTERM as before (same exit status). An ignored SIGTERM or
    a handler of the program's own is left in place (a handler that raises, such as
    ``sys.exit``, reaches the write's cleanup as an exception), and so is SIGTERM in other
    threads, where no signal handler can be set. Writes nested in a write share the
    outer one's handler.
    """
    install = (threading.current_thread() is threading.main_thread()
               and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)
    if install:
        signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield _PENDING
    finally:
        if install:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _on_sigterm(signum: int, frame: object) -> None:
    """Remove the pending temporary files, then end the process by SIGTERM."""
    for tmp in list(_PENDING):
        try:
            os.unlink(tmp)
        except OSError:
            pass
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.kill(os.getpid(), signal.SIGTERM)
