"""Robots for the identification tests: nominal, "true" (perturbed) and an excitation.

Nominal robots, "true" ones whose inertial parameters differ by tens of percent, and
one excitation optimised on each nominal robot.

The true robot's links get seeded random factors in [0.6, 1.4] on mass, centre-of-mass
distance and inertia (the link lengths, hence the kinematics, are the nominal ones),
and its motors an armature the nominal robot does not have.
"""

from __future__ import annotations

import numpy as np
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, Link
from pinfivebar.identification import excitation_trajectory

#: Reflected armature of the true robot's motors [kg m^2].
TRUE_ARMATURE = np.array([2e-3, 3.5e-3])
#: Excitation used by the identification tests: period [s] and harmonics.
PERIOD, HARMONICS = 4.0, 3


def perturbed(geometry: FiveBarGeometry, rng: np.random.Generator) -> FiveBarGeometry:
    """The geometry with each link's mass, com distance and inertia scaled by U(0.6, 1.4)."""
    def link(nominal: Link) -> Link:
        f = rng.uniform(0.6, 1.4, 3)
        return Link(nominal.length, nominal.mass * f[0], nominal.com_distance * f[1],
                    nominal.inertia * f[2])

    return FiveBarGeometry(geometry.base_separation, link(geometry.proximal_left),
                           link(geometry.distal_left), link(geometry.proximal_right),
                           link(geometry.distal_right), gravity=geometry.gravity,
                           name=geometry.name)


def general_geometry() -> FiveBarGeometry:
    """The suite's general five-bar (tests/conftest.py): motors apart, unequal links."""
    return FiveBarGeometry(0.1, Link(0.15, 0.5, 0.07, 0.002), Link(0.22, 0.3, 0.1, 0.003),
                           Link(0.17, 0.6, 0.08, 0.002), Link(0.2, 0.35, 0.09, 0.004),
                           gravity=(0.0, -9.81, 0.0))


GEOMETRIES = {"vertical": FiveBarGeometry.vertical, "general": general_geometry}


class Case:
    """A nominal robot, its perturbed "true" twin and an excitation optimised on the first."""

    def __init__(self, name: str, directory, backend: str) -> None:
        nominal = GEOMETRIES[name]()
        true = perturbed(nominal, np.random.default_rng(7))
        self.nominal = pinfivebar.load_robot(nominal.write_urdf(directory / "nominal.urdf"))
        self.true = pinfivebar.load_robot(true.write_urdf(directory / "true.urdf"))
        self.true.model.armature[self.true.motor_v_idx] = TRUE_ARMATURE
        assert self.nominal.backend == self.true.backend == backend
        self.excitation = excitation_trajectory(self.nominal, PERIOD, HARMONICS,
                                                max_evaluations=250, seed=1)


_CASES: dict[tuple[str, str], Case] = {}


def _case(name: str, backend: str, tmp_path_factory) -> Case:
    """The case of a robot family on a backend, built once per session."""
    if (name, backend) not in _CASES:
        _CASES[name, backend] = Case(name, tmp_path_factory.mktemp(name), backend)
    return _CASES[name, backend]


@pytest.fixture(scope="session", params=sorted(GEOMETRIES))
def case(request, tmp_path_factory, backend) -> Case:
    """Each robot family, once per backend."""
    return _case(request.param, backend, tmp_path_factory)


@pytest.fixture(scope="session")
def vertical(tmp_path_factory, backend) -> Case:
    """The vertical DexTAR-style robot alone (for the slower statistical tests)."""
    return _case("vertical", backend, tmp_path_factory)
