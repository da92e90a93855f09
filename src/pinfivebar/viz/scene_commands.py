"""MeshCat commands that draw a robot's URDF visuals, its motion and endpoint paths.

:func:`scene_commands` builds the commands (``set_object``, ``set_transform``,
``set_property``, ``set_animation``) with MeshCat's own command classes, as MeshCat's
server would send them: the visuals placed by Pinocchio, an animation of the keyframes,
the endpoint paths as lines on flat bands, and a camera that fits it all in the view.
:mod:`pinfivebar.viz.scene` encodes them into a self-contained HTML page. MeshCat is
imported only when the commands are built.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..exceptions import RobotFileError

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["PATH_COLOURS", "scene_commands"]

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


def scene_commands(robot: Robot, q_full: np.ndarray, frame_times: np.ndarray | None,
                   rate: float, paths: dict[str, np.ndarray]) -> list[Any]:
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
