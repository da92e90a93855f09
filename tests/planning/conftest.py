"""The lab's DexTAR-like pick-and-place five-bar of issue 23, per backend.

0.118 m between the motors, 0.22 m proximal links (0.4 kg) and 0.28 m distal links
(0.6 kg), mounted vertically (gravity -9.81 m/s^2 along -y), 10:1 geared motors with
friction and a 6 N m limit.
"""

from __future__ import annotations

import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, Link, MotorModel

LAB_MOTOR = MotorModel(rotor_inertia=3e-5, gear_ratio=10.0, viscous_friction=0.02,
                       coulomb_friction=0.05, torque_limit=6.0)


def lab_geometry() -> FiveBarGeometry:
    """The lab robot's geometry."""
    proximal, distal = Link.uniform_bar(0.22, 0.4), Link.uniform_bar(0.28, 0.6)
    return FiveBarGeometry(0.118, proximal, distal, proximal, distal,
                           gravity=(0.0, -9.81, 0.0), motor_effort_limit=6.0,
                           name="lab_fivebar")


@pytest.fixture(scope="session")
def lab_urdf(tmp_path_factory):
    """The lab robot's URDF and sidecar, written once."""
    return lab_geometry().write_urdf(tmp_path_factory.mktemp("lab") / "lab_fivebar.urdf")


@pytest.fixture(scope="session")
def lab_robot(lab_urdf, backend) -> pinfivebar.Robot:
    """The lab robot with its geared motors, on the backend under test."""
    return pinfivebar.load_robot(lab_urdf, backend=backend).with_motors(LAB_MOTOR)
