"""Loading a robot: a URDF of the tree plus its loop-closure sidecar, into Pinocchio."""

from __future__ import annotations

import difflib
import os
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from .._validation import as_vector
from ..exceptions import InvalidInputError, RobotFileError
from ..model.loop import CONTACT_TYPES
from ..model.motors import MotorModel
from ..model.physical import check_moving_bodies
from ..model.settings import Settings
from ..robot import Robot
from .validation import (
    check_link_inertials,
    looks_closed,
    require_file,
    scan_urdf,
    special_kind,
)

__all__ = ["EMBEDDED_ROBOTS", "default_robot_path", "embedded_robot_path", "load_robot"]

#: The robots embedded in the package, by name: each URDF (its sidecar beside it) under
#: the package's ``data`` folder. ``"fivebar"``: the tutorial's parallelogram, the default
#: robot; ``"5bar_linkage"``: a five-bar in the topology and convention of Gepetto's
#: example-parallel-robots ``5bar_linkage`` (motors ``mot1``, ``mot2``, a ``6d`` weld of
#: two tip bodies ``closedloop1_A``/``closedloop1_B``, each on a revolute tip joint), so
#: its welded tip body spins freely: mobility 3 with 2 motors (its numbers are ours).
EMBEDDED_ROBOTS = {"fivebar": "fivebar.urdf", "5bar_linkage": "5bar_linkage/robot.urdf"}


def embedded_robot_path(name: str = "fivebar") -> Path:
    """Path of a robot embedded in the package (:data:`EMBEDDED_ROBOTS`).

    Raises:
        InvalidInputError: If ``name`` is not one of :data:`EMBEDDED_ROBOTS`.
    """
    if name not in EMBEDDED_ROBOTS:
        raise InvalidInputError(
            f"unknown embedded robot {name!r}; valid: {list(EMBEDDED_ROBOTS)}")
    return Path(__file__).resolve().parents[1] / "data" / EMBEDDED_ROBOTS[name]


def default_robot_path() -> Path:
    """Path of the embedded default robot (the tutorial's parallelogram URDF)."""
    return embedded_robot_path("fivebar")


#: The keys a sidecar may hold: the Extended-URDF convention's and pinfivebar's.
SIDECAR_KEYS = ("closed_loop", "type", "name_mot", "gravity", "effector", "motors")
#: The file names looked for beside a URDF, ``<stem>`` + each of these.
SIDECAR_SUFFIXES = (".yaml", ".yml")


