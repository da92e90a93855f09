"""Geometric paths against references written here.

- Central finite differences of the sampled position (the derivatives the path reports).
- The piece ends computed from the via points and radii alone: ``P_i -/+ r u``.
- A quintic blend built here by solving its six boundary conditions as a linear system
  (``numpy.polynomial`` takes its derivatives), not from the module's Hermite basis.
- Arc lengths measured by adaptive quadrature (``scipy.integrate.quad``) and by dense
  polylines of sampled positions, independently of the module's Gauss-Legendre rule.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.integrate import quad, simpson

from pinfivebar.exceptions import InvalidInputError
from pinfivebar.planning import Path
from pinfivebar.planning.path import PathSample

#: Pick-and-place shape: up, across, down [m], its corners blended with 0.01 m.
PICK_PLACE = np.array([(0.0, 0.0), (0.0, 0.025), (0.305, 0.025), (0.305, 0.0)])


def polyline(headings_deg: list[float], lengths: list[float]) -> np.ndarray:
    """Via points from (0, 0) along segments of the given headings [deg] and lengths [m]."""
    angles = np.radians(headings_deg)
    steps = np.array(lengths)[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])


#: Turns of 30, 120 and 160 degrees, then a collinear via point [m].
ZIGZAG = polyline([0.0, 30.0, 150.0, -10.0, -10.0], [0.2, 0.2, 0.3, 0.2, 0.1])


def paths() -> dict[str, tuple[Path, np.ndarray, np.ndarray]]:
    """Test paths: name -> (path, via points, radius at each via point incl. the ends)."""
    cases = {
        "pick_place": (PICK_PLACE, [0.01, 0.01], "task"),
        "zigzag": (ZIGZAG, [0.03, 0.02, 0.04, 0.0], "task"),
        "joint2": (np.array([(0.0, 0.0), (0.8, 0.3), (0.2, 1.1), (1.0, 1.5)]), [0.3, 0.25],
                   "joint"),
        "joint3": (np.array([(0.0, 0.0, 0.0), (0.5, 0.2, -0.3), (0.1, 0.9, 0.4),
                             (0.6, 0.7, 1.0)]), [0.2, 0.3], "joint"),
    }
    out = {}
    for name, (points, blend, space) in cases.items():
        path = Path.through(points, blend=blend, space=space)
        out[name] = (path, points, np.concatenate(([0.0], blend, [0.0])))
    return out


PATHS = paths()


def directions(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions and lengths of the segments."""
    steps = np.diff(points, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    return steps / lengths[:, None], lengths


def expected_pieces(points: np.ndarray, radius: np.ndarray) -> list[tuple[str, np.ndarray,
                                                                         np.ndarray, int]]:
    """Pieces from the via points alone: (kind, first point, last point, via index)."""
    u, lengths = directions(points)
    pieces = []
    for j in range(len(lengths)):
        a = points[j] + radius[j] * u[j]
        b = points[j + 1] - radius[j + 1] * u[j]
        if lengths[j] - radius[j] - radius[j + 1] > 1e-12:
            pieces.append(("line", a, b, j))
        if j + 1 < len(lengths) and radius[j + 1] > 0:
            pieces.append(("blend", b, points[j + 1] + radius[j + 1] * u[j + 1], j + 1))
    return pieces


def left(path: Path, s: float) -> PathSample:
    """The sample an ulp before ``s``: the left limit on the piece that ends at ``s``."""
    return path.sample(np.nextafter(s, -np.inf))


def reference_blend(start, end, u1, u2, length):
    """The quintic B(sigma) with B, B', B'' = (start, L u1, 0) at 0 and (end, L u2, 0) at 1."""
    rows = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                     [1, 1, 1, 1, 1, 1], [0, 1, 2, 3, 4, 5], [0, 0, 2, 6, 12, 20]], float)
    rhs = np.array([start, length * u1, 0 * u1, end, length * u2, 0 * u2])
    coefficients = np.linalg.solve(rows, rhs)
    return [Polynomial(coefficients[:, i]) for i in range(len(start))]


