"""Shared fixtures: the tutorial robot, a general five-bar, references and a seeded rng.

The references here are written for the tests, independently of pinfivebar's code:

- :class:`PlanarFiveBar` is the closed-form planar geometry of a five-bar (elbows on
  circles around the motors, endpoint where the two distal circles meet), with the
  link centres of mass, link angles and the potential energy of gravity.
- The tutorial robot is also compared with :class:`pinfivebar.tutorial.TutorialModel`,
  the tutorial's handwritten alpha/beta/gamma formulas.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, Link
from pinfivebar.tutorial.analytic import TutorialModel

REPO = Path(__file__).resolve().parents[1]
TUTORIAL_URDF = REPO / "robots" / "fivebar.urdf"

#: Smallest |sin| of a leg's elbow angle or of the angle between the distal links that a
#: sampled configuration may have: keeps samples away from type 1 and type 2 singularities.
CONDITIONING = 0.15


def unit(angle: float) -> np.ndarray:
    """The unit vector e(angle) = (cos angle, sin angle)."""
    return np.array([math.cos(angle), math.sin(angle)])


def cross2(a: np.ndarray, b: np.ndarray) -> float:
    """z component of the cross product of two planar vectors."""
    return float(a[0] * b[1] - a[1] * b[0])


def wrap(angle):
    """Wrap angles to (-pi, pi] [rad]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


