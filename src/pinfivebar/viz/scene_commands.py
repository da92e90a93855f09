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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import RobotFileError
from .scene_camera import FOV_DEG, Framing, camera_distance, framing

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["DESIRED_COLOUR", "GHOST_OPACITY", "RUN_COLOURS", "SceneRun", "scene_commands"]

#: Most points per endpoint path; longer paths are thinned evenly.
MAX_PATH_POINTS = 20000
#: Times the animation loops before it stops (about 11 days for a 1 s motion).
_REPETITIONS = 1_000_000

#: RGB colour of the desired endpoint path, and of each run's path and endpoint marker
#: in turn (hues away from the links' blues and oranges).
DESIRED_COLOUR = 0x8C8C8C
RUN_COLOURS = (0x2CA02C, 0x9467BD, 0xE377C2, 0xBCBD22)
#: Opacity of the robots of the second and later runs (the first is drawn opaque).
GHOST_OPACITY = 0.35
#: Widths of the bands under the path lines, as fractions of the scene's extent in the
#: plane (WebGL draws lines one pixel wide): the desired path's, then each run's. Each is
#: narrower than the one drawn before it, so that paths that coincide all show.
_BAND_WIDTHS = (0.012, 0.007, 0.004, 0.0025, 0.0015)
#: Height step of the paths and markers above the highest visual [m], so that they are
#: drawn on top.
_PATH_LIFT = 2e-4
#: Colours of the markers: their rim, and the centre of a joint marker.
_MARKER_RIM, _JOINT_CENTRE = 0x303030, 0xFFFFFF
#: Marker radii as fractions of the links' width: joints, endpoint; centre / rim.
_JOINT_RADIUS, _ENDPOINT_RADIUS, _CENTRE = 0.55, 0.75, 0.6
#: Background gradient (top, bottom), RGB in [0, 1].
_BACKGROUND = ((1.0, 1.0, 1.0), (0.86, 0.87, 0.89))


@dataclass(frozen=True)
class SceneRun:
    """One robot of a scene: its keyframes, its endpoint path and how it is drawn.

    Attributes:
        q_full: Tree configurations of the keyframes [rad], shape (frames, nq).
        times: Keyframe times from the start [s], shape (frames,); None for a still pose.
        path: Endpoint path (x, y) [m], shape (N, 2), or None; non-finite rows are left
            out, and a path of fewer than 2 points is not drawn.
        colour: Colour of its path and endpoint marker (0xRRGGBB).
        opacity: Opacity of its links and markers (1 for the main robot).
    """

    q_full: np.ndarray
    times: np.ndarray | None
    path: np.ndarray | None
    colour: int
    opacity: float = 1.0


