"""Fixtures of the general-loop tests: the CAD-style robots of :mod:`cad_robots`, written once.

Under the compiled backend (the autouse ``backend`` fixture sets what ``"auto"`` means) a
general loop falls back to the Python backend with a ``RuntimeWarning``: :func:`load`
checks that it does, and that the robot then runs on Python.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import pinfivebar
import cad_robots

#: Rotation that puts the plane coordinates (e1, e2, n) on the world (y, z, x): the
#: mechanism stands in the world's y-z plane and gravity -z lies in its plane.
YZ_PLANE = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def load(urdf: Path, test_backend: str, **kwargs) -> pinfivebar.Robot:
    """``load_robot(urdf)`` under the test's backend; a general loop always runs on Python."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = pinfivebar.load_robot(urdf, **kwargs)
    fallback = [w for w in caught if issubclass(w.category, RuntimeWarning)
                and "using the Python backend" in str(w.message)]
    assert robot.backend == "python"
    if test_backend == "compiled" and "backend" not in kwargs:
        assert len(fallback) == 1 and "general loop" in str(fallback[0].message)
    else:
        assert not fallback
    return robot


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
