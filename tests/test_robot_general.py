"""Dynamics of random five-bars against a derivation written here without Pinocchio.

For random geometries, in-plane gravity directions and both assembly modes, the
reference builds the energies from the closed-form geometry (elbows on circles around
the motors, endpoint at the intersection of the distal circles, link centres of mass
and orientations) and differentiates them numerically with fourth-order central
differences:

- ``H = sum_i m_i Jc_i^T Jc_i + I_i Jw_i^T Jw_i`` with ``Jc`` the Jacobian of a link's
  centre of mass and ``Jw`` that of its angle (from its unit vector ``u``:
  ``Jw = u x du/dq``), i.e. ``T = 1/2 v^T H v``;
- Coriolis and centrifugal torques ``c_i = sum_jk Gamma_ijk v_j v_k`` with the
  Christoffel symbols ``Gamma_ijk = (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) / 2`` of
  differences of that H;
- gravity torques ``g = dU/dq`` with ``U = -sum_i m_i g . c_i``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pinfivebar import FiveBarGeometry, GeometryError, Link, Robot

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

#: Tolerance on max |pinfivebar - reference| / max |reference| (finite differences).
RELATIVE_TOLERANCE = 1e-6


def unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


class Reference:
    """Closed-form five-bar energies: no Pinocchio, no pinfivebar code."""

    def __init__(self, g: FiveBarGeometry, assembly: str):
        h = g.base_separation / 2.0
        self.motors = (np.array([-h, 0.0]), np.array([h, 0.0]))
        self.proximal = (g.proximal_left, g.proximal_right)
        self.distal = (g.distal_left, g.distal_right)
        self.links = (g.proximal_left, g.distal_left, g.proximal_right, g.distal_right)
        self.gravity = np.asarray(g.gravity[:2])  # the z component does no work in the plane
        self.sign = 1.0 if assembly == "+" else -1.0

    def poses(self, q) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Centres of mass [m] and unit vectors of the four links, in self.links order."""
        el, er = (a + link.length * unit(t)
                  for a, link, t in zip(self.motors, self.proximal, q, strict=True))
        r1, r2 = self.distal[0].length, self.distal[1].length
        gap = er - el
        d = float(np.linalg.norm(gap))
        cos_t = (r1**2 + d**2 - r2**2) / (2 * r1 * d)
        p = el + r1 * unit(math.atan2(gap[1], gap[0]) + self.sign * math.acos(cos_t))
        coms, units = [], []
        for a, e, prox, dist, t in zip(self.motors, (el, er), self.proximal, self.distal, q,
                                       strict=True):
            u_prox = unit(t)
            u_dist = (p - e) / dist.length
            coms += [a + prox.com_distance * u_prox, e + dist.com_distance * u_dist]
            units += [u_prox, u_dist]
        return coms, units

    def endpoint(self, q) -> np.ndarray:
        coms, units = self.poses(q)
        el = self.motors[0] + self.proximal[0].length * units[0]
        return el + self.distal[0].length * units[1]

    def mass_matrix(self, q, h=1e-4) -> np.ndarray:
        def flat(x):
            coms, units = self.poses(x)
            return np.concatenate(coms + units)

        jac = derivative(flat, q, h)  # (16, 2)
        out = np.zeros((2, 2))
        for i, link in enumerate(self.links):
            jc = jac[2 * i:2 * i + 2]
            u = self.poses(q)[1][i]
            du = jac[8 + 2 * i:8 + 2 * i + 2]
            jw = u[0] * du[1] - u[1] * du[0]  # d(angle)/dq = u x du/dq, shape (2,)
            out += link.mass * jc.T @ jc + link.inertia * np.outer(jw, jw)
        return out

    def coriolis(self, q, v, h=3e-4) -> np.ndarray:
        dh = derivative(lambda x: self.mass_matrix(x).ravel(), q, h).reshape(2, 2, 2)
        # dh[i, j, k] = dH_ij / dq_k;  gamma[i, j, k] = (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) / 2
        gamma = 0.5 * (dh + np.einsum("ikj->ijk", dh) - np.einsum("jki->ijk", dh))
        return np.einsum("ijk,j,k->i", gamma, v, v)

    def potential(self, q) -> float:
        coms, _ = self.poses(q)
        return -sum(link.mass * float(self.gravity @ c)
                    for link, c in zip(self.links, coms, strict=True))

    def gravity_torques(self, q, h=1e-4) -> np.ndarray:
        return derivative(lambda x: np.array([self.potential(x)]), q, h)[0]

    def conditioning(self, q) -> float:
        """Smallest |sin| of the elbow angles and of the angle between distal links."""
        try:
            _, units = self.poses(q)
        except ValueError:  # acos out of range: the loop does not close
            return -1.0
        return min(abs(cross(units[0], units[1])), abs(cross(units[2], units[3])),
                   abs(cross(units[1], units[3])))


def derivative(f, x, h) -> np.ndarray:
    """Fourth-order central differences of f at x: shape f(x).shape + (len(x),)."""
    cols = []
    for k in range(len(x)):
        e = np.zeros(len(x))
        e[k] = h
        cols.append((-f(x + 2 * e) + 8 * f(x + e) - 8 * f(x - e) + f(x - 2 * e)) / (12 * h))
    return np.stack(cols, axis=-1)


