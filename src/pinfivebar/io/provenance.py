"""What a run records of where it came from: its robot, its software and its loop's defaults.

A run of the command line or of :func:`~pinfivebar.tutorial.run_tutorial` writes its
inputs into ``summary.json``, so that it can be repeated and checked: the robot as
:func:`robot_description` gives it (name, files and their SHA-256, geometry, gravity and
modes; :func:`check_robot_files` compares a robot's files with a record), the versions
of the software (:func:`versions`) and the loop options of
:func:`~pinfivebar.simulate` with their defaults (:data:`LOOP_DEFAULTS`).
"""

from __future__ import annotations

import hashlib
import platform
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import NamedTuple

from ..exceptions import RobotFileError
from ..model.geometry import FiveBarGeometry
from ..robot import Robot

__all__ = ["LOOP_DEFAULTS", "LoadedRobot", "check_robot_files", "robot_description",
           "robot_files", "versions"]

#: Default of each loop option of :func:`~pinfivebar.simulate` (None: see its help).
LOOP_DEFAULTS = {"dt": 1e-3, "control_period": None, "control_delay": 0, "saturate": True,
                 "torque_limit": None, "integrator": "rk4", "velocity_estimate": "measured",
                 "encoder_counts": None, "encoder_noise": 0.0, "encoder_seed": 0,
                 "velocity_cutoff": None}


class LoadedRobot(NamedTuple):
    """A loaded robot and how it was named: a family (``tutorial``, ``dextar``, ...) or a file.

    Attributes:
        robot: The loaded robot.
        name: The family's name, or the file's path as given.
        family: The family's name, or None for a file.
        geometry: The family's geometry (None for a file).
    """

    robot: Robot
    name: str
    family: str | None
    geometry: FiveBarGeometry | None


def versions() -> dict[str, str]:
    """Versions of pinfivebar, Pinocchio, NumPy and Python of this run."""
    import numpy
    import pinocchio

    return {"pinfivebar": metadata.version("pinfivebar"), "pinocchio": pinocchio.__version__,
            "numpy": numpy.__version__, "python": platform.python_version()}


def robot_files(robot: Robot) -> dict[str, str]:
    """SHA-256 of each file the robot was loaded from (the URDF and its sidecar), by name."""
    if robot.source is None:
        return {}
    source = Path(robot.source)
    paths = [source]
    if source.suffix.lower() != ".xml" and source.with_suffix(".yaml").is_file():
        paths.append(source.with_suffix(".yaml"))
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def robot_description(loaded: LoadedRobot) -> dict:
    """The robot as a run records it: name, files, SHA-256, geometry, gravity, modes.

    ``geometry`` is the family's :class:`~pinfivebar.FiveBarGeometry` (links with their
    masses and inertias) and None for a file; ``legs`` is the planar geometry read off
    the model (motor positions, link lengths [m]) of any five-bar.
    """
    robot = loaded.robot
    legs = robot.legs
    return {
        "name": loaded.name,
        "family": loaded.family,
        "path": None if robot.source is None else str(Path(robot.source).resolve()),
        "files_sha256": robot_files(robot),
        "geometry": None if loaded.geometry is None else asdict(loaded.geometry),
        "legs": None if legs is None else {side: leg._asdict() for side, leg in
                                           zip(("left", "right"), legs, strict=True)},
        "gravity_m_s2": [float(g) for g in robot.model.gravity.linear],
        "working_mode": robot.working_mode,
        "assembly_mode": robot.assembly_mode,
        "n_motors": robot.n_motors,
        "backend": robot.backend,
    }


def check_robot_files(robot: Robot, recorded: dict, where: str) -> None:
    """Raise unless the robot's files are those ``recorded`` (their SHA-256).

    Raises:
        RobotFileError: Naming the first file whose content differs (or is missing).
    """
    now = robot_files(robot)
    for name, digest in recorded.items():
        if now.get(name) != digest:
            found = now.get(name, "no such file")
            raise RobotFileError(
                f"the robot's file {name} is not the one of {where}: sha256 {found} != "
                f"{digest} recorded (give --robot to run another robot)")
