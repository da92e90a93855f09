"""The robots of the command line: a file or a named family, its description and reach.

``--robot`` names a URDF (sidecar beside it) or MJCF file, or one of the families of
:class:`~pinfivebar.FiveBarGeometry` (:data:`FAMILIES`): ``tutorial`` is the embedded
default robot (the tutorial's parallelogram), the others are written from their
geometry into a folder (the run's output folder) and loaded from there. A run records
its robot with :func:`~pinfivebar.io.provenance.robot_description` (name, files and
their SHA-256, geometry, gravity and modes), so that the same robot can be loaded again
and checked (:func:`~pinfivebar.io.provenance.check_robot_files`).

Without ``--start``/``--goal`` a reach is chosen by :func:`default_reach`: the
tutorial's on the tutorial robot, and on any other five-bar a straight reach through the
well-conditioned part of its workspace (see there).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TypedDict

import numpy as np

from ..exceptions import InvalidInputError, RobotFileError
from ..io.loading import load_robot
from ..io.provenance import LoadedRobot
from ..model.geometry import FiveBarGeometry
from ..model.modes import check_assembly_mode
from ..model.workspace import compute_workspace, five_bar_solution
from ..tutorial.reach import TUTORIAL_DISPLACEMENT, TUTORIAL_DURATION, TUTORIAL_START

__all__ = ["FAMILIES", "default_reach", "family_files", "resolve_robot"]

#: The named robot families, by name: the geometry each is written from (None: the
#: embedded default robot, the tutorial's parallelogram).
FAMILIES: dict[str, Callable[[], FiveBarGeometry] | None] = {
    "tutorial": None,
    "dextar": FiveBarGeometry.dextar,
    "pantograph": FiveBarGeometry.pantograph,
    "vertical": FiveBarGeometry.vertical,
    "bordalba": FiveBarGeometry.bordalba,
}

#: Smallest type 1 measure and type 2 measure (dimensionless sines, see
#: :mod:`pinfivebar.model.singularities`) along a default reach: well inside the
#: workspace, far from both kinds of singularity.
REACH_MARGIN = 0.5
#: Length of a default reach, as a fraction of the robot's longest link (the tutorial's
#: reach is 1.1 link lengths long; half a link keeps the reach in the central region).
REACH_LENGTH = 0.5
#: Grid points along the longer side of the workspace searched for a default reach.
REACH_RESOLUTION = 81


class _Modes(TypedDict):
    """The working and assembly modes given to :func:`~pinfivebar.load_robot`."""

    working_mode: str
    assembly_mode: str


def family_files(family: str) -> tuple[str, ...]:
    """Names of the files a family's robot is written to (none for ``tutorial``)."""
    return () if FAMILIES.get(family) is None else (f"{family}.urdf", f"{family}.yaml")


def resolve_robot(spec: str | os.PathLike | None, folder: str | os.PathLike | None, *,
                  gravity=None, working_mode: str | None = None,
                  assembly_mode: str | None = None) -> LoadedRobot:
    """Load the robot named on the command line.

    Args:
        spec: A family name (see :data:`FAMILIES`), a URDF or MJCF path, or None for the
            ``tutorial`` family.
        folder: Where a family's URDF and sidecar are written (``<family>.urdf`` and
            ``.yaml``); unused for ``tutorial`` and for files.
        gravity: Gravity [m/s^2], 3 numbers; None keeps the robot's own (its sidecar's).
        working_mode: Working mode; None for ``"+-"``.
        assembly_mode: Assembly mode; None for ``"+"``.

    Raises:
        RobotFileError: If ``spec`` is neither a family nor an existing file (the message
            lists the families), or the file does not load.
        InvalidInputError: On a bad gravity or mode.
    """
    name = "tutorial" if spec is None else os.fspath(spec)
    modes = _Modes(working_mode=working_mode or "+-", assembly_mode=assembly_mode or "+")
    if name in FAMILIES:
        make = FAMILIES[name]
        if make is None:
            return LoadedRobot(load_robot(None, gravity=gravity, **modes), name, name, None)
        geometry = make()
        if folder is None:
            raise InvalidInputError(f"the {name} robot needs a folder to be written to")
        path = geometry.write_urdf(Path(folder) / family_files(name)[0])
        return LoadedRobot(load_robot(path, gravity=gravity, **modes), name, name, geometry)
    if not os.path.isfile(name):
        raise RobotFileError(
            f"--robot {name!r}: no such robot family or file; families: {list(FAMILIES)}, "
            "or the path of a URDF (its sidecar beside it) or MJCF .xml file")
    return LoadedRobot(load_robot(name, gravity=gravity, **modes), name, None, None)


