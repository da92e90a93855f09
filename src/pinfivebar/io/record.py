"""A robot stored with its results: the text of its files, its gravity and its modes.

A :class:`~pinfivebar.SimulationResult` keeps the :class:`RobotRecord` of the robot it
was simulated on (as JSON, ``result.robot_record``), so a result saved to ``.npz`` and
moved to another machine is drawn on the same robot there: the record holds the text of
the URDF (or MJCF) file and of the loop-closure sidecar, not a path.

The record describes the robot as its files do, with the gravity, modes and settings it
was loaded with; changes made to ``robot.model`` in memory after loading are not part of
it (a drawing checks that the loop closes on the rebuilt robot).
"""

from __future__ import annotations

import json
import math
import os
import weakref
from dataclasses import dataclass, field, fields
from pathlib import Path

from .._io import atomic_write_texts
from ..exceptions import PinFiveBarError, RobotFileError
from ..model.settings import Settings
from ..robot import Robot
from .loading import load_robot

__all__ = ["RobotRecord", "record_json"]

#: Format tag written in every record, checked when one is read.
FORMAT = "pinfivebar.robot_record/1"


@dataclass(frozen=True)
class RobotRecord:
    """What is needed to rebuild a loaded robot without its files.

    Attributes:
        file_name: Base name of the robot's file (``.xml`` for MJCF, else a URDF).
        file_text: Text of that file.
        sidecar_text: Loop-closure sidecar (Extended-URDF YAML) of a URDF five-bar, written
            from the robot's closure frames, motors and gravity; "" for MJCF and trees.
        gravity: Gravity [m/s^2] of the robot's model.
        working_mode: Working mode (see :mod:`pinfivebar.model.modes`).
        assembly_mode: Assembly mode.
        settings: Fields of the robot's :class:`~pinfivebar.Settings`, by name.
        payload: Point mass at the endpoint [kg] (:meth:`~pinfivebar.Robot.with_payload`;
            0 in records saved before it existed).
    """

    file_name: str
    file_text: str
    sidecar_text: str
    gravity: tuple[float, float, float]
    working_mode: str
    assembly_mode: str
    settings: dict = field(default_factory=dict)
    payload: float = 0.0

    @classmethod
    def of(cls, robot: Robot) -> RobotRecord | None:
        """The record of a loaded robot, or None if it cannot be recorded.

        A robot cannot be recorded when it has no readable source file, or when it is a
        tree whose motors are not all of its joints (its file alone would not say so).
        """
        if robot.source is None:
            return None
        source = Path(robot.source)
        try:
            text = source.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return None
        model = robot.model
        gx, gy, gz = (float(g) for g in model.gravity.linear)
        gravity = (gx, gy, gz)
        sidecar = ""
        if source.suffix.lower() != ".xml":
            if robot.is_closed:
                # JSON values are YAML flow values: a valid sidecar, written quickly.
                entries = [("closed_loop", [list(robot.closure_frames or ())]),
                           ("type", [robot.closure_type]),
                           ("name_mot", list(robot.motor_joints)), ("gravity", list(gravity))]
                if robot.loop is not None:
                    entries.append(("effector", robot.endpoint_frame))
                if robot.motors is not None:
                    entries.append(("motors", {name: motor.as_dict() for name, motor in
                                               zip(robot.motor_joints, robot.motors,
                                                   strict=True)}))
                sidecar = "".join(f"{key}: {json.dumps(value)}\n" for key, value in entries)
            elif list(robot.motor_joints) != [model.names[j] for j in range(1, model.njoints)]:
                return None
        settings = {f.name: getattr(robot.settings, f.name) for f in fields(Settings)}
        return cls(source.name, text, sidecar, gravity, robot.working_mode,
                   robot.assembly_mode, settings, robot.payload)

    def to_json(self) -> str:
        """The record as JSON text (what a saved result stores)."""
        return json.dumps({"format": FORMAT, **{f.name: getattr(self, f.name)
                                                 for f in fields(self)}})

    @classmethod
    def from_json(cls, text: str) -> RobotRecord:
        """Read a record written by :meth:`to_json`.

        Raises:
            RobotFileError: If ``text`` is not such a record.
        """
        try:
            content = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise RobotFileError(f"the stored robot record is not valid JSON: {exc}") from exc
        if not isinstance(content, dict) or content.get("format") != FORMAT:
            tag = content.get("format") if isinstance(content, dict) else type(content).__name__
            raise RobotFileError(
                f"the stored robot record has format {tag!r}; valid: {FORMAT!r}")
        names = [f.name for f in fields(cls) if f.name in content or f.name != "payload"]
        missing = [n for n in names if n not in content]
        if missing:
            raise RobotFileError(f"the stored robot record lacks {missing} (needs {names})")
        record = {n: content[n] for n in names}
        texts = ("file_name", "file_text", "sidecar_text", "working_mode", "assembly_mode")
        bad = [n for n in texts if not isinstance(record[n], str)]
        gravity = record["gravity"]
        if not (isinstance(gravity, list) and len(gravity) == 3
                and all(isinstance(g, int | float) and math.isfinite(g) for g in gravity)):
            bad.append("gravity")
        if not isinstance(record["settings"], dict):
            bad.append("settings")
        payload = record.get("payload", 0.0)
        if isinstance(payload, bool) or not isinstance(payload, int | float) \
                or not (math.isfinite(payload) and payload >= 0.0):
            bad.append("payload")
        if bad or not Path(record["file_name"]).name:
            raise RobotFileError(
                f"the stored robot record has invalid {bad or ['file_name']}: text for "
                f"{list(texts)} (a non-empty file name), 3 finite numbers for gravity, a "
                "mapping for settings, a mass >= 0 [kg] for payload")
        record["gravity"] = tuple(float(g) for g in gravity)
        return cls(**record)

    def build(self, directory: str | os.PathLike, backend: str = "auto") -> Robot:
        """Write the recorded files into ``directory`` and load the robot from them.

        The robot's ``source`` is the file written there: keep the directory while the
        robot is used for anything that reads its file (a scene reads its visuals).

        Args:
            directory: Folder for the robot's files (created if missing).
            backend: Backend of the rebuilt robot (see :func:`pinfivebar.load_robot`).

        Raises:
            RobotFileError: If the recorded files do not load.
        """
        folder = Path(directory)
        path = folder / Path(self.file_name).name
        sidecar = folder / f"{path.stem}.yaml" if self.sidecar_text else None
        # The robot's files as a set: both replaced, or neither.
        atomic_write_texts([(path, self.file_text)]
                           + ([(sidecar, self.sidecar_text)] if sidecar is not None else []))
        known = {f.name for f in fields(Settings)}
        try:
            settings = Settings(**{k: v for k, v in self.settings.items() if k in known})
            robot = load_robot(path, sidecar=sidecar, gravity=self.gravity,
                               working_mode=self.working_mode,
                               assembly_mode=self.assembly_mode, backend=backend,
                               settings=settings)
            return robot.with_payload(self.payload) if self.payload else robot
        except PinFiveBarError as exc:
            raise RobotFileError(
                f"the stored robot {self.file_name!r} does not load: {exc}") from exc


