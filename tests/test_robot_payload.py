"""Robot.with_payload: a point mass at the endpoint, against its closed-form effect.

A point mass m at the endpoint x(q) adds (1/2) m |J v|^2 to the kinetic energy and
-m g . x(q) to the potential: H gains m J^T J and the gravity torques gain -m J^T g
(J the endpoint Jacobian in motor coordinates, g gravity in the plane).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry
from pinfivebar.exceptions import InvalidInputError
from pinfivebar.io.record import RobotRecord

MASS = 0.35  # [kg]


def test_mass_matrix_gains_m_jt_j(tutorial_robot, tutorial_sampler, rng):
    loaded = tutorial_robot.with_payload(MASS)
    assert loaded.payload == MASS and tutorial_robot.payload == 0.0
    for q in tutorial_sampler(rng, 8):
        jac = tutorial_robot.jacobian(q)
        np.testing.assert_allclose(loaded.mass_matrix(q) - tutorial_robot.mass_matrix(q),
                                   MASS * jac.T @ jac, atol=1e-12)
        np.testing.assert_allclose(loaded.endpoint(q), tutorial_robot.endpoint(q), atol=1e-15)


def test_gravity_gains_minus_m_jt_g(tmp_path, backend):
    geometry = FiveBarGeometry.vertical()
    robot = pinfivebar.load_robot(geometry.write_urdf(tmp_path / "vertical.urdf"),
                                  backend=backend)
    loaded = robot.with_payload(MASS)
    g = np.asarray(geometry.gravity)[:2]
    for x in ([0.0, 0.25], [0.05, 0.2], [-0.08, 0.3]):
        q = robot.inverse_kinematics(x)
        np.testing.assert_allclose(loaded.gravity_forces(q) - robot.gravity_forces(q),
                                   -MASS * robot.jacobian(q).T @ g, atol=1e-12)


def test_payload_replaces_and_survives_copies(tutorial_robot, tutorial_sampler, tmp_path, rng):
    q = tutorial_sampler(rng, 1)[0]
    once = tutorial_robot.with_payload(0.2)
    twice = tutorial_robot.with_payload(0.5).with_payload(0.2)
    np.testing.assert_allclose(twice.mass_matrix(q), once.mass_matrix(q), atol=1e-14)
    none = once.with_payload(0.0)
    np.testing.assert_allclose(none.mass_matrix(q), tutorial_robot.mass_matrix(q), atol=1e-14)
    for copy in (pickle.loads(pickle.dumps(once)), once.with_modes(working_mode="+-")):
        assert copy.payload == 0.2
        np.testing.assert_allclose(copy.mass_matrix(q), once.mass_matrix(q), atol=1e-14)
    record = RobotRecord.of(once)
    assert record is not None and record.payload == 0.2
    rebuilt = RobotRecord.from_json(record.to_json()).build(tmp_path, backend=once.backend)
    assert rebuilt.payload == 0.2
    np.testing.assert_allclose(rebuilt.mass_matrix(q), once.mass_matrix(q), atol=1e-14)


@pytest.mark.parametrize("mass", [-0.1, float("nan"), float("inf"), "heavy", None])
def test_bad_payload(tutorial_robot, mass):
    with pytest.raises(InvalidInputError, match="payload"):
        tutorial_robot.with_payload(mass)