def default_reach(loaded: LoadedRobot) -> tuple[np.ndarray, np.ndarray, float]:
    """Start [m], goal [m] and duration [s] of the reach run when none is given.

    On the ``tutorial`` robot: the tutorial's reach, (0.273, 0.273) -> (0.073, 0.173) m
    in 2 s. On any other five-bar, in its working and assembly modes, on a grid over
    its workspace (:func:`~pinfivebar.compute_workspace`): the *good* points are those
    both legs reach with the type 1 and type 2 measures above :data:`REACH_MARGIN`; the
    start is the good point of smallest Jacobian condition number, the goal the good
    point farthest from it, at most :data:`REACH_LENGTH` longest links away, whose
    straight segment from the start is good throughout (both rounded to 0.1 mm); 2 s,
    as the tutorial's.

    Raises:
        InvalidInputError: If the robot is not a five-bar, or its workspace has no good
            point.
    """
    if loaded.family == "tutorial":
        start = np.array(TUTORIAL_START)
        return start, start + np.array(TUTORIAL_DISPLACEMENT), TUTORIAL_DURATION
    robot = loaded.robot
    legs = robot.legs
    if legs is None and robot.is_closed:  # a general single loop: no workspace map
        x = robot.endpoint(robot.state.motor_angles)
        raise InvalidInputError(
            f"{loaded.name} is a general single loop (not a planar five-bar): its default "
            f"reach cannot be computed; give --start X Y and --goal X Y [m] in its plane "
            f"(its endpoint is now at {[round(float(c), 6) for c in x]} m)")
    if legs is None:
        raise InvalidInputError(
            f"{loaded.name} is not a five-bar (no loop closure): a reach of the endpoint "
            "needs one")
    sigma = check_assembly_mode(robot.assembly_mode)

    def good(px: np.ndarray, py: np.ndarray) -> np.ndarray:
        s = five_bar_solution(legs, robot.working_mode, px, py)
        with np.errstate(invalid="ignore"):
            return s.reach & (s.type1 > REACH_MARGIN) & (sigma * s.type2 > REACH_MARGIN)

    ws = compute_workspace(robot, resolution=REACH_RESOLUTION)
    px, py = np.meshgrid(ws.x, ws.y)
    ok = good(px, py)
    if not ok.any():
        raise InvalidInputError(
            f"{loaded.name} has no point of its workspace ({robot.working_mode!r}, "
            f"{robot.assembly_mode!r}) with both singularity measures above {REACH_MARGIN}: "
            "give --start and --goal")
    cond = np.where(ok, ws.condition_number, np.inf)
    first = np.unravel_index(np.argmin(cond), cond.shape)
    start = np.array([px[first], py[first]])
    points = np.stack([px[ok], py[ok]], axis=1)
    s = np.linspace(0.0, 1.0, 17)
    segments = start + s[None, :, None] * (points - start)[:, None, :]
    inside = good(segments[..., 0], segments[..., 1]).all(axis=1)
    distance = np.linalg.norm(points - start, axis=1)
    distance = np.where(inside & (distance <= REACH_LENGTH * legs.length_scale), distance, -1.0)
    goal = points[int(np.argmax(distance))]
    # To 0.1 mm, for a record that reads well: far less than the margins move.
    return np.round(start, 4) + 0.0, np.round(goal, 4) + 0.0, TUTORIAL_DURATION

