"""export_scene of a CAD-style general loop: package:// meshes resolved, the run drawn."""

from __future__ import annotations

import base64
import json
import re
import warnings

import numpy as np
import pytest
import umsgpack

import cad_robots
from cad_robots import load
from pinfivebar import ComputedTorqueController, minimum_jerk, simulate
from pinfivebar.viz.scene import export_scene

pytest.importorskip("meshcat")


def decode(html: str) -> list[dict]:
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", html).group(1))
    return [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]


def meshes(path) -> dict[str, bytes]:
    out = {}
    for command in decode(path.read_text()):
        if command["type"] != "set_object":
            continue
        geometry = command["object"].get("geometries", [{}])[0]
        if geometry.get("type") == "_meshfile":
            out[command["path"].rsplit("/", 1)[1]] = bytes(geometry["data"].data)
    return out


def test_package_meshes_are_in_the_scene(weld, backend, tmp_path):
    """Every link's package://cadbot/meshes/<link>.stl is embedded, byte for byte."""
    description, urdf = weld
    robot = load(urdf, backend)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no visual skipped
        path = export_scene(robot, tmp_path / "still.html")
    found = meshes(path)
    expected = {f"{b.name}_0" for b in description.bodies if b.mesh is not None}
    assert set(found) == expected
    assert all(data == cad_robots.STL.encode() for data in found.values())


def test_a_run_of_a_general_loop_exports(twist, backend, tmp_path):
    """A simulation result draws on its robot (its configurations close the loop)."""
    description, urdf = twist
    robot = load(urdf, backend)
    ref = minimum_jerk(np.zeros(2), np.array([0.2, -0.1]), 0.5, space="joint")
    result = simulate(robot, ComputedTorqueController(ref, kp=400.0, kd=40.0), dt=1e-3)
    path = export_scene(result, tmp_path / "run.html", robot=robot)
    assert {f"{b.name}_0" for b in description.bodies if b.mesh is not None} <= set(meshes(path))
