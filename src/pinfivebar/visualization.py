"""Static MeshCat scenes: one self-contained HTML file of a robot or of a simulation.

:func:`export_scene` draws the robot's URDF visuals at poses computed by Pinocchio and,
for a simulation result, the desired and actual endpoint paths and the motion as an
animation that plays in the page. The file holds MeshCat's viewer (three.js) and the
scene, so it opens offline in any browser with WebGL; nothing else is needed.

The scene is written without MeshCat's server: each command (``set_object``,
``set_transform``, ``set_property``, ``set_animation``) is built with MeshCat's own
command classes and encoded with msgpack exactly as the server would send it, then
embedded in base64 and fed to the viewer's ``handle_command_bytearray`` when the page
loads, in order.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ._io import atomic_write_text
from ._validation import as_positive_float, as_vector
from .exceptions import InvalidInputError, PinFiveBarError, RobotFileError, WorkspaceError
from .robot import Robot

__all__ = ["export_scene"]

#: Default upper bound on the animation's keyframe rate [1/s].
DEFAULT_FPS = 60.0
#: Most keyframes in an animation; longer motions get a lower keyframe rate.
MAX_FRAMES = 600
#: Most points per endpoint path; longer paths are thinned evenly.
MAX_PATH_POINTS = 20000
#: Times the animation loops before it stops (about 11 days for a 1 s motion).
_REPETITIONS = 1_000_000

#: Camera: vertical field of view [deg], elevation above the plane of motion [deg],
#: azimuth from the -y axis towards +x [deg], margin around the scene (fraction) and the
#: aspect ratio (width / height) assumed when fitting the scene in the view.
_CAMERA_FOV_DEG = 40.0
_CAMERA_ELEVATION_DEG = 60.0
_CAMERA_AZIMUTH_DEG = 0.0
_CAMERA_MARGIN = 0.08
_CAMERA_ASPECT = 4.0 / 3.0

#: RGB colours of the endpoint paths.
PATH_COLOURS = {"desired": 0x8C8C8C, "actual": 0x2CA02C}
#: Widths of the bands under the path lines, as fractions of the scene's extent in the
#: plane (WebGL draws lines one pixel wide). The desired band is wider, so that it still
#: shows around the actual path where the two coincide.
_BAND_WIDTHS = {"desired": 0.011, "actual": 0.004}
#: Height step of the paths above the highest visual [m], so that they are drawn on top.
_PATH_LIFT = 2e-4
#: Background gradient (top, bottom), RGB in [0, 1].
_BACKGROUND = ((1.0, 1.0, 1.0), (0.86, 0.87, 0.89))

_RESULT_FIELDS = ("t", "q_full", "x", "x_desired")


@dataclass(frozen=True)
class _Visual:
    """One URDF visual as a MeshCat object.

    Attributes:
        path: Scene path, e.g. ``/meshcat/fivebar/proximal_left_0``.
        index: Index of the geometry object in the Pinocchio geometry model.
        shape: MeshCat geometry.
        rgba: Colour and opacity from the URDF, each in [0, 1].
        offset: Transform from the Pinocchio geometry frame to the MeshCat object's
            frame (three.js cylinders run along y, Pinocchio's along z), shape (4, 4).
        scale: Scale of a mesh file, shape (3,) (ones for a primitive).
        bounds: Lower and upper corners of the shape's bounding box in the Pinocchio
            geometry frame [m], shape (2, 3).
        moves: True if the visual is not attached to the universe (it is animated).
    """

    path: str
    index: int
    shape: Any
    rgba: tuple[float, float, float, float]
    offset: np.ndarray
    scale: np.ndarray
    bounds: np.ndarray
    moves: bool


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


def _visual_model(robot: Robot) -> pin.GeometryModel:
    """Visual geometry of ``robot`` read from its URDF by Pinocchio."""
    if robot.source is None:
        raise RobotFileError(
            f"export_scene draws the visuals of the robot's URDF, but robot {robot.model.name!r} "
            "has no source file (robot.source is None); load it with pinfivebar.load_robot("
            "path) or build it with Robot(..., source=urdf_path)")
    source = Path(robot.source)
    if not source.is_file():
        raise RobotFileError(f"URDF file not found: {source} (robot.source of "
                             f"{robot.model.name!r})")
    try:
        # Relative mesh paths resolve against the URDF's folder.
        return pin.buildGeomFromUrdf(robot.model, str(source), pin.GeometryType.VISUAL,
                                     package_dirs=[str(source.parent.resolve())])
    except (RuntimeError, ValueError) as exc:
        raise RobotFileError(
            f"Pinocchio cannot read the visuals of {source} for robot "
            f"{robot.model.name!r}: {exc}") from exc


def _import_meshcat() -> None:
    """Import meshcat quietly: its package imports its ZMQ server, which warns on pyzmq."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat  # noqa: F401


def _scene_visuals(robot: Robot, geom_model: pin.GeometryModel) -> list[_Visual]:
    """MeshCat objects for the visuals of a geometry model.

    Boxes, cylinders, spheres and STL, OBJ or COLLADA mesh files are drawn; other
    shapes are skipped with a warning.
    """
    import coal
    import meshcat.geometry as mg

    loaders = {".stl": mg.StlMeshGeometry.from_file, ".obj": mg.ObjMeshGeometry.from_file,
               ".dae": mg.DaeMeshGeometry.from_file}
    root = f"/meshcat/{_path_name(robot.model.name)}"
    visuals = []
    skipped = []
    for index, obj in enumerate(geom_model.geometryObjects):
        shape = obj.geometry
        offset = np.eye(4)
        scale = np.ones(3)
        if isinstance(shape, coal.Box):
            half = np.asarray(shape.halfSide, dtype=float)
            mc_shape = mg.Box((2.0 * half).tolist())
        elif isinstance(shape, coal.Cylinder):
            half = np.array([shape.radius, shape.radius, shape.halfLength], dtype=float)
            mc_shape = mg.Cylinder(2.0 * float(shape.halfLength), float(shape.radius))
            offset[:3, :3] = pin.utils.rotate("x", math.pi / 2.0)  # three.js y -> z
        elif isinstance(shape, coal.Sphere):
            half = np.full(3, float(shape.radius))
            mc_shape = mg.Sphere(float(shape.radius))
        elif (Path(obj.meshPath).suffix.lower() in loaders and Path(obj.meshPath).is_file()
              and isinstance(shape, coal.BVHModelBase)):
            mc_shape = loaders[Path(obj.meshPath).suffix.lower()](obj.meshPath)
            scale = np.asarray(obj.meshScale, dtype=float)
            shape.computeLocalAABB()  # Pinocchio's vertices are already scaled.
            half = None
            bounds = np.array([shape.aabb_local.min_, shape.aabb_local.max_])
        else:
            kind = Path(obj.meshPath).name if Path(obj.meshPath).suffix else type(shape).__name__
            skipped.append(f"{obj.name} ({kind})")
            continue
        if half is not None:
            bounds = np.array([-half, half])
        rgba = tuple(float(c) for c in obj.meshColor)
        visuals.append(_Visual(f"{root}/{_path_name(obj.name)}", index, mc_shape, rgba,
                               offset, scale, bounds, obj.parentJoint != 0))
    if skipped:
        warnings.warn(
            "export_scene draws boxes, cylinders, spheres and STL, OBJ or COLLADA mesh "
            f"files; skipped {skipped}", stacklevel=4)
    return visuals


def _path_name(name: str) -> str:
    """A scene-path element: MeshCat splits paths at '/'."""
    return name.replace("/", "_") or "_"


def _placements(robot: Robot, geom_model: pin.GeometryModel, visuals: list[_Visual],
                q_full: np.ndarray) -> np.ndarray:
    """World poses of the visuals' geometry frames, shape (frames, visuals, 4, 4).

    Args:
        robot: The robot.
        geom_model: Its visual geometry model.
        visuals: The drawn visuals.
        q_full: Tree configurations [rad], shape (frames, nq).
    """
    model, data = robot.model, robot.model.createData()
    geom_data = geom_model.createData()
    out = np.empty((len(q_full), len(visuals), 4, 4))
    for k, q in enumerate(q_full):
        pin.updateGeometryPlacements(model, data, geom_model, geom_data, q)
        for j, visual in enumerate(visuals):
            out[k, j] = geom_data.oMg[visual.index].homogeneous
    return out


def _corners(visuals: list[_Visual], poses: np.ndarray) -> np.ndarray:
    """World positions of the visuals' bounding-box corners [m], shape (m, 3).

    Args:
        visuals: The drawn visuals.
        poses: Their geometry frames, shape (frames, visuals, 4, 4).
    """
    points = [np.zeros((0, 3))]
    for j, visual in enumerate(visuals):
        (x0, y0, z0), (x1, y1, z1) = visual.bounds
        local = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
        rot, trans = poses[:, j, :3, :3], poses[:, j, :3, 3]
        points.append((local @ rot.transpose(0, 2, 1) + trans[:, None, :]).reshape(-1, 3))
    return np.concatenate(points)


def _default_q(robot: Robot) -> np.ndarray:
    """A pose for a bare robot [rad]: the endpoint in the middle of the workspace.

    The endpoint is put on the perpendicular bisector of the motors, in front of them,
    at the distance from each motor that is midway between the leg's shortest and
    longest reach; a tree robot is drawn at q = 0.
    """
    if not robot.is_closed:
        return np.zeros(robot.n_motors)
    left, right = robot._legs  # noqa: SLF001 - planar leg parameters read by the Robot
    centre = (left.motor + right.motor) / 2.0
    half_gap = float(np.hypot(*(right.motor - left.motor))) / 2.0
    reach = min((abs(leg.proximal - leg.distal) + leg.proximal + leg.distal) / 2.0
                for leg in (left, right))
    axis = right.motor - left.motor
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


def _result_robot(result: Any, robot: Robot | None) -> Robot:
    """The robot to draw a result with.

    That is ``robot``, else ``result.robot``, else the robot loaded from
    ``result.robot_source``: only its URDF and tree matter for drawing, not its modes.
    """
    if robot is None:
        robot = getattr(result, "robot", None)
    source = getattr(result, "robot_source", "")
    if robot is None and source:
        from .loading import load_robot

        try:
            robot = load_robot(source)
        except RobotFileError as exc:
            raise InvalidInputError(
                f"export_scene cannot load the result's robot from robot_source {source!r} "
                f"({exc}); pass robot=...") from exc
    if not isinstance(robot, Robot):
        raise InvalidInputError(
            "export_scene needs the pinfivebar.Robot of a simulation result: pass robot=... "
            f"(or a result with .robot or .robot_source), got {type(robot).__name__}")
    return robot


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


def _thin(points: np.ndarray) -> np.ndarray:
    """At most :data:`MAX_PATH_POINTS` evenly spaced rows, first and last kept."""
    if len(points) <= MAX_PATH_POINTS:
        return points
    keep = np.unique(np.linspace(0, len(points) - 1, MAX_PATH_POINTS).round().astype(int))
    return points[keep]


def _camera(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orbit target [m] and camera offset from it [m] so that ``points`` fill the view.

    The camera looks down on the plane of motion from the front (-y) side at
    ``_CAMERA_ELEVATION_DEG``. For each point at offset p from the target, with the
    camera at distance d along the unit vector w, the point is in view if its lateral
    coordinates u (right) and v (up) satisfy ``|v| <= (d - p.w) tan(fov/2)`` and
    ``|u| <= (d - p.w) tan(fov/2) aspect``; d is the smallest distance for which all are.
    With no points (nothing drawn), the camera is 1 m away from the origin.
    """
    if len(points) == 0:
        points = np.zeros((1, 3))
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = (lo + hi) / 2.0
    elevation = math.radians(_CAMERA_ELEVATION_DEG)
    azimuth = math.radians(_CAMERA_AZIMUTH_DEG)
    w = np.array([math.sin(azimuth) * math.cos(elevation),
                  -math.cos(azimuth) * math.cos(elevation), math.sin(elevation)])
    right = np.cross(-w, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -w)
    rel = points - target
    tan_half = math.tan(math.radians(_CAMERA_FOV_DEG) / 2.0) / (1.0 + _CAMERA_MARGIN)
    needed = rel @ w + np.maximum(np.abs(rel @ up) / tan_half,
                                  np.abs(rel @ right) / (tan_half * _CAMERA_ASPECT))
    distance = max(float(needed.max()), 1.0 if np.ptp(points) == 0.0 else 1e-3)
    return target, distance * w


def _rgb_int(rgba: tuple[float, ...]) -> int:
    """0xRRGGBB from RGB(A) components in [0, 1]."""
    r, g, b = (int(round(255.0 * min(1.0, max(0.0, c)))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _line(points: np.ndarray, colour: int) -> Any:
    """A MeshCat line through ``points`` [m], shape (m, 3)."""
    import meshcat.geometry as mg

    geometry = mg.PointsGeometry(np.ascontiguousarray(points.T, dtype=np.float32))
    return mg.Line(geometry, mg.LineBasicMaterial(color=colour))


def _band(points: np.ndarray, width: float, colour: int) -> Any | None:
    """A flat strip ``width`` [m] wide along ``points`` [m], shape (m, 3), or None.

    None if the path has fewer than two distinct points.
    """
    import meshcat.geometry as mg

    step = np.linalg.norm(np.diff(points[:, :2], axis=0), axis=1)
    points = points[np.concatenate([[True], step > 1e-9 * max(1.0, float(step.sum()))])]
    if len(points) < 2:
        return None
    tangent = np.gradient(points[:, :2], axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = np.column_stack([-tangent[:, 1], tangent[:, 0], np.zeros(len(points))])
    vertices = np.empty((2 * len(points), 3))
    vertices[0::2] = points + 0.5 * width * side
    vertices[1::2] = points - 0.5 * width * side
    i = 2 * np.arange(len(points) - 1)
    faces = np.concatenate([np.column_stack([i, i + 1, i + 2]),
                            np.column_stack([i + 1, i + 3, i + 2])])
    return mg.Mesh(mg.TriangularMeshGeometry(vertices, faces),
                   mg.MeshBasicMaterial(color=colour))


def _commands(robot: Robot, q_full: np.ndarray, frame_times: np.ndarray | None, rate: float,
              paths: dict[str, np.ndarray]) -> list[Any]:
    """MeshCat commands drawing the robot at ``q_full[0]``, its animation and the paths.

    Args:
        robot: The robot.
        q_full: Tree configurations of the keyframes [rad], shape (frames, nq).
        frame_times: Keyframe times from the start [s], shape (frames,), or None for a
            still scene.
        rate: Keyframe rate [1/s] (MeshCat clip times are in frames of 1 / rate).
        paths: Endpoint paths (x, y) [m] to draw as lines, by name in PATH_COLOURS;
            non-finite rows are left out, and a path of fewer than 2 points is not drawn.
    """
    _import_meshcat()
    import meshcat.animation as ma
    import meshcat.geometry as mg
    from meshcat.commands import SetAnimation, SetObject, SetProperty, SetTransform
    from meshcat.path import Path as ScenePath

    def scene_path(text: str) -> ScenePath:
        return ScenePath(tuple(p for p in text.split("/") if p))

    geom_model = _visual_model(robot)
    visuals = _scene_visuals(robot, geom_model)
    poses = _placements(robot, geom_model, visuals, q_full)
    corners = _corners(visuals, poses)
    top = float(corners[:, 2].max()) if len(corners) else 0.0

    # Poses of the MeshCat objects; a mesh's scale is set once, under the animation.
    if visuals:
        poses = poses @ np.stack([visual.offset for visual in visuals])[None]
    commands: list[Any] = []
    for j, visual in enumerate(visuals):
        material = mg.MeshLambertMaterial(color=_rgb_int(visual.rgba), opacity=visual.rgba[3])
        commands.append(SetObject(visual.shape, material, scene_path(visual.path)))
        scaled = poses[0, j] @ np.diag([*visual.scale, 1.0])
        commands.append(SetTransform(scaled, scene_path(visual.path)))
    paths = {name: _thin(xy[np.isfinite(xy).all(axis=1)]) for name, xy in paths.items()}
    paths = {name: xy for name, xy in paths.items() if len(xy) >= 2}
    lines = [np.column_stack([xy, np.zeros(len(xy))]) for xy in paths.values()]
    everything = np.concatenate([corners, *lines]) if lines else corners
    extent = float(np.ptp(everything[:, :2], axis=0).max()) if len(everything) else 0.0
    for level, (name, xyz) in enumerate(zip(paths, lines, strict=True)):
        xyz[:, 2] = top + (2 * level + 1) * _PATH_LIFT
        band = _band(xyz - [0.0, 0.0, 0.5 * _PATH_LIFT], _BAND_WIDTHS[name] * extent,
                     PATH_COLOURS[name])
        if band is not None:
            commands.append(SetObject(band, path=scene_path(f"/meshcat/paths/{name}/band")))
        commands.append(SetObject(_line(xyz, PATH_COLOURS[name]),
                                  path=scene_path(f"/meshcat/paths/{name}/line")))
    if frame_times is not None and len(frame_times) > 1:
        animation = ma.Animation(default_framerate=rate)
        for j, visual in enumerate(visuals):
            if not visual.moves:
                continue
            for k, time in enumerate(frame_times):
                frame = ma.AnimationFrameVisualizer(animation, scene_path(visual.path),
                                                    float(time * rate))
                frame.set_transform(poses[k, j])
        commands.append(SetAnimation(animation, play=True, repetitions=_REPETITIONS))

    # The viewer's orbit controls look at the world origin whatever the transform of
    # /Cameras/default, so the scene is moved to put its centre there instead.
    target, offset = _camera(everything)
    centring = np.eye(4)
    centring[:3, 3] = -target
    camera = ScenePath(("Cameras", "default", "rotated", "<object>"))
    commands += [
        SetProperty("visible", False, scene_path("/Grid")),
        SetProperty("visible", False, scene_path("/Axes")),
        SetProperty("top_color", list(_BACKGROUND[0]), scene_path("/Background")),
        SetProperty("bottom_color", list(_BACKGROUND[1]), scene_path("/Background")),
        SetTransform(centring, scene_path("/meshcat")),
        # The camera's frame is y-up: world (x, y, z) is (x, -z, y) there.
        SetProperty("position", [float(offset[0]), float(offset[2]), float(-offset[1])], camera),
        SetProperty("fov", _CAMERA_FOV_DEG, camera),
    ]
    return commands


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
            else loads the URDF named by ``result.robot_source``.
        fps: Highest keyframe rate of the animation [1/s] (default 60); long motions
            get fewer, at most 600 keyframes. Only for a simulation result.

    Returns:
        The path of the written file.

    Raises:
        InvalidInputError: If ``robot_or_result`` is neither a robot nor a result, a
            result has no robot, its arrays have wrong shapes or non-finite times or
            configurations (non-finite endpoints are left out of the paths), ``q`` or
            ``fps`` is invalid or given for the wrong kind of scene, or ``path`` is a
            directory.
        RobotFileError: If the robot's URDF (``robot.source``) is missing or unreadable.
        ClosureError: If the loop cannot close at ``q``.
    """
    dest = Path(path)
    if dest.is_dir():
        raise InvalidInputError(f"export_scene writes an HTML file, but {dest} is a directory")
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
        commands = _commands(bot, q_full, None, DEFAULT_FPS, {})
        title = f"{bot.model.name} (pinfivebar)"
        legend = _legend(bot, paths=False)
    elif all(hasattr(robot_or_result, name) for name in _RESULT_FIELDS):
        bot = _result_robot(robot_or_result, robot)
        if q is not None:
            raise InvalidInputError(
                "export_scene: q is the pose of a robot drawn still; a simulation result's "
                "poses come from result.q_full")
        rate = DEFAULT_FPS if fps is None else as_positive_float(fps, "fps [1/s]")
        t, q_full, x, x_desired = _result_arrays(robot_or_result, bot)
        idx, rate = _frame_indices(t, rate)
        commands = _commands(bot, q_full[idx], t[idx] - t[0], rate,
                             {"desired": x_desired, "actual": x})
        title = f"{bot.model.name} simulation (pinfivebar)"
        legend = _legend(bot, paths=True)
    else:
        raise InvalidInputError(
            "export_scene draws a pinfivebar.Robot or a simulation result (an object with "
            f"attributes {', '.join(_RESULT_FIELDS)}, such as pinfivebar.SimulationResult); "
            f"got {type(robot_or_result).__name__}")
    return atomic_write_text(dest, _page(commands, title, legend))