#: Records already written, by what they are made of (the source file's identity and
#: everything else the record holds): every simulate() stores one, most of the same robot.
_JSON_CACHE: dict[tuple, str] = {}
#: Per robot object: (stamp, text) of its last record (see record_json).
_PER_ROBOT: weakref.WeakKeyDictionary[Robot, tuple[tuple, str]] = weakref.WeakKeyDictionary()


def record_json(robot: Robot) -> str:
    """JSON of the robot's :class:`RobotRecord`, or "" if it cannot be recorded."""
    key = None
    st = None
    if robot.source is not None:
        try:
            st = os.stat(robot.source)
        except OSError:
            st = None
    # The same robot, unchanged (its model: revision; its modes; its file on disk): the
    # text it had, without hashing the full key (simulate asks at every run).
    stamp = (robot.revision, robot.working_mode, robot.assembly_mode,
             None if st is None else (st.st_mtime_ns, st.st_size, st.st_ino))
    kept = _PER_ROBOT.get(robot)
    if kept is not None and kept[0] == stamp:
        return kept[1]
    if robot.source is not None:
        if st is not None:
            key = (str(robot.source), st.st_mtime_ns, st.st_size, st.st_ino,
                   tuple(float(g) for g in robot.model.gravity.linear), robot.working_mode,
                   robot.assembly_mode, robot.closure_frames, robot.motor_joints,
                   robot.settings, robot.motors, robot.payload)
            text = _JSON_CACHE.get(key)
            if text is not None:
                _PER_ROBOT[robot] = (stamp, text)
                return text
    record = RobotRecord.of(robot)
    text = "" if record is None else record.to_json()
    if key is not None:
        if len(_JSON_CACHE) >= 32:
            _JSON_CACHE.pop(next(iter(_JSON_CACHE)))
        _JSON_CACHE[key] = text
    _PER_ROBOT[robot] = (stamp, text)
    return text
