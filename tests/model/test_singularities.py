"""Type 1 and type 2 singularity measures against closed-form geometry written here.

References: the tutorial's det J = l^2 sin(q_R - q_L); for any five-bar, the sines of
the elbow angles and of the angle between the distal links computed from positions;
the condition number of a finite-difference Jacobian of the closed-form endpoint; and
singular configurations built here (a stretched leg, aligned distal links).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, InvalidInputError, Link, SingularityError, WorkspaceError
from pinfivebar.robot.singularities import check_path, is_singular, singularity_measures

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot


def unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


class Planar:
    """Closed-form five-bar: motors at (-/+ d/2, 0), motor angle = proximal angle."""

    def __init__(self, g: FiveBarGeometry, assembly: str = "+"):
        h = g.base_separation / 2.0
        self.a = (np.array([-h, 0.0]), np.array([h, 0.0]))
        self.l1 = (g.proximal_left.length, g.proximal_right.length)
        self.l2 = (g.distal_left.length, g.distal_right.length)
        self.sign = 1.0 if assembly == "+" else -1.0

    def elbows(self, q):
        return tuple(a + l1 * unit(t) for a, l1, t in zip(self.a, self.l1, q, strict=True))

    def endpoint(self, q):
        el, er = self.elbows(q)
        d = float(np.linalg.norm(er - el))
        r1, r2 = self.l2
        cos_t = (r1**2 + d**2 - r2**2) / (2 * r1 * d)
        if abs(cos_t) >= 1.0:
            return None
        gap = er - el
        return el + r1 * unit(math.atan2(gap[1], gap[0]) + self.sign * math.acos(cos_t))

    def measures(self, q):
        """(s_L, s_R, type2) from positions: sines of the elbow and distal angles."""
        p = self.endpoint(q)
        el, er = self.elbows(q)
        s = [cross(p - a, e - a) / (l1 * l2)
             for a, e, l1, l2 in zip(self.a, (el, er), self.l1, self.l2, strict=True)]
        return s[0], s[1], cross(p - el, p - er) / (self.l2[0] * self.l2[1])

    def jacobian(self, q, h=1e-6):
        cols = []
        for k in range(2):
            dq = np.zeros(2)
            dq[k] = h
            cols.append((self.endpoint(q + dq) - self.endpoint(q - dq)) / (2 * h))
        return np.array(cols).T


def load(g: FiveBarGeometry, tmp_path, **modes) -> pinfivebar.Robot:
    return pinfivebar.load_robot(g.write_urdf(tmp_path / f"{g.name}.urdf"), **modes)


GENERAL = FiveBarGeometry(0.1, Link(0.15, 0.5, 0.07, 0.002), Link(0.22, 0.3, 0.1, 0.003),
                          Link(0.17, 0.6, 0.08, 0.002), Link(0.2, 0.35, 0.09, 0.004),
                          name="general")


def test_tutorial_measures_match_det_j(tmp_path, rng):
    robot = load(FiveBarGeometry.tutorial(), tmp_path)
    l = 0.2
    for _ in range(20):
        q_l = rng.uniform(-math.pi, math.pi)
        q = np.array([q_l, q_l - rng.uniform(0.2, math.pi - 0.2)])  # q_L > q_R: "+-", "+"
        d = q[1] - q[0]
        m = singularity_measures(robot, q)
        assert np.linalg.det(robot.jacobian(q)) == pytest.approx(l**2 * math.sin(d), abs=1e-14)
        # parallelogram: s_L = sin(q_L - q_R), s_R = sin(q_R - q_L), type2 = sin(q_L - q_R)
        np.testing.assert_allclose(m.legs, [-math.sin(d), math.sin(d)], atol=1e-12)
        assert m.type2 == pytest.approx(-math.sin(d), abs=1e-12)
        assert m.type1 == pytest.approx(abs(math.sin(d)), abs=1e-12)
        # det J = l^2 s_L s_R / type2
        assert l**2 * m.legs[0] * m.legs[1] / m.type2 == pytest.approx(l**2 * math.sin(d),
                                                                       abs=1e-14)
        # J = l [e_perp(q_L), e_perp(q_R)]: singular values l sqrt(1 +- |cos d|)
        expected = math.sqrt((1 + abs(math.cos(d))) / (1 - abs(math.cos(d))))
        assert m.condition_number == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("assembly", ["+", "-"])
def test_general_measures_match_closed_form(tmp_path, rng, assembly):
    ref = Planar(GENERAL, assembly)
    checked = 0
    for working in ("+-", "-+", "++", "--"):
        robot = load(GENERAL, tmp_path, working_mode=working, assembly_mode=assembly)
        found = 0
        for _ in range(4000):
            if found == 6:
                break
            q = rng.uniform(-math.pi, math.pi, 2)
            if ref.endpoint(q) is None:
                continue
            s_l, s_r, type2 = ref.measures(q)
            if min(abs(s_l), abs(s_r), abs(type2)) < 0.1:
                continue
            if ("+" if s_l > 0 else "-") + ("+" if s_r > 0 else "-") != working:
                continue
            found += 1
            checked += 1
            m = singularity_measures(robot, q)
            np.testing.assert_allclose(m.legs, [s_l, s_r], atol=1e-10)
            assert m.type2 == pytest.approx(type2, abs=1e-10)
            assert m.type1 == pytest.approx(min(abs(s_l), abs(s_r)), abs=1e-10)
            # the signs are the modes
            assert np.sign(m.type2) == (1 if assembly == "+" else -1)
            assert m.condition_number == pytest.approx(np.linalg.cond(ref.jacobian(q)),
                                                       rel=1e-6)
            # det J = l1L l1R s_L s_R / type2 (motor axes along +z)
            det = GENERAL.proximal_left.length * GENERAL.proximal_right.length * s_l * s_r / type2
            assert np.linalg.det(robot.jacobian(q)) == pytest.approx(det, rel=1e-9)
            assert not is_singular(robot, q, tol=0.05)
    assert checked == 24


def right_leg_angle(ref: Planar, p, sign: float) -> float:
    """Right proximal angle that puts the right distal tip at p (elbow side ``sign``)."""
    a, l1, l2 = ref.a[1], ref.l1[1], ref.l2[1]
    d = p - a
    rho = float(np.linalg.norm(d))
    return math.atan2(d[1], d[0]) + sign * math.acos((l1**2 + rho**2 - l2**2) / (2 * l1 * rho))


def test_stretched_leg_is_a_type1_singularity(tmp_path):
    ref = Planar(GENERAL)
    # left leg stretched towards angle alpha: P = A_L + (l1 + l2) e(alpha), q_L = alpha
    alpha = 1.2
    p = ref.a[0] + (ref.l1[0] + ref.l2[0]) * unit(alpha)
    q = np.array([alpha, right_leg_angle(ref, p, -1.0)])
    el, er = ref.elbows(q)
    assembly = "+" if cross(er - el, p - el) > 0 else "-"
    robot = load(GENERAL, tmp_path, assembly_mode=assembly)
    np.testing.assert_allclose(robot.endpoint(q), p, atol=1e-12)
    m = singularity_measures(robot, q)
    assert abs(m.legs[0]) < 1e-7 and abs(m.legs[1]) > 0.1
    assert m.type1 < 1e-7 and abs(m.type2) > 0.1
    assert m.condition_number > 1e6
    assert is_singular(robot, q)
    # with the elbow bent by beta, the measure is sin(beta)
    beta = 0.05
    p2 = ref.a[0] + ref.l1[0] * unit(alpha) + ref.l2[0] * unit(alpha - beta)
    q2 = np.array([alpha, right_leg_angle(ref, p2, -1.0)])
    m2 = singularity_measures(robot, q2)
    assert abs(m2.legs[0]) == pytest.approx(math.sin(beta), abs=1e-10)


def test_aligned_distal_links_approach_a_type2_singularity(tmp_path):
    ref = Planar(GENERAL)
    # elbows (1 + eps)|l2L - l2R| apart: the distal links are nearly folded onto each other
    for eps in (1e-2, 1e-4, 1e-6):
        q_l = 1.4
        el = ref.elbows([q_l, 0.0])[0]
        target = (1.0 + eps) * abs(ref.l2[0] - ref.l2[1])
        # right elbow on its circle around A_R at distance `target` from el
        a_r, l1r = ref.a[1], ref.l1[1]
        d = float(np.linalg.norm(a_r - el))
        cos_t = (l1r**2 + d**2 - target**2) / (2 * l1r * d)
        base = math.atan2(el[1] - a_r[1], el[0] - a_r[0])
        q = np.array([q_l, base - math.acos(cos_t)])
        s_l, s_r, type2 = ref.measures(q)
        robot = load(GENERAL, tmp_path, working_mode=("+" if s_l > 0 else "-")
                     + ("+" if s_r > 0 else "-"))
        m = singularity_measures(robot, q)
        assert m.type2 == pytest.approx(type2, abs=1e-9)
        # law of cosines at P: |type2| = sin(gamma) ~ |l2L - l2R| sqrt(2 eps / (l2L l2R))
        expected = abs(ref.l2[0] - ref.l2[1]) * math.sqrt(2 * eps / (ref.l2[0] * ref.l2[1]))
        assert abs(m.type2) == pytest.approx(expected, rel=0.02)
        assert abs(s_l) > 0.1 and abs(s_r) > 0.1
        assert m.condition_number > 0.01 / abs(m.type2)
        assert is_singular(robot, q, tol=2 * expected)
        assert not is_singular(robot, q, tol=expected / 2)


def stretched_type2_poses(g: FiveBarGeometry, n: int, rng) -> np.ndarray:
    """n motor angles [rad] at which the distal links are aligned, stretched across P.

    The left elbow is anywhere on its circle; the right elbow is where the circle of
    radius l1_R around the right motor meets the circle of radius l2_L + l2_R around
    the left elbow (so P, at l2_L from E_L on the segment, is on both distal circles).
    """
    ref = Planar(g)
    a_r, l1r = ref.a[1], ref.l1[1]
    reach = ref.l2[0] + ref.l2[1]
    out = []
    while len(out) < n:
        el = ref.elbows([rng.uniform(-math.pi, math.pi), 0.0])[0]
        gap = el - a_r
        d = float(np.linalg.norm(gap))
        cos_t = (l1r**2 + d**2 - reach**2) / (2 * l1r * d)
        if abs(cos_t) < 0.99:  # away from a right leg that is also stretched or folded
            q_l = math.atan2(el[1] - ref.a[0][1], el[0] - ref.a[0][0])
            side = rng.choice([-1.0, 1.0])
            out.append((q_l, math.atan2(gap[1], gap[0]) + side * math.acos(cos_t)))
    return np.array(out)


@pytest.mark.parametrize("scale", [1.0, 1000.0])
def test_every_exact_type2_pose_raises_and_poses_1e_3_rad_away_do_not(tmp_path, rng, scale):
    """200 DexTAR-like poses with aligned distal links (built here): mass_matrix and
    jacobian all raise SingularityError (12 of 200 used to return entries ~1e12 / ~1e6:
    the loop's fold turns a round-off of q into a sine of ~4e-8). 1e-3 rad of the left
    motor towards the workspace, the loop closes with a sine >= ~1e-3 and nothing
    raises. The same at 1000 x the size: the test is relative to the link lengths."""
    base = FiveBarGeometry.dextar()
    g = FiveBarGeometry(
        base.base_separation * scale, *(Link(k.length * scale, k.mass, k.com_distance * scale,
                                             k.inertia * scale**2)
                                        for k in (base.proximal_left, base.distal_left,
                                                  base.proximal_right, base.distal_right)),
        name="dextar_like")
    ref = Planar(g)
    robot = load(g, tmp_path)
    for q in stretched_type2_poses(g, 200, rng):
        el, er = ref.elbows(q)
        assert np.linalg.norm(er - el) == pytest.approx(ref.l2[0] + ref.l2[1], rel=1e-14)
        for method in (robot.mass_matrix, robot.jacobian):
            with pytest.raises(SingularityError, match=r"parallel \(type 2\) singularity") as info:
                method(q)
            assert info.value.kind == "type 2"
        # the left elbow moved 1e-3 rad towards the right one: the loop closes again
        near = next(q + [dq, 0.0] for dq in (1e-3, -1e-3)
                    if np.linalg.norm(np.subtract(*ref.elbows(q + [dq, 0.0])))
                    < ref.l2[0] + ref.l2[1])
        sine = abs(ref.measures(near)[2])
        assert sine > 3e-4
        h = robot.mass_matrix(near)
        j = robot.jacobian(near)
        assert np.all(np.isfinite(h)) and np.all(np.isfinite(j))
        np.testing.assert_allclose(robot.endpoint(near), ref.endpoint(near), atol=1e-12 * scale)


# ---------------------------------------------------------------- paths
def dextar_axis_path(y0: float, y1: float, n: int):
    t = np.linspace(0.0, 1.0, n)
    return t, np.stack([np.zeros(n), y0 + (y1 - y0) * t], axis=1)


def test_check_path_accepts_a_safe_path(tmp_path):
    robot = load(FiveBarGeometry.dextar(), tmp_path)
    t = np.linspace(0.0, 2.0, 60)
    x = np.stack([0.1 * np.sin(t), 0.27 + 0.03 * np.cos(t)], axis=1)
    out = check_path(robot, t, x)
    for i in (0, 17, 59):
        np.testing.assert_allclose(robot.endpoint(out.q[i]), x[i], atol=1e-12)
        m = singularity_measures(robot, out.q[i])
        assert (out.type1[i], out.type2[i]) == pytest.approx((m.type1, m.type2), abs=1e-14)
    assert out.type1.min() > 0.01 and out.type2.min() > 0.01


def test_check_path_stops_before_the_type2_curve(tmp_path):
    """DexTAR on its axis: distal links horizontal at y* = sqrt(l1^2 - (l2 - d/2)^2)."""
    g = FiveBarGeometry.dextar()
    robot = load(g, tmp_path)
    l1, l2, d = 0.2, 0.2, g.base_separation
    y_star = math.sqrt(l1**2 - (l2 - d / 2) ** 2)
    t, x = dextar_axis_path(0.25, 0.0, 401)
    t_star = (0.25 - y_star) / 0.25
    tol = 0.01
    with pytest.raises(SingularityError) as info:
        check_path(robot, t, x, tol=tol)
    err = info.value
    assert err.kind == "type 2"
    assert err.time < t_star and t_star - err.time < 0.01
    i = int(np.searchsorted(t, err.time))
    assert re.match(
        rf"the path comes within 0\.01 of a type 2 \(parallel\) singularity at t = "
        rf"{t[i]:.6g} s, endpoint \(0, {x[i, 1]:.6g}\) m: \|type2\| = ", str(err))
    assert abs(err.measure) < tol
    assert abs(singularity_measures(robot, robot.inverse_kinematics(x[i - 1])).type2) >= tol


def test_check_path_stops_before_a_stretched_leg(tmp_path):
    g = FiveBarGeometry.dextar()
    robot = load(g, tmp_path)
    y_star = math.sqrt(0.4**2 - (g.base_separation / 2) ** 2)  # |P - A| = l1 + l2
    t, x = dextar_axis_path(0.25, 0.45, 401)
    # near a stretched leg the elbow sine falls like the square root of the distance
    with pytest.raises(SingularityError, match=r"type 1 \(serial\) singularity at t = ") as info:
        check_path(robot, t, x, tol=0.1)
    assert info.value.kind == "type 1"
    t_star = (y_star - 0.25) / 0.2
    assert info.value.time < t_star and t_star - info.value.time < 0.01


def test_check_path_reports_leaving_the_workspace(tmp_path):
    robot = load(FiveBarGeometry.dextar(), tmp_path)
    t, x = dextar_axis_path(0.25, 0.45, 3)  # samples 0.25, 0.35, 0.45: the last is out
    with pytest.raises(WorkspaceError, match=re.escape(
            "the path leaves the workspace at t = 1 s, endpoint (0, 0.45) m: endpoint "
            "[0.0, 0.45] m is outside the workspace")) as info:
        check_path(robot, t, x)
    assert info.value.time == 1.0
    np.testing.assert_array_equal(info.value.point, [0.0, 0.45])
    # jumping over the type 2 curve lands in the other assembly mode: out of this workspace
    t, x = dextar_axis_path(0.25, 0.05, 2)
    with pytest.raises(WorkspaceError, match="reached only in assembly mode '-'"):
        check_path(robot, t, x)


def test_bad_arguments(tmp_path):
    robot = load(FiveBarGeometry.dextar(), tmp_path)
    with pytest.raises(InvalidInputError, match=re.escape(
            "t must have shape (N,) and x shape (N, 2); got t (3,) and x (2, 2)")):
        check_path(robot, np.zeros(3), np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match=r"tol must be > 0, got -1\.0"):
        is_singular(robot, [1.0, 0.5], tol=-1.0)
