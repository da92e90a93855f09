"""Static MeshCat scenes: one self-contained HTML file of a robot or of a simulation.

:func:`export_scene` draws the robot's URDF visuals at poses computed by Pinocchio and,
for a simulation result, the desired and actual endpoint paths and the motion as an
animation that plays in the page. The file holds MeshCat's viewer (three.js) and the
scene, so it opens offline in any browser with WebGL; nothing else is needed.

The scene is written without MeshCat's server: each command (``set_object``,
``set_transform``, ``set_property``, ``set_animation``) is built with MeshCat's own
command classes (:mod:`pinfivebar.viz.scene_commands`) and encoded with msgpack exactly
as the server would send it, then embedded in base64 and fed to the viewer's
``handle_command_bytearray`` when the page loads, in order.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text, check_destination
from .._validation import as_positive_float, as_vector
from ..exceptions import InvalidInputError, PinFiveBarError, RobotFileError, WorkspaceError
from ..robot import Robot
from .scene_commands import PATH_COLOURS, scene_commands

__all__ = ["export_scene"]

#: Default upper bound on the animation's keyframe rate [1/s].
DEFAULT_FPS = 60.0
#: Most keyframes in an animation; longer motions get a lower keyframe rate.
MAX_FRAMES = 600
#: Largest closure residual, as a fraction of the robot's longest link, by which a
#: result's configurations may open the loop of the robot they are drawn on (beyond the
#: result's own residual).
MISMATCH_TOLERANCE = 1e-6
#: Attributes a simulation result must have to be drawn.
_RESULT_FIELDS = ("t", "q_full", "x", "x_desired")


def _viewer_js() -> str:
    """MeshCat's bundled viewer script (three.js and the viewer), as text."""
    try:
        source = resources.files("meshcat") / "viewer" / "dist" / "main.min.js"
        text = source.read_text(encoding="utf-8")
    except (ModuleNotFoundError, OSError) as exc:
        raise PinFiveBarError(
            "export_scene needs the MeshCat viewer script meshcat/viewer/dist/main.min.js "
            "from the meshcat package (pip install 'meshcat>=0.3.2,<0.4')") from exc
    # A literal "</script" would end the inline <script> element early.
    return text.replace("</script", "<\\/script")


def _default_q(robot: Robot) -> np.ndarray:
    """A pose for a bare robot [rad]: the endpoint in the middle of the workspace.

    The endpoint is put on the perpendicular bisector of the motors, in front of them,
    at the distance from each motor that is midway between the leg's shortest and
    longest reach; a tree robot is drawn at q = 0.
    """
    if not robot.is_closed:
        return np.zeros(robot.n_motors)
    left, right = robot.legs
    motor_left, motor_right = np.array(left.motor), np.array(right.motor)
    centre = (motor_left + motor_right) / 2.0
    axis = motor_right - motor_left
    half_gap = float(np.hypot(*axis)) / 2.0
    reach = min(sum(leg.reach) / 2.0 for leg in (left, right))
    ahead = (np.array([-axis[1], axis[0]]) / (2.0 * half_gap) if half_gap > 0.0
             else np.array([0.0, 1.0]))
    height = math.sqrt(max(reach**2 - half_gap**2, (0.5 * reach) ** 2))
    try:
        return robot.inverse_kinematics(centre + height * ahead)
    except WorkspaceError as exc:
        raise InvalidInputError(
            f"export_scene found no default pose for robot {robot.model.name!r} ({exc}); "
            "pass the motor angles q [rad] to draw") from exc


def _result_arrays(result: Any, robot: Robot) -> tuple[np.ndarray, ...]:
    """Checked (t, q_full, x, x_desired) of a simulation result.

    Times and configurations must be finite; endpoint rows may be NaN (a serial robot's
    result has no endpoint path): they are left out of the paths.
    """
    arrays = {}
    for name in _RESULT_FIELDS:
        try:
            arrays[name] = np.asarray(getattr(result, name), dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"result.{name} must be a numeric array") from exc
    n = len(arrays["t"]) if arrays["t"].ndim == 1 else -1
    shapes = {"t": (n,), "q_full": (n, robot.model.nq), "x": (n, 2), "x_desired": (n, 2)}
    if n < 1:
        raise InvalidInputError(
            f"result.t must be a non-empty vector of times [s], got shape {arrays['t'].shape}")
    for name, shape in shapes.items():
        if arrays[name].shape != shape:
            raise InvalidInputError(
                f"result.{name} must have shape {shape} for {n} samples of robot "
                f"{robot.model.name!r} (nq = {robot.model.nq}), got shape {arrays[name].shape}")
        finite = np.isfinite(arrays[name].reshape(n, -1)).all(axis=1)
        if name in ("t", "q_full") and not finite.all():
            raise InvalidInputError(
                f"result.{name} is not finite at sample {int(np.argmin(finite))} "
                f"(t = {arrays['t'][int(np.argmin(finite))]} s)")
    if np.any(np.diff(arrays["t"]) < 0.0):
        raise InvalidInputError("result.t must be non-decreasing times [s]")
    return tuple(arrays[name] for name in _RESULT_FIELDS)