class PlanarFiveBar:
    """Closed-form planar five-bar written for the tests (an independent reference).

    The motors sit at (-d/2, 0) and (d/2, 0); a motor angle is the proximal link's
    absolute angle from +x. Assembly mode "+" puts the endpoint on the left of the line
    from the left elbow to the right elbow.
    """

    def __init__(self, geometry: FiveBarGeometry, assembly_sign: float = 1.0):
        self.geometry = geometry
        self.sign = assembly_sign
        h = geometry.base_separation / 2.0
        self.motors = (np.array([-h, 0.0]), np.array([h, 0.0]))
        self.proximal = (geometry.proximal_left, geometry.proximal_right)
        self.distal = (geometry.distal_left, geometry.distal_right)

    def elbows(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Elbow (passive joint) positions [m]."""
        return tuple(a + link.length * unit(angle)
                     for a, link, angle in zip(self.motors, self.proximal, q, strict=True))

    def endpoint(self, q) -> np.ndarray | None:
        """Endpoint [m], or None where the distal links cannot meet.

        The angle at the left elbow between the elbow line and the left distal link
        follows from the law of cosines in the triangle (E_L, E_R, P).
        """
        el, er = self.elbows(q)
        r1, r2 = self.distal[0].length, self.distal[1].length
        gap = er - el
        d = math.hypot(*gap)
        if d == 0.0:
            return None
        cos_t = (r1**2 + d**2 - r2**2) / (2.0 * r1 * d)
        if abs(cos_t) > 1.0:
            return None
        angle = math.atan2(gap[1], gap[0]) + self.sign * math.acos(cos_t)
        return el + r1 * unit(angle)

    def conditioning(self, q) -> float:
        """Smallest |sin| of the two elbow angles and of the angle between distal links.

        0 at a type 1 (a leg stretched or folded) or type 2 (distal links aligned)
        singularity; -1 where the loop cannot close.
        """
        p = self.endpoint(q)
        if p is None:
            return -1.0
        el, er = self.elbows(q)
        sines = []
        for a, e in ((self.motors[0], el), (self.motors[1], er)):
            sines.append(cross2(e - a, p - e) / (np.linalg.norm(e - a) * np.linalg.norm(p - e)))
        sines.append(cross2(p - el, p - er) / (np.linalg.norm(p - el) * np.linalg.norm(p - er)))
        return float(min(abs(s) for s in sines))

    def working_mode(self, q) -> str:
        """Signs of (P - A) x (E - A), left then right."""
        p = self.endpoint(q)
        return "".join("+" if cross2(p - a, e - a) > 0 else "-"
                       for a, e in zip(self.motors, self.elbows(q), strict=True))

    def link_poses(self, q) -> list[tuple[Link, np.ndarray, float]]:
        """(link, centre of mass [m], absolute angle [rad]) of the four moving links."""
        p = self.endpoint(q)
        out = []
        for a, e, prox, dist, angle in zip(self.motors, self.elbows(q), self.proximal,
                                           self.distal, q, strict=True):
            out.append((prox, a + prox.com_distance * unit(angle), float(angle)))
            phi = math.atan2(p[1] - e[1], p[0] - e[0])
            out.append((dist, e + dist.com_distance * unit(phi), phi))
        return out

    def potential_energy(self, q) -> float:
        """U = -sum m g . c over the links [J] (the plane of motion is z = const)."""
        g = np.asarray(self.geometry.gravity)[:2]
        return -sum(link.mass * float(g @ com) for link, com, _ in self.link_poses(q))

    def sample(self, rng: np.random.Generator, n: int,
               conditioning: float = CONDITIONING) -> np.ndarray:
        """n motor configurations [rad] where the loop closes and is well conditioned."""
        out = []
        while len(out) < n:
            q = rng.uniform(-math.pi, math.pi, 2)
            if self.conditioning(q) > conditioning:
                out.append(q)
        return np.array(out)


def sample_tutorial(rng: np.random.Generator, n: int) -> np.ndarray:
    """n tutorial configurations in its assembly mode, away from singularities.

    q_L uniform on the circle, q_R - q_L in (-pi + 0.1, -0.1) (so q_L > q_R: the
    parallelogram), and |sin(q_R - q_L)| > 0.1.
    """
    out = []
    while len(out) < n:
        q_l = rng.uniform(-math.pi, math.pi)
        delta = rng.uniform(-math.pi + 0.1, -0.1)
        if abs(math.sin(delta)) > 0.1:
            out.append((q_l, q_l + delta))
    return np.array(out)


def general_geometry_value() -> FiveBarGeometry:
    """A five-bar with every asymmetry: motors apart, four unequal links, gravity in plane."""
    return FiveBarGeometry(
        0.1,
        Link(0.15, 0.5, 0.07, 0.002),
        Link(0.22, 0.3, 0.1, 0.003),
        Link(0.17, 0.6, 0.08, 0.002),
        Link(0.2, 0.35, 0.09, 0.004),
        gravity=(0.0, -9.81, 0.0),
    )


BACKENDS = tuple(pinfivebar.backends.REGISTRY)  # the package's one registry

#: What ``PINFIVEBAR_BACKEND`` holds during a test that did not ask for the ``backend``
#: fixture. It is not a backend name, so loading a robot with the default ``"auto"`` there
#: raises: a test that uses a backend without the fixture fails loudly instead of running on
#: one backend only.
NO_BACKEND = "none-this-test-did-not-request-the-backend-fixture"


@pytest.fixture(scope="session", params=BACKENDS)
def backend(request) -> str:
    """Run the test once per backend: ``load_robot``'s default ``"auto"`` means this one.

    Only tests that use a backend ask for it (directly, through a robot fixture, or with
    ``pytestmark = pytest.mark.usefixtures("backend")``). The environment variable is what
    "auto" reads (:mod:`pinfivebar.backends`), so robots loaded anywhere -- in tests, in the
    library, in subprocesses -- use the backend of the test. If the compiled backend was
    not built, its half of these tests fails.
    """
    saved = os.environ.get("PINFIVEBAR_BACKEND")
    os.environ["PINFIVEBAR_BACKEND"] = request.param
    os.environ.pop("PINFIVEBAR_PURE_PYTHON", None)
    yield request.param
    if saved is None:
        os.environ.pop("PINFIVEBAR_BACKEND", None)
    else:
        os.environ["PINFIVEBAR_BACKEND"] = saved


@pytest.fixture(autouse=True)
def _backend_guard(request, monkeypatch) -> None:
    """In a test without the ``backend`` fixture, "auto" is no backend (see NO_BACKEND)."""
    if "backend" not in request.fixturenames:
        monkeypatch.setenv("PINFIVEBAR_BACKEND", NO_BACKEND)
        monkeypatch.delenv("PINFIVEBAR_PURE_PYTHON", raising=False)


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh seeded generator per test."""
    return np.random.default_rng(42)


@pytest.fixture(scope="session")
def tutorial_urdf() -> Path:
    """The committed robots/fivebar.urdf (with robots/fivebar.yaml beside it)."""
    return TUTORIAL_URDF


@pytest.fixture(scope="session")
def tutorial_robot(tutorial_urdf, backend) -> pinfivebar.Robot:
    """The tutorial's parallelogram, loaded from the committed robots/fivebar.urdf."""
    robot = pinfivebar.load_robot(tutorial_urdf)
    assert robot.backend == backend
    return robot


@pytest.fixture(scope="session")
def tutorial_model() -> TutorialModel:
    """The tutorial's handwritten model (alpha, beta, gamma)."""
    return TutorialModel()


@pytest.fixture(scope="session")
def tutorial_reference() -> PlanarFiveBar:
    """Closed-form geometry of the tutorial robot."""
    return PlanarFiveBar(FiveBarGeometry.tutorial())


@pytest.fixture(scope="session")
def general_geometry() -> FiveBarGeometry:
    """The general five-bar's geometry."""
    return general_geometry_value()


@pytest.fixture(scope="session")
def general_urdf(tmp_path_factory, general_geometry) -> Path:
    """The general five-bar written to a temporary directory (URDF + sidecar)."""
    return general_geometry.write_urdf(tmp_path_factory.mktemp("general") / "general.urdf")


@pytest.fixture(scope="session")
def general_robot(general_urdf, backend) -> pinfivebar.Robot:
    """The general five-bar loaded from its file."""
    robot = pinfivebar.load_robot(general_urdf)
    assert robot.backend == backend
    return robot


@pytest.fixture(scope="session")
def general_reference(general_geometry) -> PlanarFiveBar:
    """Closed-form geometry of the general five-bar."""
    return PlanarFiveBar(general_geometry)


@pytest.fixture(scope="session")
def robots(tutorial_robot, general_robot, tutorial_reference, general_reference):
    """Both robots with their closed-form references and samplers, by name."""
    return {
        "tutorial": (tutorial_robot, tutorial_reference, sample_tutorial),
        "general": (general_robot, general_reference, general_reference.sample),
    }


@pytest.fixture(scope="session")
def planar_fivebar() -> type[PlanarFiveBar]:
    """The closed-form reference class, to build references of other geometries."""
    return PlanarFiveBar


@pytest.fixture(scope="session")
def tutorial_sampler():
    """The tutorial sampler ``(rng, n) -> (n, 2)`` of well-conditioned configurations."""
    return sample_tutorial