def curvature(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """|x' x x''| / |x'|^3 of a planar curve [1/m]."""
    cross = first[..., 0] * second[..., 1] - first[..., 1] * second[..., 0]
    return np.abs(cross) / np.linalg.norm(first, axis=-1) ** 3


@pytest.mark.parametrize("name", sorted(PATHS))
def test_pieces_meet_where_the_via_points_say(name):
    """Breakpoints carry the points P_i -/+ r u; line lengths are the segments' rest."""
    path, points, radius = PATHS[name]
    pieces = expected_pieces(points, radius)
    breaks = path.breakpoints
    assert len(breaks) == len(pieces) + 1 and breaks[0] == 0.0 and breaks[-1] == path.length
    ends = [pieces[0][1]] + [p[2] for p in pieces]
    np.testing.assert_allclose(path.sample(breaks).position, ends, rtol=0, atol=1e-14)
    for (kind, a, b, _), s0, s1 in zip(pieces, breaks[:-1], breaks[1:], strict=True):
        if kind == "line":
            assert s1 - s0 == pytest.approx(np.linalg.norm(b - a), rel=1e-13)
    np.testing.assert_array_equal(path.start, points[0])
    np.testing.assert_array_equal(path.goal, points[-1])
    assert path.dim == points.shape[1]


@pytest.mark.parametrize("name", sorted(PATHS))
def test_derivatives_match_finite_differences(name, rng):
    """dx/ds and d2x/ds2 against central differences of the position, blends included."""
    path, _, _ = PATHS[name]
    h = 1e-5
    breaks = path.breakpoints
    s = rng.uniform(2 * h, path.length - 2 * h, 4000)
    s = s[np.min(np.abs(s[:, None] - breaks[None, :]), axis=1) > 3 * h]
    inside = path.sample(s)
    ahead, behind = path.sample(s + h).position, path.sample(s - h).position
    first_fd = (ahead - behind) / (2 * h)
    second_fd = (ahead - 2 * inside.position + behind) / h**2
    scale = np.max(np.abs(inside.second))
    assert scale > 1.0  # the sample reaches into the blends
    np.testing.assert_allclose(inside.first, first_fd, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(inside.second, second_fd, rtol=0, atol=1e-3 * scale)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_c2_at_every_breakpoint(name):
    """Position, dx/ds and d2x/ds2 from the left and the right agree at each junction."""
    path, _, _ = PATHS[name]
    assert path.stops.size == 0
    for s in path.breakpoints[1:-1]:
        before, after = left(path, s), path.sample(s)
        np.testing.assert_allclose(before.position, after.position, rtol=0, atol=1e-14)
        np.testing.assert_allclose(before.first, after.first, rtol=0, atol=1e-9)
        np.testing.assert_allclose(before.second, after.second, rtol=0, atol=1e-8)


def test_the_continuity_check_sees_a_corner():
    """Without blends the first derivative jumps at the corners, which are stops."""
    path = Path.through(PICK_PLACE)
    np.testing.assert_allclose(path.stops, [0.025, 0.33])
    np.testing.assert_allclose(path.breakpoints, [0.0, 0.025, 0.33, 0.355])
    for s in path.stops:
        jump = path.sample(s).first - left(path, s).first
        assert np.linalg.norm(jump) == pytest.approx(np.sqrt(2), rel=1e-12)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_speed_and_length(name):
    """|dx/ds| = 1 on lines, near 1 in blends; length = lines + measured blend arc lengths."""
    path, points, radius = PATHS[name]
    pieces = expected_pieces(points, radius)
    breaks = path.breakpoints
    total = 0.0
    for (kind, a, b, _), s0, s1 in zip(pieces, breaks[:-1], breaks[1:], strict=True):
        s = np.linspace(s0, s1, 20001)[:-1]
        sample = path.sample(s)
        speed = np.linalg.norm(sample.first, axis=1)
        if kind == "line":
            np.testing.assert_allclose(speed, 1.0, rtol=0, atol=1e-14)
            np.testing.assert_array_equal(sample.second, 0.0)
            total += np.linalg.norm(b - a)
        else:
            turn = np.degrees(np.arccos(np.clip(sample.first[0] @ left(path, s1).first, -1, 1)))
            assert np.all(np.abs(speed - 1.0) < (0.01 if turn <= 90.0 + 1e-9 else 0.12))
            chain = np.vstack([path.sample(s).position, b])
            total += np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1))
    assert path.length == pytest.approx(total, rel=1e-8)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_blends_are_the_quintic_whose_parameter_length_is_its_arc_length(name, rng):
    """Each blend equals the quintic solved here, and its parameter length is its arc length."""
    path, points, radius = PATHS[name]
    u, _ = directions(points)
    pieces = expected_pieces(points, radius)
    breaks = path.breakpoints
    blends = 0
    for (kind, a, b, i), s0, s1 in zip(pieces, breaks[:-1], breaks[1:], strict=True):
        if kind != "blend":
            continue
        blends += 1
        length = s1 - s0
        poly = reference_blend(a, b, u[i - 1], u[i], length)
        velocity = [p.deriv() for p in poly]
        arc = quad(lambda sigma, v=velocity: np.linalg.norm([d(sigma) for d in v]), 0.0, 1.0,
                   epsabs=0, epsrel=1e-13)[0]
        assert arc == pytest.approx(length, rel=1e-10)
        sigma = rng.uniform(0.0, 1.0, 300)
        sample = path.sample(s0 + sigma * length)
        want = np.array([[p(sigma) for p in poly], [p.deriv()(sigma) / length for p in poly],
                         [p.deriv(2)(sigma) / length**2 for p in poly]])
        scale = np.max(np.abs(want[2]))
        np.testing.assert_allclose(sample.position, want[0].T, rtol=0, atol=1e-13)
        np.testing.assert_allclose(sample.first, want[1].T, rtol=0, atol=1e-11)
        np.testing.assert_allclose(sample.second, want[2].T, rtol=0, atol=1e-11 * scale)
    assert blends == np.count_nonzero(radius)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_blend_stays_near_its_via_point(name):
    """A blend stays within r of its via point, and comes closer to it than r."""
    path, points, radius = PATHS[name]
    pieces = expected_pieces(points, radius)
    breaks = path.breakpoints
    for (kind, _, _, i), s0, s1 in zip(pieces, breaks[:-1], breaks[1:], strict=True):
        if kind == "blend":
            distance = np.linalg.norm(path.sample(np.linspace(s0, s1, 5001)).position
                                      - points[i], axis=1)
            assert distance.max() <= radius[i] * (1 + 1e-12)
            assert distance.min() < 0.95 * radius[i]
            if points.shape[1] == 3:  # the blend lies in the plane of the corner
                u, _ = directions(points)
                normal = np.cross(u[i - 1], u[i])
                offsets = path.sample(np.linspace(s0, s1, 101)).position - points[i]
                np.testing.assert_allclose(offsets @ normal, 0.0, rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", ["pick_place", "zigzag"])
def test_curvature_is_finite_and_vanishes_at_blend_ends(name):
    """Curvature is zero on lines and at both blend ends; in a blend it turns by the corner.

    The curvature integrated over a blend's arc length is the angle between the lines, so
    its mean is about that angle over the blend's length; the peak stays within twice that.
    """
    path, points, radius = PATHS[name]
    u, _ = directions(points)
    pieces = expected_pieces(points, radius)
    breaks = path.breakpoints
    for (kind, _, _, i), s0, s1 in zip(pieces, breaks[:-1], breaks[1:], strict=True):
        s = np.linspace(s0, s1, 4001)
        sample = path.sample(s)
        kappa = curvature(sample.first, sample.second)
        assert np.all(np.isfinite(kappa))
        if kind == "line":
            np.testing.assert_array_equal(kappa, 0.0)
            continue
        ends = [path.sample(s0), left(path, s1)]
        assert [curvature(e.first, e.second) for e in ends] == pytest.approx([0, 0], abs=1e-6)
        turn = np.arccos(np.clip(u[i - 1] @ u[i], -1.0, 1.0))
        speed = np.linalg.norm(sample.first, axis=1)
        assert simpson(kappa * speed, x=s) == pytest.approx(turn, rel=1e-9)
        assert 0.0 < kappa.max() < 2.0 * turn / (s1 - s0)


def test_pick_and_place_has_no_stops_and_a_reversal_has_one():
    """Blended corners need no stop; a turn back without a blend stops at the via point."""
    assert Path.through(PICK_PLACE, blend=0.01).stops.size == 0
    back = Path.through([(0.0, 0.0), (0.0, 0.025), (0.0, 0.0)])
    np.testing.assert_allclose(back.stops, [0.025], rtol=1e-15)
    assert back.length == pytest.approx(0.05)
    np.testing.assert_allclose(back.sample(0.04).position, [0.0, 0.01], atol=1e-15)


def test_collinear_points_are_no_stop():
    """A via point on a straight line needs no blend, with or without one."""
    points = [(0.0, 0.0), (0.1, 0.1), (0.3, 0.3)]
    for blend in (0.0, 0.05):
        path = Path.through(points, blend=blend)
        assert path.stops.size == 0
        assert path.length == pytest.approx(0.3 * np.sqrt(2), rel=1e-12)
        s = np.linspace(0.0, path.length, 101)
        np.testing.assert_allclose(path.sample(s).position, np.outer(s, [1, 1]) / np.sqrt(2),
                                   rtol=0, atol=1e-14)


def test_line_and_sample_shapes():
    """A line is the straight segment; a scalar s gives (n,), an array (N, n), new arrays."""
    path = Path.line([0.1, 0.2, 0.3], [0.4, -0.2, 0.3], space="joint")
    assert path.length == pytest.approx(0.5) and path.dim == 3
    assert path.breakpoints.tolist() == [0.0, path.length] and path.stops.size == 0
    single = path.sample(0.25)
    assert all(a.shape == (3,) for a in single)
    np.testing.assert_allclose(single.position, [0.25, 0.0, 0.3], atol=1e-15)
    np.testing.assert_allclose(single.first, [0.6, -0.8, 0.0], atol=1e-15)
    many = path.sample([0.0, 0.1, 0.5])
    assert all(a.shape == (3, 3) for a in many)
    many.position[0] = 99.0
    assert path.sample(0.0).position[0] == pytest.approx(0.1)
    path.breakpoints[0] = 5.0
    path.start[0] = 5.0
    assert path.breakpoints[0] == 0.0 and path.start[0] == pytest.approx(0.1)
    # s a hair beyond the range (relative 1e-12) is the end point.
    np.testing.assert_allclose(path.sample(0.5 * (1 + 1e-13)).position, [0.4, -0.2, 0.3],
                               atol=1e-15)


def test_points_and_blends_are_read_only_copies():
    """Changing the caller's arrays leaves the path alone; the stored ones cannot change."""
    points = PICK_PLACE.copy()
    blend = np.array([0.01, 0.005])
    path = Path.through(points, blend=blend)
    points[1] = 9.0
    blend[0] = 9.0
    assert path.points[1].tolist() == [0.0, 0.025] and path.blends.tolist() == [0.01, 0.005]
    for array in (path.points, path.blends):
        with pytest.raises(ValueError):
            array[0] = 1.0
    assert Path.through(PICK_PLACE, blend=0.01).blends.tolist() == [0.01, 0.01]


def test_task_space_refuses_three_coordinates_joint_space_takes_them():
    """Task space is the (x, y) plane; joint space takes any number of motors."""
    points = [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0)]
    with pytest.raises(InvalidInputError, match=re.escape("n = 3")):
        Path.through(points)
    assert Path.through(points, space="joint").dim == 3
    assert Path.through([(0.0,), (1.0,)], space="joint").length == 1.0