@contextmanager
def _result_robot(result: Any, robot: Robot | None) -> Iterator[Robot]:
    """Context giving the robot to draw a result with.

    That is ``robot``, else ``result.robot``, else the robot stored in the result
    (``result.robot_record``: its files are written to a temporary folder for the
    duration), else, for a result saved before records existed, the robot loaded from
    ``result.robot_source``.
    """
    if robot is None:
        robot = getattr(result, "robot", None)
    record = getattr(result, "robot_record", "")
    source = getattr(result, "robot_source", "")
    if robot is None and isinstance(record, str) and record:
        from ..io.record import RobotRecord

        stored = RobotRecord.from_json(record)
        with tempfile.TemporaryDirectory(prefix="pinfivebar-robot-") as folder:
            yield stored.build(folder)
        return
    if robot is None and source:
        from ..io.loading import load_robot

        try:
            robot = load_robot(source)
        except RobotFileError as exc:
            raise InvalidInputError(
                f"export_scene cannot load the result's robot from robot_source {source!r} "
                f"({exc}); pass robot=...") from exc
    if not isinstance(robot, Robot):
        raise InvalidInputError(
            "export_scene needs the pinfivebar.Robot of a simulation result: pass robot=... "
            "(or a result with .robot, .robot_record or .robot_source), got "
            f"{type(robot).__name__}")
    yield robot


def _check_loop_closes(robot: Robot, result: Any, q_full: np.ndarray, t: np.ndarray,
                       idx: np.ndarray) -> None:
    """Refuse to draw a result on a robot whose loop its configurations do not close.

    The closure residual of ``q_full`` on ``robot`` at the drawn samples must not exceed
    the result's own (``result.closure_residual``) by more than
    :data:`MISMATCH_TOLERANCE` times the robot's longest link.
    """
    if not robot.is_closed:
        return
    own = np.asarray(getattr(result, "closure_residual", np.zeros(len(t))), dtype=float)
    own = own[idx] if own.shape == t.shape else np.zeros(len(idx))
    residual = np.array([robot.closure_residual(q_full[i]) for i in idx])
    scale = MISMATCH_TOLERANCE * robot.legs.length_scale
    excess = residual - np.where(np.isfinite(own), own, 0.0)
    worst = int(np.argmax(excess))
    if excess[worst] > scale:
        i = int(idx[worst])
        raise InvalidInputError(
            f"the result does not match robot {robot.model.name!r}"
            f"{f' ({robot.source})' if robot.source is not None else ''}: on it the loop is "
            f"open by {residual[worst]:.3g} m at t = {t[i]:.6g} s (sample {i}), beyond the "
            f"tolerance {scale:.3g} m; draw the result with the robot it was simulated on "
            "(robot=None uses the one stored in the result)")


def _frame_indices(t: np.ndarray, fps: float) -> tuple[np.ndarray, float]:
    """Samples to use as keyframes and the keyframe rate [1/s].

    Keyframes are the samples nearest to an even grid of ``fps`` per second (fewer for
    long motions, at most :data:`MAX_FRAMES`); the first and last samples are kept.
    """
    duration = float(t[-1] - t[0])
    if duration <= 0.0:
        return np.array([0]), fps
    rate = min(fps, (MAX_FRAMES - 1) / duration)
    grid = t[0] + np.arange(int(math.floor(duration * rate)) + 1) / rate
    idx = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
    nearest = np.where(grid - t[idx - 1] <= t[idx] - grid, idx - 1, idx)
    return np.unique(np.append(nearest, len(t) - 1)), rate


def _encode(command: Any) -> bytes:
    """Msgpack bytes of a MeshCat command, as MeshCat's ZMQ client sends them."""
    import umsgpack

    return umsgpack.packb(_plain(command.lower()))


