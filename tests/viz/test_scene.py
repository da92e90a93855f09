"""Tests of the static MeshCat scene export.

The exported page is decoded back (base64, msgpack) and compared with poses computed
here independently: Pinocchio's body frames times the visual origins read from the URDF
with ElementTree. The browser test renders the page in headless Chromium and looks for
the links' colours in the screenshot.
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from chromium_render import chain_masks, find_chromium, screenshot

import pinfivebar
from pinfivebar.exceptions import InvalidInputError, RobotFileError
from pinfivebar.viz.scene import MAX_FRAMES, export_scene

START, END = np.array([0.273, 0.273]), np.array([0.073, 0.173])  # [m]
LINKS = ("proximal_left", "distal_left", "proximal_right", "distal_right")


@pytest.fixture(scope="module")
def robot(tutorial_robot) -> pinfivebar.Robot:
    """The tutorial robot (both motors at the origin, four 0.2 m links)."""
    return tutorial_robot


def fake_result(robot: pinfivebar.Robot, n: int = 121, duration: float = 2.0,
                with_robot: bool = True, bulge: float = 0.01) -> SimpleNamespace:
    """A simulation-like result: a straight desired line, the actual path off it.

    The actual path bulges off the line by up to ``bulge`` [m]; ``q_motor`` holds its
    motor angles [rad].
    """
    t = np.linspace(0.0, duration, n)
    s = 0.5 - 0.5 * np.cos(np.pi * t / duration)
    x_desired = START + s[:, None] * (END - START)
    normal = np.array([-(END - START)[1], (END - START)[0]]) / np.linalg.norm(END - START)
    x = x_desired + bulge * np.sin(np.pi * s)[:, None] * normal
    q = np.array([robot.inverse_kinematics(p) for p in x])
    q_full = np.array([robot.full_configuration(a) for a in q])
    fields = {"t": t, "q_full": q_full, "x": x, "x_desired": x_desired, "q_motor": q}
    if with_robot:
        fields["robot"] = robot
    return SimpleNamespace(**fields)


def decode_commands(html: str) -> list[dict]:
    """The msgpack commands embedded in an exported page, in order."""
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", html).group(1))
    return [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]


def urdf_visuals(path: Path) -> dict[str, dict]:
    """Box size, colour and origin of each link's visual, read from the URDF XML."""
    out = {}
    for link in ET.parse(path).getroot().iter("link"):
        visual = link.find("visual")
        if visual is None:
            continue
        origin = visual.find("origin")
        xyz = np.array(origin.get("xyz").split(), dtype=float)
        rpy = np.array(origin.get("rpy").split(), dtype=float)
        out[link.get("name")] = {
            "size": np.array(visual.find("geometry/box").get("size").split(), dtype=float),
            "rgba": np.array(visual.find("material/color").get("rgba").split(), dtype=float),
            "origin": pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz).homogeneous,
        }
    return out