@pytest.mark.parametrize("points, blend, space, message", [
    ([["a", 1.0], [0.0, 0.0]], 0.0, "task", "'a'"),
    ([(0.0, np.nan), (1.0, 1.0)], 0.0, "task", "nan"),
    ([(0.0, 0.0, np.inf), (1.0, 1.0, 1.0)], 0.0, "joint", "inf"),
    ([(0.0, 0.0)], 0.0, "task", "shape (1, 2)"),
    ([0.0, 1.0], 0.0, "task", "shape (2,)"),
    (np.zeros((2, 0)), 0.0, "joint", "shape (2, 0)"),
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0)], 0.0, "task",
     "via points 1 and 2 are equal ([1.0, 0.0])"),
    (PICK_PLACE, 0.0, "cartesian", "unknown space 'cartesian'; valid spaces: ['task', 'joint']"),
    (PICK_PLACE, 0.0, None, "unknown space None"),
    (PICK_PLACE, -0.01, "task", "blend radius -0.01 at via point 1"),
    (PICK_PLACE, [0.01, np.nan], "task", "blend radius nan at via point 2"),
    (PICK_PLACE, [0.01, np.inf], "task", "blend radius inf at via point 2"),
    (PICK_PLACE, [0.01, 0.01, 0.01], "task",
     "one radius per interior via point (2), got shape (3,)"),
    (PICK_PLACE, "wide", "task", "'wide'"),
    (PICK_PLACE, 0.03, "task", "blend radius 0.03 at via point 1"),
    ([(0.0, 0.0), (0.0, 0.025), (0.0, 0.0)], 0.01, "task", "via point 1 ([0.0, 0.025]) reverses"),
    ([(0.0, 0.0), (0.0, 1.0), (1e-12, 0.0)], 0.01, "task", "use blend 0 there"),
])
def test_invalid_paths_are_refused(points, blend, space, message):
    """Each invalid path raises InvalidInputError naming the offending value."""
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        Path.through(points, blend=blend, space=space)


