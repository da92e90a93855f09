"""The planar legs (``pinfivebar.model.legs``) against the tests' own closed-form five-bar.

The reference is :class:`conftest.PlanarFiveBar`, written for the tests from the
geometry alone (elbows on circles, endpoint where the distal circles meet).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinfivebar import ClosureError, FiveBarGeometry, Link, SingularityError, WorkspaceError
from pinfivebar.model import Legs
from pinfivebar.model.legs import ARRAYS, side

GEOMETRIES = {
    "tutorial": FiveBarGeometry.tutorial(),
    "dextar": FiveBarGeometry.dextar(),
    "general": FiveBarGeometry(0.1, Link(0.15, 0.5, 0.07, 0.002), Link(0.22, 0.3, 0.1, 0.003),
                               Link(0.17, 0.6, 0.08, 0.002), Link(0.2, 0.35, 0.09, 0.004)),
}


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
@pytest.mark.parametrize("sigma", [1.0, -1.0])
def test_meet_is_the_intersection_of_the_distal_circles(name, sigma, planar_fivebar, rng):
    """Floats and arrays give the reference's elbows and endpoint in both assembly modes."""
    geometry = GEOMETRIES[name]
    legs = Legs.from_geometry(geometry)
    ref = planar_fivebar(geometry, assembly_sign=sigma)
    qs = ref.sample(rng, 50)
    for q in qs:
        p, el, er = legs.meet(q[0], q[1], sigma, 1e-12)
        np.testing.assert_allclose(p, ref.endpoint(q), atol=1e-14)
        np.testing.assert_allclose([el, er], ref.elbows(q), atol=1e-15)
        assert math.copysign(1.0, side(el, er, p)) == sigma
    elbows = legs.elbows(qs, ARRAYS)
    np.testing.assert_allclose(np.stack(elbows[0], 1), [ref.elbows(q)[0] for q in qs],
                               atol=1e-15)


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
def test_inverse_undoes_meet(name, planar_fivebar, rng):
    """Closed-form inverse kinematics in the working mode of the sample gives its angles."""
    geometry = GEOMETRIES[name]
    legs = Legs.from_geometry(geometry)
    ref = planar_fivebar(geometry)
    for q in ref.sample(rng, 50):
        mode = ref.working_mode(q)
        signs = tuple(1.0 if s == "+" else -1.0 for s in mode)
        p = ref.endpoint(q)
        (q_left, q_right), _ = legs.inverse(p, signs)
        np.testing.assert_allclose(np.angle(np.exp(1j * (np.array([q_left, q_right]) - q))),
                                   0.0, atol=1e-10)


def test_what_cannot_close_or_reach_is_refused(planar_fivebar, rng):
    """Elbows too far apart, coincident elbows with equal distal links, an endpoint out of
    reach: each gets the package's error with the numbers in the message."""
    general = Legs.from_geometry(GEOMETRIES["general"])
    ref = planar_fivebar(GEOMETRIES["general"])
    apart = next(q for q in rng.uniform(-math.pi, math.pi, (1000, 2)) if ref.endpoint(q) is None)
    with pytest.raises(ClosureError, match="the loop cannot close at q = .* the distal links "
                                           r"\(0.22 m, 0.2 m\) meet only between 0.02 and 0.42 m"):
        general.meet(apart[0], apart[1], 1.0, 1e-12)
    legs = Legs.from_geometry(GEOMETRIES["tutorial"])
    with pytest.raises(SingularityError, match="parallel \\(type 2\\) singularity"):
        legs.meet(0.5, 0.5, 1.0, 1e-12)
    with pytest.raises(WorkspaceError, match="is 1 m from the left motor at \\[-?0.0, 0.0\\] m, "
                                             "which reaches only between 0 and 0.4 m"):
        legs.inverse((1.0, 0.0), (1.0, -1.0))


def test_robot_legs_are_read_off_the_model(tutorial_robot):
    """Robot.legs of the loaded tutorial URDF equal the legs of its geometry."""
    assert tutorial_robot.legs == Legs.from_geometry(FiveBarGeometry.tutorial())
    with pytest.raises(AttributeError):
        tutorial_robot.legs = None


@pytest.mark.parametrize("name", ["tutorial", "general"])
@pytest.mark.parametrize("mode", ["+", "-"])
def test_distal_cross_is_the_side_of_the_closed_tree(name, mode, robots, rng):
    """sin(phi_R - phi_L) from the tree's motor and passive angles (closed by Newton on the
    Pinocchio model) is the closed-form reference's (E_R - E_L) x (P - E_L) / (l_L l_R),
    and has the sign of the assembly mode; floats and arrays agree."""
    base, ref, sample = robots[name]
    robot = base.with_modes(assembly_mode=mode)
    legs = robot.legs
    qs = sample(rng, 30)
    q_full = np.array([robot.full_configuration(q) for q in qs])
    q_m, q_p = q_full[:, robot.motor_v_idx], q_full[:, robot.passive_v_idx]
    cross = legs.distal_cross(q_m, q_p, ARRAYS)
    sigma = 1.0 if mode == "+" else -1.0
    for q, c, qm, qp in zip(qs, cross, q_m, q_p, strict=True):
        el, er = ref.elbows(q)
        p = robot.endpoint(q)
        expected = side(el, er, p) / (legs.left.distal * legs.right.distal)
        assert c == pytest.approx(expected, abs=1e-12)
        assert math.copysign(1.0, c) == sigma
        assert legs.distal_cross(qm.tolist(), qp.tolist()) == pytest.approx(c, abs=1e-15)
