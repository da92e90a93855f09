"""A saved result is drawn on the robot it was simulated on, and on no other.

The DexTAR-style run is saved and its robot files deleted (the result "moved to another
machine"). The scene drawn without a robot must show DexTAR's links at the result's
poses: checked against Pinocchio's frames of a DexTAR loaded afresh from files written
by :class:`FiveBarGeometry` and the visual origins read from that URDF with
ElementTree. On the tutorial robot the result's poses leave the loop open; the error
must give the gap, which is checked against the distance between the closure frames
computed here with Pinocchio.
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import pinfivebar
from pinfivebar import FiveBarGeometry, SimulationResult
from pinfivebar.apps.cli import main
from pinfivebar.control.controllers import PDController
from pinfivebar.control.planner import minimum_jerk
from pinfivebar.exceptions import InvalidInputError
from pinfivebar.viz.scene import export_scene

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

LINKS = ("proximal_left", "distal_left", "proximal_right", "distal_right")


@pytest.fixture
def moved_dextar_result(tmp_path):
    """(saved result path, folder of a fresh copy of DexTAR's files) with the originals gone."""
    originals = tmp_path / "lab"
    urdf = FiveBarGeometry.dextar().write_urdf(originals / "dextar.urdf")
    robot = pinfivebar.load_robot(urdf)
    start = np.array([0.0, 0.25])
    ref = minimum_jerk(start, start + np.array([0.05, 0.03]), 0.3)
    saved = pinfivebar.simulate(robot, PDController(ref, 0.5, 0.05)).save(
        tmp_path / "elsewhere" / "run.npz")
    shutil.rmtree(originals)
    fresh = FiveBarGeometry.dextar().write_urdf(tmp_path / "fresh" / "dextar.urdf")
    return saved, fresh


def decode(html: str) -> list[dict]:
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", html).group(1))
    return [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]


def visual_poses(urdf, q_full: np.ndarray) -> dict[str, np.ndarray]:
    """World pose (4, 4) of each link's visual: Pinocchio body frame times URDF origin."""
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_full)
    out = {}
    for link in ET.parse(urdf).getroot().iter("link"):
        origin = link.find("visual/origin")
        if origin is None or link.get("name") not in LINKS:
            continue
        xyz = np.array(origin.get("xyz").split(), dtype=float)
        rpy = np.array(origin.get("rpy").split(), dtype=float)
        body = data.oMf[model.getFrameId(link.get("name"), pin.FrameType.BODY)]
        out[link.get("name")] = body.homogeneous @ pin.SE3(pin.rpy.rpyToMatrix(rpy),
                                                           xyz).homogeneous
    return out


def closure_gap(urdf, sidecar, q_full: np.ndarray) -> float:
    """Distance [m] between the sidecar's two closure frames at ``q_full`` (Pinocchio)."""
    import yaml

    frames = yaml.safe_load(sidecar.read_text())["closed_loop"][0]
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_full)
    a, b = (data.oMf[model.getFrameId(f)].translation for f in frames)
    return float(np.linalg.norm(a - b))


def test_result_without_a_robot_is_drawn_on_its_stored_robot(moved_dextar_result, tmp_path):
    saved, fresh = moved_dextar_result
    result = SimulationResult.load(saved)
    html = export_scene(result, tmp_path / "scene.html").read_text()
    assert "<title>dextar simulation (pinfivebar)</title>" in html
    transforms = {c["path"]: c for c in decode(html) if c["type"] == "set_transform"}
    expected = visual_poses(fresh, result.q_full[0])
    for name in LINKS:
        matrix = np.array(transforms[f"/meshcat/dextar/{name}_0"]["matrix"]).reshape(4, 4).T
        np.testing.assert_allclose(matrix, expected[name], atol=1e-12)


def test_result_on_another_robot_is_refused_with_the_gap(moved_dextar_result, tmp_path,
                                                         tutorial_urdf):
    saved, _ = moved_dextar_result
    result = SimulationResult.load(saved)
    tutorial = pinfivebar.load_robot(tutorial_urdf)
    with pytest.raises(InvalidInputError) as info:
        export_scene(result, tmp_path / "scene.html", robot=tutorial)
    message = str(info.value)
    assert message.startswith(f"the result does not match robot 'fivebar' ({tutorial_urdf}): "
                              "on it the loop is open by ")
    assert message.endswith("draw the result with the robot it was simulated on "
                            "(robot=None uses the one stored in the result)")
    gap, t, sample = re.search(r"open by (\S+) m at t = (\S+) s \(sample (\d+)\)",
                               message).groups()
    expected = closure_gap(tutorial_urdf, tutorial_urdf.with_suffix(".yaml"),
                           result.q_full[int(sample)])
    assert float(gap) == pytest.approx(expected, rel=1e-2)
    assert expected > 0.01  # centimetres: links that do not meet
    assert float(t) == pytest.approx(result.t[int(sample)], rel=1e-5)
    assert not (tmp_path / "scene.html").exists()


def test_result_on_a_copy_of_its_robot_is_drawn(moved_dextar_result, tmp_path):
    saved, fresh = moved_dextar_result
    path = export_scene(SimulationResult.load(saved), tmp_path / "scene.html",
                        robot=pinfivebar.load_robot(fresh))
    assert path.stat().st_size > 0


def test_result_saved_before_records_is_drawn_from_its_robot_source(tmp_path, tutorial_urdf):
    robot = pinfivebar.load_robot(tutorial_urdf)
    ref = minimum_jerk((0.273, 0.273), (0.073, 0.173), 0.1)
    saved = pinfivebar.simulate(robot, PDController(ref, 0.02, 2.0)).save(tmp_path / "r.npz")
    with np.load(saved) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "robot_record"}
    np.savez(tmp_path / "old.npz", **arrays)
    old = SimulationResult.load(tmp_path / "old.npz")
    assert old.robot_record == "" and old.robot_source == str(tutorial_urdf)
    html = export_scene(old, tmp_path / "scene.html").read_text()
    assert "<title>fivebar simulation (pinfivebar)</title>" in html


def test_cli_export_scene_uses_the_result_s_robot_and_refuses_another(
        moved_dextar_result, tmp_path, capsys, tutorial_urdf):
    saved, _ = moved_dextar_result
    scene = tmp_path / "cli.html"
    assert main(["export-scene", "--result", str(saved), "--out", str(scene)]) == 0
    assert "<title>dextar simulation (pinfivebar)</title>" in scene.read_text()
    capsys.readouterr()
    other = tmp_path / "other.html"
    assert main(["export-scene", "--result", str(saved), "--robot", str(tutorial_urdf),
                 "--out", str(other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("pinfivebar export-scene: error: the result does not match robot "
                          "'fivebar'")
    assert not other.exists()


def test_cli_subprocess_draws_a_moved_result(moved_dextar_result, tmp_path):
    """A real process, in another folder: the result alone is enough."""
    saved, _ = moved_dextar_result
    done = subprocess.run([sys.executable, "-m", "pinfivebar.apps.cli", "export-scene",
                           "--result", str(saved), "--out", "s.html"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "dextar simulation" in (tmp_path / "s.html").read_text()
