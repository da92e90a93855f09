"""A five-bar's sidecar is not silently dropped (issue 27, theme 2).

Before, each of these loaded the five-bar as an open tree of four motors without a word:
a ``.yml`` sidecar, a symbolic link to the URDF with the sidecar beside the target, a
sidecar path that is a directory, a misspelt key. The reference is the same robot
loaded from its ``.yaml`` beside it (the convention's layout).
"""

from __future__ import annotations

import os
import shutil
import warnings

import numpy as np
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry
from pinfivebar.exceptions import RobotFileError

pytestmark = pytest.mark.usefixtures("backend")


@pytest.fixture
def written(tmp_path):
    return FiveBarGeometry.tutorial().write_urdf(tmp_path / "robot.urdf")


def _closed_like(robot, reference):
    assert robot.is_closed and robot.n_motors == 2
    q = reference.inverse_kinematics([0.2, 0.2])
    np.testing.assert_allclose(robot.mass_matrix(q), reference.mass_matrix(q), atol=1e-14)


def test_yml_sidecar_is_read(written):
    reference = pinfivebar.load_robot(written)
    written.with_suffix(".yaml").rename(written.with_suffix(".yml"))
    _closed_like(pinfivebar.load_robot(written), reference)


def test_symlinked_urdf_finds_the_sidecar_beside_its_target(written, tmp_path):
    reference = pinfivebar.load_robot(written)
    elsewhere = tmp_path / "links"
    elsewhere.mkdir()
    link = elsewhere / "my_robot.urdf"
    os.symlink(written, link)
    _closed_like(pinfivebar.load_robot(link), reference)


def test_sidecar_that_is_a_directory_is_refused(written):
    sidecar = written.with_suffix(".yaml")
    sidecar.unlink()
    sidecar.mkdir()
    with pytest.raises(RobotFileError, match=r"robot\.yaml .* is not a file"):
        pinfivebar.load_robot(written)


def test_missing_sidecar_of_a_five_bar_warns(written):
    written.with_suffix(".yaml").unlink()
    with pytest.warns(UserWarning, match=r"robot\.urdf has no sidecar .* open tree whose 4 "
                                          r"joints are all motors"):
        robot = pinfivebar.load_robot(written)
    assert not robot.is_closed


def test_a_serial_robot_without_sidecar_does_not_warn(tmp_path):
    from example_robot_data import getModelPath

    path = getModelPath("double_pendulum_description/urdf/double_pendulum.urdf")
    urdf = tmp_path / "double_pendulum.urdf"
    shutil.copy(os.path.join(path, "double_pendulum_description/urdf/double_pendulum.urdf"),
                urdf)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        robot = pinfivebar.load_robot(urdf)
    assert not robot.is_closed


def test_misspelt_key_warns_with_the_valid_one(written):
    sidecar = written.with_suffix(".yaml")
    sidecar.write_text(sidecar.read_text() + "gravty: [0.0, -9.81, 0.0]\n")
    with pytest.warns(UserWarning, match=r"unknown key 'gravty' \(did you mean 'gravity'\?\)"):
        robot = pinfivebar.load_robot(written)
    assert robot.is_closed


def test_binary_sidecar_is_refused_with_the_reason(written):
    written.with_suffix(".yaml").write_bytes(b"\xff\xfe\x00garbage\x80")
    with pytest.raises(RobotFileError, match="is not UTF-8 text"):
        pinfivebar.load_robot(written)