@pytest.mark.parametrize("points, radius, allowed", [
    (PICK_PLACE, (0.03, 0.01), 0.025),  # overruns the first segment
    (PICK_PLACE, (0.01, 0.026), 0.025),  # overruns the last segment
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 0.1), (2.0, 0.1)], (0.07, 0.05), 0.1 - 0.05),  # overlap
])
def test_too_large_radius_names_the_largest_allowed(points, radius, allowed):
    """The message gives the largest radius allowed; that radius is accepted."""
    with pytest.raises(InvalidInputError, match="largest radius allowed there is") as info:
        Path.through(points, blend=radius)
    said = float(re.search(r"allowed there is ([0-9.e+-]+)", str(info.value)).group(1))
    assert said == pytest.approx(allowed, rel=1e-12)
    fixed = [min(r, allowed) for r in radius]
    assert Path.through(points, blend=fixed).stops.size == 0
    above = [min(r, allowed * (1 + 1e-9)) for r in radius]
    with pytest.raises(InvalidInputError, match="largest radius allowed there is"):
        Path.through(points, blend=above)


@pytest.mark.parametrize("s, message", [
    (-1e-3, "s = -0.001 is outside the path's range [0, "),
    ([0.1, 0.5], "s = 0.5 is outside the path's range [0, 0.355"),
    (np.nan, "s must be finite, got nan"),
    ([0.1, np.inf], "s must be finite, got inf"),
    ("half", "s must be numeric"),
])
def test_sample_refuses_s_outside_the_range(s, message):
    """Sampling outside [0, length] or at a non-finite s raises, naming the value."""
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        Path.through(PICK_PLACE).sample(s)


def test_sample_tolerance_is_relative_1e_12():
    """An s within 1e-12 of the range (relative) is clipped to it; 1e-10 beyond is refused."""
    path = Path.through(PICK_PLACE, blend=0.01)
    np.testing.assert_array_equal(path.sample(-1e-13 * path.length).position, PICK_PLACE[0])
    for s in (-1e-10 * path.length, path.length * (1 + 1e-10)):
        with pytest.raises(InvalidInputError, match=re.escape(f"s = {s} is outside")):
            path.sample(s)