def _read_sidecar(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise RobotFileError(f"sidecar {path} is not UTF-8 text: {exc.reason} at byte "
                             f"{exc.start}") from exc
    except OSError as exc:
        raise RobotFileError(f"cannot read sidecar {path}: {exc.strerror}") from exc
    try:
        content = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise RobotFileError(f"malformed sidecar YAML {path}: {exc}") from exc
    if not isinstance(content, dict):
        raise RobotFileError(
            f"sidecar {path} must be a mapping with keys closed_loop, type, name_mot; got "
            f"{type(content).__name__}")
    for key in content:
        if key not in SIDECAR_KEYS:
            close = difflib.get_close_matches(str(key), SIDECAR_KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            warnings.warn(f"sidecar {path}: unknown key {key!r}{hint}, ignored; the keys "
                          f"pinfivebar reads: {list(SIDECAR_KEYS)}", UserWarning,
                          stacklevel=4)
    return content


def _find_sidecar(urdf: Path) -> Path | None:
    """The sidecar beside a URDF (``<stem>.yaml`` or ``.yml``; beside a link's target too).

    Raises:
        RobotFileError: If such a name exists but is not a regular file (a directory).
    """
    places = [urdf]
    if urdf.is_symlink():
        places.append(Path(os.path.realpath(urdf)))
    for place in places:
        for suffix in SIDECAR_SUFFIXES:
            candidate = place.with_suffix(suffix)
            if candidate.is_file():
                return candidate
            if candidate.exists():
                raise RobotFileError(
                    f"the sidecar {candidate} beside {urdf} is not a file (a directory?): "
                    "pass sidecar=... or remove it")
    return None


def _looks_closed(model: pin.Model) -> bool:
    """True for a tree of two or more chains from the base with four or more joints."""
    return looks_closed(model)


def _parse_sidecar(content: dict, path: Path
                   ) -> tuple[tuple[str, str], list[str], np.ndarray | None, str]:
    missing = [k for k in ("closed_loop", "type", "name_mot") if k not in content]
    if missing:
        raise RobotFileError(
            f"sidecar {path} lacks keys {missing} (needs closed_loop, type, name_mot)")
    loops = content["closed_loop"]
    if not isinstance(loops, list) or not all(isinstance(p, list) and len(p) == 2 for p in loops):
        raise RobotFileError(
            f"sidecar {path}: closed_loop must be a list of frame pairs, got {loops!r}")
    if len(loops) != 1:
        raise RobotFileError(
            f"sidecar {path}: pinfivebar handles robots with exactly one loop, got {len(loops)}")
    types = content["type"]
    if not isinstance(types, list) or len(types) != len(loops):
        raise RobotFileError(f"sidecar {path}: type must list one entry per loop, got {types!r}")
    if str(types[0]).lower() not in CONTACT_TYPES:
        raise RobotFileError(
            f"sidecar {path}: closure type {types[0]!r} is not supported; valid types: "
            f"{list(CONTACT_TYPES)}")
    motors = content["name_mot"]
    if not isinstance(motors, list) or not all(isinstance(m, str) for m in motors):
        raise RobotFileError(
            f"sidecar {path}: name_mot must be a list of joint names, got {motors!r}")
    gravity = content.get("gravity")
    if gravity is not None:
        try:
            gravity = np.asarray(gravity, dtype=float)
        except (TypeError, ValueError) as exc:
            raise RobotFileError(
                f"sidecar {path}: gravity must be 3 numbers, got {gravity!r}") from exc
        if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
            raise RobotFileError(
                f"sidecar {path}: gravity must be 3 finite numbers, got {gravity!r}")
    return (str(loops[0][0]), str(loops[0][1])), list(motors), gravity, str(types[0]).lower()


def _parse_effector(content: dict, path: Path) -> str | None:
    """The sidecar's ``effector:`` entry (pinfivebar's; other readers ignore it), or None."""
    effector = content.get("effector")
    if effector is not None and not isinstance(effector, str):
        raise RobotFileError(
            f"sidecar {path}: effector must be the name of a frame, got {effector!r}")
    return effector


def parse_motor_models(content: dict, motors: list[str], path: Path
                       ) -> tuple[MotorModel, ...] | None:
    """The sidecar's ``motors:`` entry (pinfivebar's; other readers ignore it), or None.

    It maps each motor joint of ``name_mot`` to the fields of a
    :class:`~pinfivebar.MotorModel`, e.g. ``motors: {motor_left: {gear_ratio: 20,
    rotor_inertia: 1.0e-5}, ...}``; every motor must be listed.

    Raises:
        RobotFileError: On an entry that is not such a mapping or a bad value.
    """
    entry = content.get("motors")
    if entry is None:
        return None
    if not isinstance(entry, dict) or sorted(map(str, entry)) != sorted(motors):
        raise RobotFileError(
            f"sidecar {path}: motors must map each motor joint {motors} to its motor model "
            f"fields, got {entry!r}")
    try:
        return tuple(MotorModel.from_dict(entry[name]) for name in motors)
    except InvalidInputError as exc:
        raise RobotFileError(f"sidecar {path}: motors: {exc}") from exc


def _build_model(path: Path, settings: Settings) -> pin.Model:
    """Pinocchio's model of a URDF, with the file's text and inertias checked."""
    require_file(path, "URDF")
    check_link_inertials(path, scan_urdf(path), settings.inertia_tolerance)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise RobotFileError(f"Pinocchio cannot read the URDF {path}: {exc}") from exc
    if model.njoints < 2:  # the universe only: nothing moves
        raise RobotFileError(
            f"{path} has no movable joint (its frames: {[f.name for f in model.frames][1:]}); a "
            f"robot needs at least one revolute or prismatic joint to drive")
    check_moving_bodies(model, path, settings.inertia_tolerance)
    return model


def load_robot(
    path: str | os.PathLike | None = None,
    *,
    sidecar: str | os.PathLike | None = None,
    working_mode: str = "+-",
    assembly_mode: str = "+",
    gravity: tuple[float, float, float] | None = None,
    backend: str = "auto",
    settings: Settings | None = None,
) -> Robot:
    """Load a robot from a URDF and its loop-closure sidecar, or from an MJCF file.

    A path ending in ``.xml`` is read as MJCF by :func:`pinfivebar.io.mjcf.load_mjcf`, as
    MuJoCo compiles it (MuJoCo must be installed: ``pip install "pinfivebar[mujoco]"``; its
    loop closure is a ``connect`` equality, its motors the actuated joints). The sidecar
    (Extended-URDF YAML: ``closed_loop``, ``type`` (``3d`` or ``6d``), ``name_mot``;
    pinfivebar also reads ``gravity``, ``effector`` (the endpoint frame of a general loop)
    and ``motors``, see :func:`parse_motor_models`) is looked for beside
    the URDF with the same stem; a URDF without one loads as a serial tree whose joints
    are all motors. Pass ``sidecar`` to name it explicitly (then it must exist).

    Args:
        path: URDF (or ``.xml`` MJCF) file; None loads the embedded default robot (the
            tutorial's).
        sidecar: Sidecar file; None looks for ``<stem>.yaml`` (or ``.yml``) beside the URDF,
            and beside the file it links to if it is a symbolic link. A URDF of two or more
            chains with four or more joints and no sidecar loads as a tree with a
            ``UserWarning``; unknown sidecar keys are warned about, with the closest
            valid one.
        working_mode: Elbow signs for inverse kinematics, see :mod:`pinfivebar.model.modes`.
        assembly_mode: Side on which the distal links meet, see :mod:`pinfivebar.model.modes`.
        gravity: Gravity vector [m/s^2] overriding the sidecar's (default (0, 0, -9.81)).
        backend: ``"auto"`` (the compiled engine if it can run the robot, else Python
            with a ``RuntimeWarning``), ``"compiled"`` or ``"python"``; see
            :func:`pinfivebar.available_backends`.
        settings: Tolerances and iteration counts (default ``Settings()``).

    Returns:
        The robot.

    Raises:
        RobotFileError: On a missing or malformed file, a number in it that does not
            parse or is not finite, a link that is not physical (a negative mass, an
            inertia that is not positive semi-definite or breaks the triangle
            inequality, a moving body without mass), unknown frames or joints, or a
            closure inconsistent with the motors.
        InvalidInputError: On a ``path`` that is not a path, an unknown working or
            assembly mode, or a ``gravity`` that is not 3 finite numbers.
    """
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise InvalidInputError(
            f"path must be a file path (str or os.PathLike) or None, got {type(path).__name__}")
    urdf = default_robot_path() if path is None else Path(path)
    if urdf.suffix.lower() == ".xml":
        if sidecar is not None:
            raise RobotFileError(
                f"a sidecar applies to a URDF only; the MJCF {urdf} declares its loop closure "
                "with a <connect> equality and its motors with actuators")
        from .mjcf import load_mjcf

        return load_mjcf(urdf, working_mode=working_mode, assembly_mode=assembly_mode,
                         gravity=gravity, backend=backend, settings=settings)
    if settings is not None and not isinstance(settings, Settings):
        raise InvalidInputError(
            f"settings must be a pinfivebar Settings, got {type(settings).__name__}")
    model = _build_model(urdf, settings or Settings())
    if sidecar is None:
        sidecar_path = _find_sidecar(urdf)
        if sidecar_path is None and _looks_closed(model):
            warnings.warn(
                f"{urdf} has no sidecar ({urdf.stem}.yaml or .yml beside it), so it loads as "
                f"an open tree whose {model.njoints - 1} joints are all motors; a five-bar "
                "needs its sidecar (closed_loop, type, name_mot): pass sidecar=...",
                UserWarning, stacklevel=2)
    else:
        sidecar_path = Path(sidecar)
        if not sidecar_path.is_file():
            what = special_kind(sidecar_path) or ("a directory" if sidecar_path.is_dir() else "")
            if what:
                raise RobotFileError(f"sidecar path {sidecar_path} is {what}, not a regular "
                                     "file; pass the sidecar file itself")
            raise RobotFileError(f"sidecar file not found: {sidecar_path}")
    motor_models, contact, effector = None, "3d", None
    if sidecar_path is None:
        closure, file_gravity = None, None
        motors = [model.names[j] for j in range(1, model.njoints)]
    else:
        content = _read_sidecar(sidecar_path)
        closure, motors, file_gravity, contact = _parse_sidecar(content, sidecar_path)
        motor_models = parse_motor_models(content, motors, sidecar_path)
        effector = _parse_effector(content, sidecar_path)
    g = gravity if gravity is not None else file_gravity
    if g is not None:
        # The sidecar's gravity is checked already: a bad value here is the argument's.
        g = as_vector(g, 3, "gravity [m/s^2]")
        model.gravity = pin.Motion(g, np.zeros(3))
    return Robot(model, motors, closure, source=urdf, working_mode=working_mode,
                 backend=backend, settings=settings,
                 assembly_mode=assembly_mode, motors=motor_models, closure_type=contact,
                 effector=effector)
