"""Static MeshCat scenes: one self-contained HTML file of a robot or of simulations.

:func:`export_scene` draws the robot's URDF visuals at poses computed by Pinocchio and,
for simulation results, each run's robot (the first in full colour, the others faint),
the desired and actual endpoint paths, joint and endpoint markers, and the motion as an
animation that plays in the page, with a legend naming each run. The file holds
MeshCat's viewer (three.js) and the scene, so it opens offline in any browser with
WebGL; nothing else is needed.

The scene is written without MeshCat's server: each command (``set_object``,
``set_transform``, ``set_property``, ``set_animation``) is built with MeshCat's own
command classes (:mod:`pinfivebar.viz.scene_commands`) and encoded with msgpack exactly
as the server would send it (:mod:`pinfivebar.viz.scene_page`), then embedded in base64
and fed to the viewer's ``handle_command_bytearray`` when the page loads, in order.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text, check_destination
from .._validation import as_positive_float, as_vector
from ..exceptions import InvalidInputError, RobotFileError, WorkspaceError
from ..robot import Robot
from .scene_commands import DESIRED_COLOUR, GHOST_OPACITY, RUN_COLOURS, SceneRun, scene_commands
from .scene_page import LegendEntry, legend_html, page

__all__ = ["export_scene"]

#: Default upper bound on the animation's keyframe rate [1/s].
DEFAULT_FPS = 60.0
#: Most keyframes in an animation; longer motions get a lower keyframe rate.
MAX_FRAMES = 600
#: Largest closure residual, as a fraction of the robot's longest link, by which a
#: result's configurations may open the loop of the robot they are drawn on (beyond the
#: result's own residual).
MISMATCH_TOLERANCE = 1e-6
#: Legend lines of the joint and endpoint markers.
_MARKER_ENTRIES = (LegendEntry(0x303030, "joints", swatch="&#9673;"),
                   LegendEntry(RUN_COLOURS[0], "endpoint", swatch="&#9679;"))
#: Attributes a simulation result must have to be drawn.
_RESULT_FIELDS = ("t", "q_full", "x", "x_desired")


def _default_q(robot: Robot) -> np.ndarray:
    """A pose for a bare robot [rad]: the endpoint in the middle of the workspace.

    The endpoint is put on the perpendicular bisector of the motors, in front of them,
    at the distance from each motor that is midway between the leg's shortest and
    longest reach; a tree robot is drawn at q = 0.
    """
    if not robot.is_closed:
        return np.zeros(robot.n_motors)
    if robot.legs is None:  # a general loop: its current assembly (at load: the URDF's)
        return robot.state.motor_angles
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
    scale = MISMATCH_TOLERANCE * robot.length_scale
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


def _frame_indices(t: np.ndarray, rate: float, duration: float) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """Samples to use as keyframes, and their times from the start [s].

    Keyframes are the samples nearest to an even grid of ``rate`` per second over
    ``duration``; the first and last samples are kept. A run shorter than ``duration``
    holds its last pose until then (a last keyframe at ``duration``), so that the clips of
    all runs last as long and loop together.
    """
    rel = t - t[0]
    if len(t) == 1 or rel[-1] <= 0.0:
        idx = np.array([len(t) - 1])
    else:
        grid = np.arange(int(math.floor(min(duration, rel[-1]) * rate)) + 1) / rate
        after = np.clip(np.searchsorted(rel, grid), 1, len(t) - 1)
        nearest = np.where(grid - rel[after - 1] <= rel[after] - grid, after - 1, after)
        idx = np.unique(np.concatenate([[0], nearest, [len(t) - 1]]))
    times = rel[idx]
    if duration > times[-1]:
        idx, times = np.append(idx, idx[-1]), np.append(times, duration)
    return idx, times


def _max_error_text(x: np.ndarray, x_desired: np.ndarray) -> str:
    """The largest |x - x_desired| of a run, in mm or um ("" if undefined)."""
    error = np.linalg.norm(x - x_desired, axis=1)
    if not np.isfinite(error).any():
        return ""
    worst = float(np.nanmax(error))
    return (f", max error {worst * 1e3:.3g} mm" if worst >= 1e-3
            else f", max error {worst * 1e6:.3g} \u00b5m")


def _check_results(results: Any, labels: Any) -> tuple[list[Any], list[str]]:
    """The results as a list and their labels (default: each one's controller name)."""
    if isinstance(results, str | bytes) or not isinstance(results, Sequence) or not results:
        raise InvalidInputError(
            "export_scene: results must be a non-empty sequence of simulation results, "
            f"got {type(results).__name__}")
    results = list(results)
    for i, result in enumerate(results):
        if not all(hasattr(result, name) for name in _RESULT_FIELDS):
            raise InvalidInputError(
                f"export_scene: results[{i}] is not a simulation result (an object with "
                f"attributes {', '.join(_RESULT_FIELDS)}), got {type(result).__name__}")
    if labels is None:
        labels = [str(getattr(r, "controller", "") or ("actual" if len(results) == 1
                                                       else f"run {i + 1}"))
                  for i, r in enumerate(results)]
    elif isinstance(labels, str) or not isinstance(labels, Sequence) \
            or len(labels) != len(results) or not all(isinstance(x, str) for x in labels):
        raise InvalidInputError(
            f"export_scene: labels must be {len(results)} strings, one per result, got "
            f"{labels!r}")
    return results, list(labels)


def export_scene(robot_or_result: Any, path: str | os.PathLike, *, q: Any = None,
                 robot: Robot | None = None, fps: float | None = None,
                 results: Sequence[Any] | None = None,
                 labels: Sequence[str] | None = None) -> Path:
    """Write a static, self-contained MeshCat scene of a robot or of simulations to HTML.

    The links are the URDF's visuals (boxes, cylinders, spheres and STL, OBJ or COLLADA
    meshes) in their URDF colours, placed by Pinocchio (``updateGeometryPlacements``),
    with a marker on every joint (a white disc with a dark rim) and on the endpoint.
    For simulation results the page plays the motion in a loop (pause and scrub it under
    "Animations" in the viewer's controls): the first result's robot in full colour,
    each later one's as a faint robot moving with it, and every robot's endpoint marker
    and endpoint path in a colour of its own over the desired path (grey, the first
    result's), as lines on flat bands. A legend over the view names the robot and each
    result (its label, its largest endpoint error) with its colour. At any window size
    the camera frames the robots and paths in the part of the view under the legend,
    seen from the front and above (until you move it). The file embeds the viewer
    script, so it needs neither a server nor a network connection; it takes well under
    a second to write.

    Call it as ``export_scene(robot, path)`` (a still robot), ``export_scene(result,
    path)`` (one run) or ``export_scene(robot, path, results=[...], labels=[...])``
    (several runs on ``robot``, the first one animated in full colour).

    Args:
        robot_or_result: A :class:`~pinfivebar.Robot`, or a simulation result: an
            object with ``t`` (N,) [s], ``q_full`` (N, nq) tree configurations [rad],
            ``x`` (N, 2) actual and ``x_desired`` (N, 2) desired endpoint positions [m]
            (such as :class:`~pinfivebar.SimulationResult`).
        path: Destination HTML file; missing parent directories are created.
        q: Motor angles [rad], shape (n,), at which to draw a robot; None puts the
            endpoint in the middle of the workspace (q = 0 for a tree robot). Only for a
            robot drawn still.
        robot: The robot of a simulation result; None uses ``result.robot`` if present,
            else the robot stored in the result (``result.robot_record``: the text of
            its URDF and sidecar, so the result draws where its files do not exist),
            else loads the URDF named by ``result.robot_source`` (results saved before
            records existed). The result's configurations must close its loop. Only
            with a result as ``robot_or_result``.
        fps: Highest keyframe rate of the animation [1/s] (default 60); long motions
            get fewer, at most 600 keyframes. Only for simulation results.
        results: Simulation results to draw on the robot ``robot_or_result``, in order
            of importance; each one's configurations must close its loop.
        labels: Names of the results in the legend, one per result; default each
            result's ``controller`` (``"actual"`` for one result without it).

    Returns:
        The path of the written file.

    Raises:
        InvalidInputError: If ``robot_or_result`` is neither a robot nor a result, a
            result has no robot, its arrays have wrong shapes or non-finite times or
            configurations (non-finite endpoints are left out of the paths), ``q``,
            ``fps``, ``results`` or ``labels`` are invalid or given for the wrong kind of
            scene, ``path`` is a directory, or a result's configurations leave the loop
            of its robot open (it is not the robot that was simulated).
        OutputPathError: If ``path`` is a device, a FIFO or a socket, lies under a
            regular file, or is not a path.
        RobotFileError: If the robot's URDF (``robot.source``) is missing or unreadable,
            or the robot stored in the result does not load.
        ClosureError: If the loop cannot close at ``q``.
    """
    if isinstance(path, str | os.PathLike) and os.path.isdir(path):
        raise InvalidInputError(f"export_scene writes an HTML file, but {path} is a directory")
    dest, _ = check_destination(path)
    is_robot = isinstance(robot_or_result, Robot)
    if results is not None and not is_robot:
        raise InvalidInputError(
            "export_scene: results= are drawn on the robot given first, "
            f"export_scene(robot, path, results=[...]); got a {type(robot_or_result).__name__}"
            " first")
    if labels is not None and results is None and is_robot:
        raise InvalidInputError("export_scene: labels name the results; give results=[...]")
    if is_robot and robot is not None and robot is not robot_or_result:
        raise InvalidInputError(
            "export_scene: robot= is the robot of a simulation result; it cannot be "
            "given with a robot to draw")
    if is_robot and results is None:
        if fps is not None:
            raise InvalidInputError(
                "export_scene: fps is the keyframe rate of a simulation result's "
                "animation; a robot is drawn still")
        bot = robot_or_result
        q_motor = _default_q(bot) if q is None else as_vector(q, bot.n_motors, "q")
        still = SceneRun(bot.full_configuration(q_motor)[None, :], None, None, RUN_COLOURS[0])
        commands, frame = scene_commands(bot, [still], DEFAULT_FPS)
        entries = list(_MARKER_ENTRIES[:2 if bot.is_closed else 1])  # a tree has no endpoint
        return atomic_write_text(dest, page(commands, f"{bot.model.name} (pinfivebar)",
                                            legend_html(bot.model.name, entries), frame))
    if not is_robot and not all(hasattr(robot_or_result, name) for name in _RESULT_FIELDS):
        raise InvalidInputError(
            "export_scene draws a pinfivebar.Robot or a simulation result (an object with "
            f"attributes {', '.join(_RESULT_FIELDS)}, such as pinfivebar.SimulationResult); "
            f"got {type(robot_or_result).__name__}")
    if q is not None:
        raise InvalidInputError(
            "export_scene: q is the pose of a robot drawn still; a simulation result's "
            "poses come from result.q_full")
    rate = DEFAULT_FPS if fps is None else as_positive_float(fps, "fps [1/s]")
    runs, names = _check_results([robot_or_result] if results is None else results, labels)
    with ExitStack() as stack:
        bot = (robot_or_result if is_robot
               else stack.enter_context(_result_robot(robot_or_result, robot)))
        arrays = [_result_arrays(result, bot) for result in runs]
        duration = max(float(t[-1] - t[0]) for t, *_ in arrays)
        if duration > 0.0:
            rate = min(rate, (MAX_FRAMES - 1) / duration)
        scene_runs, entries = [], []
        for i, (result, (t, q_full, x, x_desired)) in enumerate(zip(runs, arrays, strict=True)):
            idx, times = _frame_indices(t, rate, duration)
            _check_loop_closes(bot, result, q_full, t, np.unique(idx))
            colour = RUN_COLOURS[i % len(RUN_COLOURS)]
            scene_runs.append(SceneRun(q_full[idx], times, x, colour,
                                       1.0 if i == 0 else GHOST_OPACITY))
            look = "robot" if i == 0 else "faint robot"
            entries.append(LegendEntry(colour, f"{names[i]}: {look} and endpoint path"
                                       f"{_max_error_text(x, x_desired)}", faint=i > 0))
        desired = arrays[0][3]
        commands, frame = scene_commands(bot, scene_runs, rate, desired)
        if np.isfinite(desired).all(axis=1).sum() >= 2:
            entries.append(LegendEntry(DESIRED_COLOUR, "desired endpoint path"))
        entries.append(_MARKER_ENTRIES[0])
        if bot.is_closed:
            entries.append(_MARKER_ENTRIES[1]._replace(text="endpoint, in its run's colour"))
        title = f"{bot.model.name} simulation (pinfivebar)"
        legend = legend_html(bot.model.name, entries)
    return atomic_write_text(dest, page(commands, title, legend, frame))
