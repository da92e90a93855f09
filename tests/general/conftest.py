"""Fixtures of the general-loop tests: the CAD-style robots of :mod:`cad_robots`, written once.

The robots load through :func:`cad_robots.load`, which checks the compiled backend's
fallback to Python.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import cad_robots
from cad_robots import YZ_PLANE

@pytest.fixture(scope="session")
def cad_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cad")


@pytest.fixture(scope="session")
def weld(cad_dir):
    """Robot (a): the 6d weld five-bar in a random plane, and its URDF."""
    robot = cad_robots.weld_robot()
    return robot, cad_robots.write(robot, cad_dir / "weld")


@pytest.fixture(scope="session")
def twist(cad_dir):
    """Robot (b): the five-joint 3d loop with a motor at the right elbow, and its URDF."""
    robot = cad_robots.twist_robot()
    return robot, cad_robots.write(robot, cad_dir / "twist")


@pytest.fixture(scope="session")
def upright(cad_dir):
    """Robot (c): robot (b) standing in the world's y-z plane, gravity -z in its plane."""
    robot = cad_robots.twist_robot(plane=YZ_PLANE)
    return robot, cad_robots.write(robot, cad_dir / "upright")


@pytest.fixture(scope="session", params=["weld", "twist", "upright"])
def cad(request):
    """Each CAD-style robot in turn: (description, URDF path)."""
    return request.getfixturevalue(request.param)