def expected_poses(robot: pinfivebar.Robot, q_full: np.ndarray) -> dict[str, np.ndarray]:
    """World pose of each link's visual box: body frame times visual origin, (4, 4)."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q_full)
    return {name: data.oMf[model.getFrameId(name, pin.FrameType.BODY)].homogeneous
            @ visual["origin"] for name, visual in urdf_visuals(robot.source).items()}


def object_path(name: str) -> str:
    return f"/meshcat/fivebar/{name}_0"


def by_type(commands: list[dict], kind: str) -> dict[str, dict]:
    return {c["path"]: c for c in commands if c["type"] == kind}


def line_points(command: dict) -> np.ndarray:
    attribute = command["object"]["geometries"][0]["data"]["attributes"]["position"]
    return np.frombuffer(attribute["array"].data, dtype=np.float32).reshape(-1, 3)


def test_import_does_not_load_meshcat():
    code = "import sys, pinfivebar, pinfivebar.viz; print('meshcat' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_robot_scene_round_trip(robot, tmp_path):
    q = np.radians([100.0, 20.0])
    start = time.perf_counter()
    path = export_scene(robot, tmp_path / "new" / "dir" / "robot.html", q=q)
    elapsed = time.perf_counter() - start
    assert elapsed < 5.0, f"export took {elapsed:.2f} s"
    assert path == tmp_path / "new" / "dir" / "robot.html" and path.is_file()
    html = path.read_text(encoding="utf-8")
    # Self-contained: no external scripts, styles or images; the only URLs are the XML
    # namespaces inside three.js.
    assert not re.search(r"<(script|link|img|iframe)[^>]*\s(src|href)\s*=", html)
    urls = set(re.findall(r"https?://[^\s\"'<>)`]*", html))
    assert all(u.startswith("http://www.w3.org/") for u in urls), urls
    assert "MeshCat.Viewer" in html and "handle_command_bytearray" in html

    commands = decode_commands(html)
    objects, transforms = by_type(commands, "set_object"), by_type(commands, "set_transform")
    visuals = urdf_visuals(robot.source)
    poses = expected_poses(robot, robot.full_configuration(q))
    assert set(visuals) == {"base", *LINKS}
    for name, visual in visuals.items():
        obj = objects[object_path(name)]["object"]
        box = obj["geometries"][0]
        assert box["type"] == "BoxGeometry"
        np.testing.assert_allclose([box["width"], box["height"], box["depth"]], visual["size"],
                                   rtol=1e-6)
        colour = obj["materials"][0]["color"]
        rgb = np.array([(colour >> 16) & 255, (colour >> 8) & 255, colour & 255]) / 255.0
        np.testing.assert_allclose(rgb, visual["rgba"][:3], atol=0.5 / 255 + 1e-9)
        matrix = np.array(transforms[object_path(name)]["matrix"]).reshape(4, 4).T
        np.testing.assert_allclose(matrix, poses[name], atol=1e-12)
    assert not by_type(commands, "set_animation")
    assert not any(p.startswith("/meshcat/paths") for p in objects)


STL_TRIANGLE = """solid triangle
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0.1 0
endloop
endfacet
endsolid triangle
"""
PLY_TRIANGLE = """ply
format ascii 1.0
element vertex 3
property float x
property float y
property float z
element face 1
property list uchar int vertex_indices
end_header
0 0 0
0.1 0 0
0 0.1 0
3 0 1 2
"""


@pytest.mark.usefixtures("backend")
def test_cylinder_sphere_and_mesh_visuals(tmp_path):
    """Other URDF shapes: a cylinder base, a sphere, a scaled STL mesh; a PLY is skipped."""
    text = pinfivebar.default_robot_path().read_text()
    shapes = {"base": '<cylinder radius="0.02" length="0.01"/>',
              "proximal_left": '<sphere radius="0.01"/>',
              "distal_left": '<mesh filename="triangle.stl" scale="2 2 2"/>',
              "distal_right": '<mesh filename="meshes/triangle.ply"/>'}
    for link, shape in shapes.items():
        text = re.sub(rf'(<link name="{link}">.*?<geometry>\s*)<box [^>]*/>', rf"\g<1>{shape}",
                      text, count=1, flags=re.S)
    (tmp_path / "meshes").mkdir()
    (tmp_path / "triangle.stl").write_text(STL_TRIANGLE)
    (tmp_path / "meshes" / "triangle.ply").write_text(PLY_TRIANGLE)
    (tmp_path / "shapes.urdf").write_text(text)
    shutil.copy(pinfivebar.default_robot_path().with_suffix(".yaml"), tmp_path / "shapes.yaml")
    robot = pinfivebar.load_robot(tmp_path / "shapes.urdf")
    q = np.radians([120.0, 40.0])
    with pytest.warns(UserWarning, match=r"skipped \['distal_right_0 \(triangle\.ply\)'\]"):
        html = export_scene(robot, tmp_path / "shapes.html", q=q).read_text()
    commands = decode_commands(html)
    objects, transforms = by_type(commands, "set_object"), by_type(commands, "set_transform")
    assert object_path("distal_right") not in objects
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.full_configuration(q))

    def expected(link: str, origin: list[float]) -> np.ndarray:
        frame = data.oMf[model.getFrameId(link, pin.FrameType.BODY)].homogeneous
        return frame @ pin.SE3(np.eye(3), np.array(origin)).homogeneous

    def matrix(link: str) -> np.ndarray:
        return np.array(transforms[object_path(link)]["matrix"]).reshape(4, 4).T

    cylinder = objects[object_path("base")]["object"]["geometries"][0]
    assert (cylinder["type"], cylinder["radiusTop"], cylinder["height"]) == (
        "CylinderGeometry", 0.02, 0.01)
    base = expected("base", [0.0, 0.0, -0.016])
    # three.js cylinders run along their y axis; the URDF's along z.
    np.testing.assert_allclose(matrix("base")[:, 1], base[:, 2], atol=1e-12)
    np.testing.assert_allclose(matrix("base")[:, 3], base[:, 3], atol=1e-12)
    sphere = objects[object_path("proximal_left")]["object"]["geometries"][0]
    assert (sphere["type"], sphere["radius"]) == ("SphereGeometry", 0.01)
    np.testing.assert_allclose(matrix("proximal_left"), expected("proximal_left", [0.1, 0, 0]),
                               atol=1e-12)
    mesh = objects[object_path("distal_left")]["object"]["geometries"][0]
    assert (mesh["type"], mesh["format"]) == ("_meshfile", "stl")
    assert bytes(mesh["data"].data) == STL_TRIANGLE.encode()
    np.testing.assert_allclose(matrix("distal_left"), expected("distal_left", [0.1, 0, 0.0096])
                               @ np.diag([2.0, 2.0, 2.0, 1.0]), atol=1e-12)


def test_robot_default_pose_is_closed_and_centred(robot, tmp_path):
    commands = decode_commands(export_scene(robot, tmp_path / "r.html").read_text())
    transforms = by_type(commands, "set_transform")
    visuals = urdf_visuals(robot.source)
    tips = []
    for name in ("distal_left", "distal_right"):
        matrix = np.array(transforms[object_path(name)]["matrix"]).reshape(4, 4).T
        tips.append((matrix @ [visuals[name]["size"][0] / 2.0, 0.0, 0.0, 1.0])[:2])
    np.testing.assert_allclose(tips[0], tips[1], atol=1e-12)  # the loop is closed
    # Tutorial robot: both motors at the origin, legs reaching 0 to 0.4 m: the default
    # endpoint is straight ahead (+y) at mid reach.
    np.testing.assert_allclose(tips[0], [0.0, 0.2], atol=1e-12)


def test_result_scene_round_trip(robot, tmp_path):
    result = fake_result(robot)
    start = time.perf_counter()
    html = export_scene(result, tmp_path / "result.html", fps=30).read_text(encoding="utf-8")
    elapsed = time.perf_counter() - start
    assert elapsed < 5.0, f"export took {elapsed:.2f} s"
    commands = decode_commands(html)
    objects = by_type(commands, "set_object")
    for name, xy in (("desired", result.x_desired), ("actual", result.x)):
        points = line_points(objects[f"/meshcat/paths/{name}/line"])
        assert objects[f"/meshcat/paths/{name}/line"]["object"]["object"]["type"] == "Line"
        np.testing.assert_allclose(points[:, :2], xy, atol=1e-6)  # float32
        assert np.all(points[:, 2] > 0.0192)  # above the highest link (distal right)

    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    assert animation["options"]["play"] is True
    assert animation["options"]["repetitions"] >= 1000
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    links = {path for path in clips if not path.startswith("/meshcat/markers/")}
    assert links == {object_path(name) for name in LINKS}  # the base does not move
    # Markers on the elbows and the endpoint move; those on the motor axes stay.
    markers = {f"/meshcat/markers/run1/{name}" for name in ("passive_left", "passive_right",
                                                             "endpoint")}
    assert set(clips) - links == markers
    for name in LINKS:
        clip = clips[object_path(name)]
        tracks = {track["name"]: track for track in clip["tracks"]}
        times = np.array([key["time"] for key in tracks[".position"]["keys"]]) / clip["fps"]
        assert clip["fps"] <= 30.0
        assert times[0] == 0.0 and times[-1] == pytest.approx(result.t[-1])
        assert 0.0 < np.diff(times).min() and np.diff(times).max() <= 1.0 / 30.0 + 1e-9
        for key_p, key_q, t in zip(tracks[".position"]["keys"], tracks[".quaternion"]["keys"],
                                   times, strict=True):
            k = int(np.argmin(np.abs(result.t - t)))
            assert result.t[k] == pytest.approx(t, abs=1e-12)
            pose = expected_poses(robot, result.q_full[k])[name]
            np.testing.assert_allclose(key_p["value"], pose[:3, 3], atol=1e-12)
            x, y, z, w = key_q["value"]
            rotation = pin.Quaternion(w, x, y, z).toRotationMatrix()
            np.testing.assert_allclose(rotation, pose[:3, :3], atol=1e-12)
    # The still pose under the animation is the first sample.
    transforms = by_type(commands, "set_transform")
    first = expected_poses(robot, result.q_full[0])
    for name in LINKS:
        matrix = np.array(transforms[object_path(name)]["matrix"]).reshape(4, 4).T
        np.testing.assert_allclose(matrix, first[name], atol=1e-12)


def test_long_result_is_subsampled(robot, tmp_path):
    result = fake_result(robot, n=3001, duration=50.0)
    start = time.perf_counter()
    html = export_scene(result, tmp_path / "long.html").read_text()
    assert time.perf_counter() - start < 10.0
    (animation,) = [c for c in decode_commands(html) if c["type"] == "set_animation"]
    for entry in animation["animations"]:
        keys = entry["clip"]["tracks"][0]["keys"]
        assert 2 <= len(keys) <= MAX_FRAMES
        assert keys[-1]["time"] / entry["clip"]["fps"] == pytest.approx(50.0)


def test_result_robot_keyword(robot, tmp_path):
    result = fake_result(robot, n=11, with_robot=False)
    with pytest.raises(InvalidInputError, match=r"needs the pinfivebar\.Robot of a simulation "
                                                r"result: pass robot=\.\.\. \(or a result with "
                                                r"\.robot, \.robot_record or \.robot_source\), "
                                                r"got NoneType"):
        export_scene(result, tmp_path / "a.html")
    assert export_scene(result, tmp_path / "a.html", robot=robot).is_file()
    result.robot_source = str(tmp_path / "missing.urdf")
    with pytest.raises(InvalidInputError, match=r"cannot load the result's robot from "
                                                r"robot_source '.*missing\.urdf' \(URDF file "
                                                r"not found"):
        export_scene(result, tmp_path / "a.html")


def test_simulation_result(robot, tmp_path):
    """A real pinfivebar.SimulationResult; its robot is found from robot_source."""
    from pinfivebar.control.controllers import FeedforwardPDController
    from pinfivebar.control.planner import minimum_jerk

    reference = minimum_jerk(START, END, 0.5)
    result = pinfivebar.simulate(robot, FeedforwardPDController.from_tutorial_gains(
        reference, 0.02, 100.0))
    assert result.ok and not hasattr(result, "robot")
    start = time.perf_counter()
    html = export_scene(result, tmp_path / "sim.html").read_text()
    assert time.perf_counter() - start < 5.0
    commands = decode_commands(html)
    objects = by_type(commands, "set_object")
    np.testing.assert_allclose(line_points(objects["/meshcat/paths/actual/line"])[:, :2],
                               result.x, atol=1e-6)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clip = {a["path"]: a["clip"] for a in animation["animations"]}[object_path("distal_left")]
    tracks = {track["name"]: track for track in clip["tracks"]}
    last = tracks[".position"]["keys"][-1]
    assert last["time"] / clip["fps"] == pytest.approx(result.t[-1] - result.t[0])
    pose = expected_poses(robot, result.q_full[-1])["distal_left"]
    np.testing.assert_allclose(last["value"], pose[:3, 3], atol=1e-12)


@pytest.mark.parametrize("value", [42, "robot.urdf", None, SimpleNamespace(t=[0.0])])
def test_wrong_input_type(tmp_path, value):
    with pytest.raises(InvalidInputError, match=r"^export_scene draws a pinfivebar\.Robot or a "
                       r"simulation result \(an object with attributes t, q_full, x, x_desired"):
        export_scene(value, tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


def test_bad_arguments(robot, tmp_path):
    result = fake_result(robot, n=11)
    with pytest.raises(InvalidInputError, match=r"q is the pose of a robot drawn still"):
        export_scene(result, tmp_path / "x.html", q=[0.0, 0.0])
    with pytest.raises(InvalidInputError, match=r"fps is the keyframe rate"):
        export_scene(robot, tmp_path / "x.html", fps=30)
    with pytest.raises(InvalidInputError, match=r"q must have shape \(2,\), got shape \(3,\)"):
        export_scene(robot, tmp_path / "x.html", q=[0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match=r"fps \[1/s\] must be > 0, got -1.0"):
        export_scene(result, tmp_path / "x.html", fps=-1)
    with pytest.raises(InvalidInputError, match=r"is a directory"):
        export_scene(robot, tmp_path)
    bad = SimpleNamespace(**{**vars(result), "q_full": result.q_full[:, :3]})
    with pytest.raises(InvalidInputError, match=r"result\.q_full must have shape \(11, 4\) for "
                                                r"11 samples .* got shape \(11, 3\)"):
        export_scene(bad, tmp_path / "x.html")
    nan = SimpleNamespace(**{**vars(result), "q_full": result.q_full.copy()})
    nan.q_full[4, 1] = np.nan
    with pytest.raises(InvalidInputError, match=r"result\.q_full is not finite at sample 4 "
                                                r"\(t = 0\.8 s\)"):
        export_scene(nan, tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


def test_non_finite_endpoints_are_left_out_of_the_paths(robot, tmp_path):
    """A serial robot's result has NaN endpoints: no path is drawn, the motion still is."""
    result = fake_result(robot, n=11)
    gap = SimpleNamespace(**{**vars(result), "x": result.x.copy(),
                             "x_desired": np.full((11, 2), np.nan)})
    gap.x[4, 1] = np.nan
    commands = decode_commands(export_scene(gap, tmp_path / "gap.html").read_text())
    objects = by_type(commands, "set_object")
    np.testing.assert_allclose(line_points(objects["/meshcat/paths/actual/line"])[:, :2],
                               np.delete(result.x, 4, axis=0), atol=1e-6)
    assert not any(p.startswith("/meshcat/paths/desired") for p in objects)
    assert len([c for c in commands if c["type"] == "set_animation"]) == 1