def test_christoffel_indices():
    """The index gymnastics above against a direct triple loop on a random dH."""
    rng = np.random.default_rng(0)
    dh = rng.normal(size=(2, 2, 2))
    dh = dh + dh.transpose(1, 0, 2)  # H symmetric
    ref = Reference(FiveBarGeometry.tutorial(), "+")
    ref.mass_matrix = lambda x: np.einsum("ijk,k->ij", dh, x)  # H linear in q: dH = dh
    v = rng.normal(size=2)
    expected = np.zeros(2)
    for i in range(2):
        for j in range(2):
            for k in range(2):
                expected[i] += 0.5 * (dh[i, j, k] + dh[i, k, j] - dh[j, k, i]) * v[j] * v[k]
    np.testing.assert_allclose(ref.coriolis(np.zeros(2), v), expected, rtol=1e-9)


def random_geometry(rng) -> FiveBarGeometry:
    angle = rng.uniform(-math.pi, math.pi)
    gravity = (9.81 * math.cos(angle), 9.81 * math.sin(angle), rng.uniform(-3.0, 3.0))

    def link() -> Link:
        length = rng.uniform(0.08, 0.3)
        return Link(length, rng.uniform(0.1, 1.5), rng.uniform(-0.3, 1.0) * length,
                    rng.uniform(1e-4, 1e-2))

    while True:
        try:
            return FiveBarGeometry(rng.uniform(0.0, 0.25), link(), link(), link(), link(),
                                   gravity=gravity)
        except GeometryError:
            continue


def robot_of(g: FiveBarGeometry) -> Robot:
    model = pin.buildModelFromXML(g.urdf_string())
    model.gravity = pin.Motion(np.asarray(g.gravity), np.zeros(3))
    return Robot(model, ("motor_left", "motor_right"), ("tip_left", "tip_right"))


def relative(a, b) -> float:
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


def sample(ref: Reference, rng, conditioning=0.15) -> np.ndarray:
    while True:
        q = rng.uniform(-math.pi, math.pi, 2)
        if ref.conditioning(q) > conditioning:
            return q


def working_mode(ref: Reference, q) -> str:
    p = ref.endpoint(q)
    signs = []
    for a, link, t in zip(ref.motors, ref.proximal, q, strict=True):
        e = a + link.length * unit(t)
        signs.append("+" if cross(p - a, e - a) > 0 else "-")
    return "".join(signs)


def measure_agreement(n_geometries: int = 8, per_mode: int = 2, seed: int = 42) -> dict:
    """Largest relative differences between the robot and the reference, by term."""
    rng = np.random.default_rng(seed)
    worst = {"mass_matrix": 0.0, "coriolis": 0.0, "gravity": 0.0, "bias": 0.0,
             "endpoint [m]": 0.0}
    modes_seen = set()
    for _ in range(n_geometries):
        g = random_geometry(rng)
        base = robot_of(g)
        for assembly in ("+", "-"):
            ref = Reference(g, assembly)
            for _ in range(per_mode):
                q = sample(ref, rng)
                robot = base.with_modes(working_mode(ref, q), assembly)
                modes_seen.add((robot.working_mode, assembly))
                v = rng.normal(size=2) * 3.0
                h_ref = ref.mass_matrix(q)
                c_ref = ref.coriolis(q, v)
                g_ref = ref.gravity_torques(q)
                worst["mass_matrix"] = max(worst["mass_matrix"],
                                           relative(robot.mass_matrix(q), h_ref))
                worst["coriolis"] = max(worst["coriolis"],
                                        relative(robot.coriolis_forces(q, v), c_ref))
                worst["gravity"] = max(worst["gravity"], relative(robot.gravity_forces(q), g_ref))
                worst["bias"] = max(worst["bias"],
                                    relative(robot.bias_forces(q, v), c_ref + g_ref))
                worst["endpoint [m]"] = max(worst["endpoint [m]"], float(
                    np.abs(robot.endpoint(q) - ref.endpoint(q)).max()))
                # the robot's IK in this mode finds the same configuration
                q_ik = robot.inverse_kinematics(ref.endpoint(q))
                np.testing.assert_allclose(np.angle(np.exp(1j * (q_ik - q))), 0.0, atol=1e-9)
    worst["modes"] = modes_seen
    return worst


def test_dynamics_match_energy_derivation():
    worst = measure_agreement()
    assert len(worst.pop("modes")) >= 6  # most (working, assembly) combinations sampled
    assert worst.pop("endpoint [m]") < 1e-12
    for term, value in worst.items():
        assert value < RELATIVE_TOLERANCE, f"{term}: relative difference {value:.3g}"


@pytest.mark.parametrize("assembly", ["+", "-"])
def test_vertical_gravity_is_gradient_of_potential(assembly, tmp_path):
    """FiveBarGeometry.vertical(): U = sum m 9.81 y_com from the closed-form geometry."""
    import pinfivebar

    g = FiveBarGeometry.vertical()
    assert g.gravity == (0.0, -9.81, 0.0)
    robot = pinfivebar.load_robot(g.write_urdf(tmp_path / "vertical.urdf"),
                                  assembly_mode=assembly)
    ref = Reference(g, assembly)
    rng = np.random.default_rng(7)

    def potential(q):
        coms, _ = ref.poses(q)
        return sum(link.mass * 9.81 * c[1] for link, c in zip(ref.links, coms, strict=True))

    for _ in range(10):
        q = sample(ref, rng)
        expected = derivative(lambda x: np.array([potential(x)]), q, 1e-4)[0]
        np.testing.assert_allclose(robot.gravity_forces(q), expected, rtol=1e-8,
                                   atol=1e-9 * np.abs(expected).max())
        # at rest the bias is gravity alone
        np.testing.assert_allclose(robot.bias_forces(q, np.zeros(2)), expected, rtol=1e-8,
                                   atol=1e-9 * np.abs(expected).max())