def _plain(value: Any) -> Any:
    """Replace numpy scalars by Python numbers so msgpack can pack them."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#legend {{ position: absolute; left: 12px; top: 10px; font: 14px sans-serif;
          color: #222; background: rgba(255, 255, 255, 0.7); padding: 4px 8px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="legend">{legend}</div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = {commands};
for (var i = 0; i < commands.length; i++) {{
  var text = atob(commands[i]);
  var bytes = new Uint8Array(text.length);
  for (var j = 0; j < text.length; j++) {{ bytes[j] = text.charCodeAt(j); }}
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""


def _page(commands: list[Any], title: str, legend: str) -> str:
    encoded = [base64.b64encode(_encode(c)).decode("ascii") for c in commands]
    return _PAGE.format(title=html.escape(title), legend=legend, viewer_js=_viewer_js(),
                        commands=json.dumps(encoded))


def _legend(robot: Robot, paths: bool) -> str:
    text = f"<b>{html.escape(robot.model.name)}</b>"
    if paths:
        for name in ("desired", "actual"):
            text += (f' &nbsp;<span style="color:#{PATH_COLOURS[name]:06x}">&#9473;</span> '
                     f"{name} path")
    return text


def export_scene(robot_or_result: Any, path: str | os.PathLike, *, q: Any = None,
                 robot: Robot | None = None, fps: float | None = None) -> Path:
    """Write a static, self-contained MeshCat scene of a robot or a simulation to HTML.

    The links are the URDF's visuals (boxes, cylinders, spheres and STL, OBJ or COLLADA
    meshes) in their URDF colours, placed by Pinocchio (``updateGeometryPlacements``).
    For a simulation result the page also draws the desired (grey) and the actual
    (green) endpoint paths, as lines on flat bands, and plays the motion in a loop
    (pause and scrub it under "Animations" in the viewer's controls). The camera is set
    so that the robot and the paths fill the view, seen from the front and above. The
    file embeds the viewer script, so it needs neither a server nor a network
    connection; it takes well under a second to write.

    Args:
        robot_or_result: A :class:`~pinfivebar.Robot`, or a simulation result: an
            object with ``t`` (N,) [s], ``q_full`` (N, nq) tree configurations [rad],
            ``x`` (N, 2) actual and ``x_desired`` (N, 2) desired endpoint positions [m]
            (such as :class:`~pinfivebar.SimulationResult`).
        path: Destination HTML file; missing parent directories are created.
        q: Motor angles [rad], shape (n,), at which to draw a robot; None puts the
            endpoint in the middle of the workspace (q = 0 for a tree robot). Only for a
            robot.
        robot: The robot of a simulation result; None uses ``result.robot`` if present,
            else the robot stored in the result (``result.robot_record``: the text of
            its URDF and sidecar, so the result draws where its files do not exist),
            else loads the URDF named by ``result.robot_source`` (results saved before
            records existed). The result's configurations must close its loop.
        fps: Highest keyframe rate of the animation [1/s] (default 60); long motions
            get fewer, at most 600 keyframes. Only for a simulation result.

    Returns:
        The path of the written file.

    Raises:
        InvalidInputError: If ``robot_or_result`` is neither a robot nor a result, a
            result has no robot, its arrays have wrong shapes or non-finite times or
            configurations (non-finite endpoints are left out of the paths), ``q`` or
            ``fps`` is invalid or given for the wrong kind of scene, ``path`` is a
            directory, or the result's configurations leave the loop of ``robot`` open
            (it is not the robot that was simulated).
        OutputPathError: If ``path`` is a device, a FIFO or a socket, lies under a
            regular file, or is not a path.
        RobotFileError: If the robot's URDF (``robot.source``) is missing or unreadable,
            or the robot stored in the result does not load.
        ClosureError: If the loop cannot close at ``q``.
    """
    if isinstance(path, str | os.PathLike) and os.path.isdir(path):
        raise InvalidInputError(f"export_scene writes an HTML file, but {path} is a directory")
    dest, _ = check_destination(path)
    if isinstance(robot_or_result, Robot):
        if robot is not None and robot is not robot_or_result:
            raise InvalidInputError(
                "export_scene: robot= is the robot of a simulation result; it cannot be "
                "given with a robot to draw")
        if fps is not None:
            raise InvalidInputError(
                "export_scene: fps is the keyframe rate of a simulation result's "
                "animation; a robot is drawn still")
        bot = robot_or_result
        q_motor = _default_q(bot) if q is None else as_vector(q, bot.n_motors, "q")
        q_full = bot.full_configuration(q_motor)[None, :]
        commands = scene_commands(bot, q_full, None, DEFAULT_FPS, {})
        title = f"{bot.model.name} (pinfivebar)"
        legend = _legend(bot, paths=False)
    elif all(hasattr(robot_or_result, name) for name in _RESULT_FIELDS):
        if q is not None:
            raise InvalidInputError(
                "export_scene: q is the pose of a robot drawn still; a simulation result's "
                "poses come from result.q_full")
        rate = DEFAULT_FPS if fps is None else as_positive_float(fps, "fps [1/s]")
        with _result_robot(robot_or_result, robot) as bot:
            t, q_full, x, x_desired = _result_arrays(robot_or_result, bot)
            idx, rate = _frame_indices(t, rate)
            _check_loop_closes(bot, robot_or_result, q_full, t, idx)
            commands = scene_commands(bot, q_full[idx], t[idx] - t[0], rate,
                                      {"desired": x_desired, "actual": x})
            title = f"{bot.model.name} simulation (pinfivebar)"
            legend = _legend(bot, paths=True)
    else:
        raise InvalidInputError(
            "export_scene draws a pinfivebar.Robot or a simulation result (an object with "
            f"attributes {', '.join(_RESULT_FIELDS)}, such as pinfivebar.SimulationResult); "
            f"got {type(robot_or_result).__name__}")
    return atomic_write_text(dest, _page(commands, title, legend))