def test_robot_without_source(robot, tmp_path):
    bare = pinfivebar.Robot(robot.model, robot.motor_joints, robot.closure_frames)
    with pytest.raises(RobotFileError, match=r"has no source file \(robot\.source is None\)"):
        export_scene(bare, tmp_path / "x.html")


# ------------------------------------------------------------------------- browser
@pytest.mark.skipif(find_chromium() is None, reason="chromium is not installed")
@pytest.mark.parametrize("kind", ["robot", "result"])
def test_browser_renders_the_robot_large(robot, tmp_path, kind):
    scene = robot if kind == "robot" else fake_result(robot)
    html = export_scene(scene, tmp_path / f"{kind}.html")
    png = tmp_path / f"{kind}.png"
    start = time.perf_counter()
    screenshot(html, png)
    print(f"chromium screenshot of the {kind} scene: {time.perf_counter() - start:.1f} s")
    masks, image = chain_masks(png)
    assert image.shape[:2] == (768, 1024)
    assert image.std() > 0.05, "blank canvas"
    for side, mask in masks.items():  # left chain blue, right chain orange
        assert mask.mean() > 0.005, f"{side} chain covers only {mask.mean():.2%} of the image"
    # Framed: the robot spans at least half the view (MeshCat's default camera would
    # show it as a speck) and does not touch the border (it is not cut off).
    rows, cols = image.shape[:2]
    ys, xs = np.nonzero(masks["left"] | masks["right"])
    width, height = (xs.max() - xs.min()) / cols, (ys.max() - ys.min()) / rows
    assert max(width, height) > 0.5, f"robot spans only {width:.0%} x {height:.0%} of the view"
    assert 0 < xs.min() and xs.max() < cols - 1 and 0 < ys.min() and ys.max() < rows - 1