@dataclass(frozen=True)
class _Visual:
    """One URDF visual as a MeshCat object.

    Attributes:
        name: Scene path element under the robot's root, e.g. ``proximal_left_0``.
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

    name: str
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
        # Relative mesh paths resolve against the URDF's folder, package:// URIs against
        # it and its ancestors (a CAD export's package is the folder holding the URDF, or
        # one above it) and ROS_PACKAGE_PATH.
        folder = source.parent.resolve()
        return pin.buildGeomFromUrdf(robot.model, str(source), pin.GeometryType.VISUAL,
                                     package_dirs=[str(folder)]
                                     + [str(p) for p in folder.parents][:3])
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
    import coal  # type: ignore[import-untyped]
    import meshcat.geometry as mg

    loaders = {".stl": mg.StlMeshGeometry.from_file, ".obj": mg.ObjMeshGeometry.from_file,
               ".dae": mg.DaeMeshGeometry.from_file}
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
        c = [float(v) for v in obj.meshColor]
        rgba = (c[0], c[1], c[2], c[3])
        visuals.append(_Visual(_path_name(obj.name), index, mc_shape, rgba,
                               offset, scale, bounds, obj.parentJoint != 0))
    if skipped:
        warnings.warn(
            "export_scene draws boxes, cylinders, spheres and STL, OBJ or COLLADA mesh "
            f"files; skipped {skipped}", stacklevel=4)
    return visuals


def _path_name(name: str) -> str:
    """A scene-path element: MeshCat splits paths at '/'."""
    return name.replace("/", "_") or "_"


class _Poses(NamedTuple):
    """World poses of a robot's drawn parts at its keyframes.

    Attributes:
        visuals: Geometry frames of the visuals, shape (frames, visuals, 4, 4).
        joints: Positions of the tree's joints [m], shape (frames, joints, 3).
        endpoint: Position of the endpoint frame [m], shape (frames, 3), or None for
            a tree robot.
    """

    visuals: np.ndarray
    joints: np.ndarray
    endpoint: np.ndarray | None


def _placements(robot: Robot, geom_model: pin.GeometryModel, visuals: list[_Visual],
                q_full: np.ndarray) -> _Poses:
    """World poses of the visuals, joints and endpoint, by Pinocchio's kinematics.

    Args:
        robot: The robot.
        geom_model: Its visual geometry model.
        visuals: The drawn visuals.
        q_full: Tree configurations [rad], shape (frames, nq).
    """
    model, data = robot.model, robot.model.createData()
    geom_data = geom_model.createData()
    frame = model.getFrameId(robot.endpoint_frame) if robot.closure_frames is not None else None
    out = np.empty((len(q_full), len(visuals), 4, 4))
    joints = np.empty((len(q_full), model.njoints - 1, 3))
    endpoint = None if frame is None else np.empty((len(q_full), 3))
    for k, q in enumerate(q_full):
        pin.updateGeometryPlacements(model, data, geom_model, geom_data, q)
        for j, visual in enumerate(visuals):
            out[k, j] = geom_data.oMg[visual.index].homogeneous
        joints[k] = [data.oMi[j].translation for j in range(1, model.njoints)]
        if endpoint is not None:
            endpoint[k] = pin.updateFramePlacement(model, data, frame).translation
    return _Poses(out, joints, endpoint)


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
    # The mean of the unit steps before and after each point; where they cancel (a path
    # that turns back on itself, as a pick-and-place goes up and down) the step after.
    step_xy = np.diff(points[:, :2], axis=0)
    unit = step_xy / np.linalg.norm(step_xy, axis=1, keepdims=True)
    after = np.vstack([unit, unit[-1:]])
    before = np.vstack([unit[:1], unit])
    tangent = after + before
    norm = np.linalg.norm(tangent, axis=1, keepdims=True)
    tangent = np.where(norm > 1e-6, tangent / np.maximum(norm, 1e-300), after)
    side = np.column_stack([-tangent[:, 1], tangent[:, 0], np.zeros(len(points))])
    vertices = np.empty((2 * len(points), 3))
    vertices[0::2] = points + 0.5 * width * side
    vertices[1::2] = points - 0.5 * width * side
    i = 2 * np.arange(len(points) - 1)
    faces = np.concatenate([np.column_stack([i, i + 1, i + 2]),
                            np.column_stack([i + 1, i + 3, i + 2])])
    return mg.Mesh(mg.TriangularMeshGeometry(vertices, faces),
                   mg.MeshBasicMaterial(color=colour))


def _material(colour: int, opacity: float, lit: bool = True) -> Any:
    """A MeshCat material; a faint one is drawn behind coplanar opaque faces.

    A faint (transparent) material writes no depth and is pushed back in depth by a
    polygon offset, so that a faint robot lying on the opaque one hides behind it
    instead of flickering through it.
    """
    import meshcat.geometry as mg

    kind = mg.MeshLambertMaterial if lit else mg.MeshBasicMaterial
    if opacity >= 1.0:
        return kind(color=colour)
    return kind(color=colour, opacity=opacity, depthWrite=False, polygonOffset=True,
                polygonOffsetFactor=1.0, polygonOffsetUnits=4.0)


def _disc(radius: float, colour: int, opacity: float) -> Any:
    """A flat disc of ``radius`` [m] facing +z (a thin cylinder), for a marker."""
    import meshcat.geometry as mg

    return mg.Mesh(mg.Cylinder(0.5 * _PATH_LIFT, radius), _material(colour, opacity, False))


def _link_width(visuals: list[_Visual]) -> float:
    """Typical width of the moving links [m]: the median middle size of their boxes."""
    sizes = [np.sort(np.diff(v.bounds, axis=0).ravel())[1] for v in visuals if v.moves]
    return float(np.median(sizes)) if sizes else 0.0


def _path_commands(paths: list[tuple[str, np.ndarray, int, float]], top: float,
                   extent: float, scene_path: Callable[[str], Any]) -> list[Any]:
    """Commands drawing each path as a line on a band, each above the one before it.

    A path is (name, points [m] of shape (m, 2), colour, band width as a fraction of
    ``extent`` [m]).
    """
    from meshcat.commands import SetObject

    commands = []
    for level, (name, xy, colour, band_width) in enumerate(paths):
        xyz = np.column_stack([xy, np.full(len(xy), top + (2 * level + 1) * _PATH_LIFT)])
        band = _band(xyz - [0.0, 0.0, 0.5 * _PATH_LIFT], band_width * extent, colour)
        if band is not None:
            commands.append(SetObject(band, path=scene_path(f"/meshcat/paths/{name}/band")))
        commands.append(SetObject(_line(xyz, colour),
                                  path=scene_path(f"/meshcat/paths/{name}/line")))
    return commands


def scene_commands(robot: Robot, runs: Sequence[SceneRun], rate: float,
                   desired: np.ndarray | None = None) -> tuple[list[Any], Framing]:
    """MeshCat commands drawing one robot per run, its markers, animation and paths.

    The first run's robot is drawn under ``/meshcat/<robot name>`` in the URDF's
    colours, each later one under ``/meshcat/<robot name>_run<i>`` at
    :data:`GHOST_OPACITY`. Every robot carries markers (``/meshcat/markers/run<i>/``): a
    white disc with a dark rim on each joint (named as the joint) and a disc of its
    run's colour on its endpoint (``endpoint``, the first closure frame).
    The paths (``/meshcat/paths``: ``desired``, then ``actual`` for the first run and
    ``actual_run<i>`` for the others) are lines on flat bands, each band narrower than
    the ones under it.

    Args:
        robot: The robot.
        runs: The robots to draw; each one's ``q_full[0]`` is its still pose.
        rate: Keyframe rate [1/s] (MeshCat clip times are in frames of 1 / rate).
        desired: Desired endpoint path (x, y) [m], shape (N, 2), or None.

    Returns:
        The commands, and the framing of everything drawn (for the page's camera).
    """
    _import_meshcat()
    import meshcat.animation as ma
    from meshcat.commands import SetAnimation, SetObject, SetProperty, SetTransform
    from meshcat.path import Path as ScenePath

    def scene_path(text: str) -> ScenePath:
        return ScenePath(tuple(p for p in text.split("/") if p))

    def lifted(z: float) -> np.ndarray:
        """A disc's pose in its marker: raised by z [m], its axis (three.js y) along z."""
        pose = np.eye(4)
        pose[:3, :3] = pin.utils.rotate("x", math.pi / 2.0)
        pose[2, 3] = z
        return pose

    geom_model = _visual_model(robot)
    visuals = _scene_visuals(robot, geom_model)
    poses = [_placements(robot, geom_model, visuals, run.q_full) for run in runs]
    corners = np.concatenate([_corners(visuals, p.visuals) for p in poses])
    top = float(corners[:, 2].max()) if len(corners) else 0.0
    named = [("desired", desired, DESIRED_COLOUR)] + [
        ("actual" if i == 0 else f"actual_run{i + 1}", run.path, run.colour)
        for i, run in enumerate(runs)]
    paths = [(name, _thin(xy[np.isfinite(xy).all(axis=1)]), colour,
              _BAND_WIDTHS[min(k, len(_BAND_WIDTHS) - 1)])
             for k, (name, xy, colour) in enumerate(named) if xy is not None]
    paths = [entry for entry in paths if len(entry[1]) >= 2]
    joints = np.concatenate([p.joints.reshape(-1, 3) for p in poses])
    planar = np.concatenate([corners[:, :2], joints[:, :2], *[xy for _, xy, _, _ in paths]])
    extent = float(np.ptp(planar, axis=0).max()) if len(planar) else 0.0
    width = _link_width(visuals) or 0.02 * extent
    radii = (_JOINT_RADIUS * width, _ENDPOINT_RADIUS * width)
    marker_z = top + (2 * len(paths) + 1) * _PATH_LIFT

    commands: list[Any] = []
    animation = ma.Animation(default_framerate=rate)
    animated = False
    root = _path_name(robot.model.name)
    for i, (run, pose) in enumerate(zip(runs, poses, strict=True)):
        prefix = f"/meshcat/{root}" if i == 0 else f"/meshcat/{root}_run{i + 1}"
        # Poses of the MeshCat objects; a mesh's scale is set once, under the animation.
        objects = (pose.visuals @ np.stack([v.offset for v in visuals])[None] if visuals
                   else pose.visuals)
        tracks: list[tuple[str, np.ndarray]] = []
        for j, visual in enumerate(visuals):
            name = f"{prefix}/{visual.name}"
            material = _material(_rgb_int(visual.rgba), visual.rgba[3] * run.opacity)
            commands.append(SetObject(visual.shape, material, scene_path(name)))
            commands.append(SetTransform(objects[0, j] @ np.diag([*visual.scale, 1.0]),
                                         scene_path(name)))
            if visual.moves:
                tracks.append((name, objects[:, j]))
        markers = [(_path_name(joint), pose.joints[:, j], radii[0], _JOINT_CENTRE)
                   for j, joint in enumerate(list(robot.model.names)[1:])]
        if pose.endpoint is not None:
            markers.append(("endpoint", pose.endpoint, radii[1], run.colour))
        for k, (label, points, radius, centre) in enumerate(markers):
            name = f"/meshcat/markers/run{i + 1}/{label}"
            # One height step per marker, the first run's on top of the others'.
            z = marker_z + ((len(runs) - 1 - i) * len(markers) + k) * _PATH_LIFT
            for part, size, colour, dz in (("rim", radius, _MARKER_RIM, 0.0),
                                           ("centre", _CENTRE * radius, centre, 0.5)):
                commands.append(SetObject(_disc(size, colour, run.opacity),
                                          path=scene_path(f"{name}/{part}")))
                commands.append(SetTransform(lifted(dz * _PATH_LIFT),
                                             scene_path(f"{name}/{part}")))
            frames = np.repeat(np.eye(4)[None], len(points), axis=0)
            frames[:, :2, 3], frames[:, 2, 3] = points[:, :2], z
            commands.append(SetTransform(frames[0], scene_path(name)))
            if np.ptp(points, axis=0).max() > 0.0:
                tracks.append((name, frames))
        if run.times is not None and len(run.times) > 1:
            for name, frames in tracks:
                for time, frame in zip(run.times, frames, strict=True):
                    ma.AnimationFrameVisualizer(animation, scene_path(name),
                                                float(time * rate)).set_transform(frame)
                animated = True
    commands += _path_commands(paths, top, extent, scene_path)
    if animated:
        commands.append(SetAnimation(animation, play=True, repetitions=_REPETITIONS))

    # The viewer's orbit controls look at the world origin whatever the transform of
    # /Cameras/default, so the scene is moved to put its centre there instead.
    disc_edges = (radii[1] * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]]))
    drawn = [corners, *[np.column_stack([xy, np.full(len(xy), top)]) for _, xy, _, _ in paths]]
    drawn += [np.column_stack([(joints[:, None, :2] + disc_edges[None]).reshape(-1, 2),
                               np.full(4 * len(joints), marker_z)])]
    frame = framing(np.concatenate(drawn))
    offset = camera_distance(frame) * frame.direction
    centring = np.eye(4)
    centring[:3, 3] = -frame.target
    camera = ScenePath(("Cameras", "default", "rotated", "<object>"))
    commands += [
        SetProperty("visible", False, scene_path("/Grid")),
        SetProperty("visible", False, scene_path("/Axes")),
        SetProperty("top_color", list(_BACKGROUND[0]), scene_path("/Background")),
        SetProperty("bottom_color", list(_BACKGROUND[1]), scene_path("/Background")),
        SetTransform(centring, scene_path("/meshcat")),
        # The camera's frame is y-up: world (x, y, z) is (x, -z, y) there.
        SetProperty("position", [float(offset[0]), float(offset[2]), float(-offset[1])], camera),
        SetProperty("fov", FOV_DEG, camera),
    ]
    return commands, frame
