"""Geometry parameters, the URDF and sidecar they write, and the committed robot files."""

from __future__ import annotations

import dataclasses
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import pinfivebar
from pinfivebar import FiveBarGeometry, GeometryError, Link

JOINTS = {"motor_left", "passive_left", "motor_right", "passive_right"}
FAMILIES = ["tutorial", "dextar", "pantograph", "vertical", "bordalba"]


# --------------------------------------------------------------------- values
def test_link_is_frozen():
    """Assigning to a Link raises FrozenInstanceError."""
    link = Link(0.2, 1.0, 0.1, 0.01)
    with pytest.raises(dataclasses.FrozenInstanceError):
        link.mass = 2.0  # type: ignore[misc]


def test_geometry_is_frozen():
    """Assigning to a FiveBarGeometry raises FrozenInstanceError."""
    geometry = FiveBarGeometry.tutorial()
    with pytest.raises(dataclasses.FrozenInstanceError):
        geometry.base_separation = 0.1  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        geometry.gravity = (0.0, -9.81, 0.0)  # type: ignore[misc]


def test_tutorial_values():
    """The tutorial: motors on one axis, four links of 0.2 m, 1 kg, 0.1 m, 0.01 kg m^2."""
    geometry = FiveBarGeometry.tutorial()
    assert geometry.base_separation == 0.0
    expected = Link(length=0.2, mass=1.0, com_distance=0.1, inertia=0.01)
    for link in (geometry.proximal_left, geometry.distal_left, geometry.proximal_right,
                 geometry.distal_right):
        assert link == expected
    assert geometry.gravity == (0.0, 0.0, -9.81)
    assert not geometry.gravity_in_plane
    assert geometry.motor_positions == ((0.0, 0.0), (0.0, 0.0))


def test_link_values_become_floats():
    """Integer inputs are stored as floats."""
    link = Link(1, 2, 0, 3)
    assert (link.length, link.mass, link.com_distance, link.inertia) == (1.0, 2.0, 0.0, 3.0)
    assert all(type(x) is float for x in dataclasses.astuple(link))


def test_uniform_bar():
    """Slender bar: centre of mass at mid-length and Izz = m L^2 / 12."""
    link = Link.uniform_bar(0.3, 0.6)
    assert link.com_distance == pytest.approx(0.15)
    assert link.inertia == pytest.approx(0.6 * 0.09 / 12.0)


@pytest.mark.parametrize(("length", "mass", "message"), [
    (1e200, 1.0, "Link.uniform_bar(length=1e+200 m, mass=1 kg): its inertia m L^2 / 12 = inf "
                 "kg m^2 is not a finite float; valid: m L^2 / 12 < 1.8e+308 kg m^2"),
    (1.0, 1e308 * 13.0, "Link mass [kg] must be finite, got inf"),
    ("long", 1.0, "Link length [m] must be a number, got 'long'"),
    (0.2, -1.0, "Link mass [kg] must be > 0, got -1.0"),
])
def test_uniform_bar_whose_inertia_overflows(length, mass, message):
    """1e200 m used to raise OverflowError from L**2; 1e200^2 / 12 is past the largest float."""
    with pytest.raises(GeometryError, match=f"^{re.escape(message)}$"):
        Link.uniform_bar(length, mass)
    big = Link.uniform_bar(1e154, 1.0)  # (1e154)^2 / 12 = 8.3e306 is still a float
    assert big.inertia == pytest.approx(1e308 / 12.0)


def test_negative_com_distance_is_allowed():
    """A counterweighted link has its centre of mass behind the joint."""
    assert Link(0.2, 1.0, -0.05, 0.01).com_distance == -0.05


def test_general_geometry_motor_positions_and_gravity(general_geometry):
    """Motors at -+d/2 on x; gravity along -y is in the plane."""
    assert general_geometry.motor_positions == ((-0.05, 0.0), (0.05, 0.0))
    assert general_geometry.gravity_in_plane


# --------------------------------------------------------------------- files
def test_write_urdf_writes_urdf_and_sidecar(tmp_path, general_geometry):
    """write_urdf creates folders and writes the URDF and its .yaml beside it."""
    path = general_geometry.write_urdf(tmp_path / "sub" / "robot.urdf")
    assert path == tmp_path / "sub" / "robot.urdf"
    assert path.read_text(encoding="utf-8") == general_geometry.urdf_string()
    sidecar = tmp_path / "sub" / "robot.yaml"
    assert sidecar.read_text(encoding="utf-8") == general_geometry.sidecar_string()
    assert sorted(p.name for p in path.parent.iterdir()) == ["robot.urdf", "robot.yaml"]


def test_sidecar_follows_extended_urdf_convention(general_geometry):
    """closed_loop, type and name_mot as in Gepetto's example-parallel-robots."""
    content = yaml.safe_load(general_geometry.sidecar_string())
    assert content["closed_loop"] == [["tip_left", "tip_right"]]
    assert [t.lower() for t in content["type"]] == ["3d"]
    assert content["name_mot"] == ["motor_left", "motor_right"]
    assert content["gravity"] == [0.0, -9.81, 0.0]


@pytest.mark.parametrize("path", [
    Path(__file__).resolve().parents[2] / "robots" / "fivebar.urdf",
    pinfivebar.default_robot_path(),
], ids=["robots", "package-data"])
def test_committed_tutorial_files_are_up_to_date(path):
    """The committed URDF and sidecar are exactly what the tutorial geometry writes."""
    geometry = FiveBarGeometry.tutorial()
    assert path.read_bytes() == geometry.urdf_string().encode("utf-8")
    assert path.with_suffix(".yaml").read_bytes() == geometry.sidecar_string().encode("utf-8")


def test_tutorial_urdf_loads_in_pinocchio(tutorial_urdf):
    """Pinocchio reads the committed URDF: four joints with the expected names."""
    model = pin.buildModelFromUrdf(str(tutorial_urdf))
    assert model.nq == 4 and model.nv == 4
    assert set(model.names[1:]) == JOINTS
    assert model.existFrame("tip_left") and model.existFrame("tip_right")


def test_urdf_carries_link_inertias(general_urdf, general_geometry):
    """Mass, centre of mass and Izz of every link reach Pinocchio unchanged."""
    model = pin.buildModelFromUrdf(str(general_urdf))
    links = {"motor_left": general_geometry.proximal_left,
             "passive_left": general_geometry.distal_left,
             "motor_right": general_geometry.proximal_right,
             "passive_right": general_geometry.distal_right}
    for joint, link in links.items():
        inertia = model.inertias[model.getJointId(joint)]
        assert inertia.mass == pytest.approx(link.mass, rel=1e-15)
        np.testing.assert_allclose(inertia.lever, [link.com_distance, 0.0, 0.0], atol=1e-15)
        assert inertia.inertia[2, 2] == pytest.approx(link.inertia, rel=1e-15)


@pytest.mark.usefixtures("backend")
@pytest.mark.parametrize("family", FAMILIES)
def test_families_load_and_match_closed_form(family, tmp_path, planar_fivebar, rng):
    """Each named robot writes a URDF whose robot has the closed-form endpoint and gravity."""
    geometry = getattr(FiveBarGeometry, family)()
    robot = pinfivebar.load_robot(geometry.write_urdf(tmp_path / f"{family}.urdf"))
    np.testing.assert_array_equal(robot.model.gravity.linear, geometry.gravity)
    np.testing.assert_allclose(robot.effort_limit, [geometry.motor_effort_limit] * 2)
    reference = planar_fivebar(geometry)
    for q in reference.sample(rng, 20):
        np.testing.assert_allclose(robot.endpoint(q), reference.endpoint(q), rtol=0, atol=1e-13)


# --------------------------------------------------------------------- properties
lengths = st.floats(0.05, 0.4)
masses = st.floats(0.01, 2.0)
links = st.builds(lambda length, mass, fraction, inertia: Link(length, mass, fraction * length,
                                                                inertia),
                  lengths, masses, st.floats(-0.2, 1.0), st.floats(1e-5, 1e-2))


@pytest.mark.usefixtures("backend")
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(separation=st.floats(0.0, 0.3), pl=links, dl=links, pr=links, dr=links,
       seed=st.integers(0, 2**32 - 1))
def test_written_geometry_round_trip(planar_fivebar, separation, pl, dl, pr, dr, seed):
    """A random valid geometry, written and loaded, has the closed-form five-bar's endpoint
    (elbows at A + l1 e(q), tip where the distal circles meet on the assembly side)."""
    try:
        geometry = FiveBarGeometry(separation, pl, dl, pr, dr)
    except GeometryError:
        assume(False)
    reference = planar_fivebar(geometry)
    rng = np.random.default_rng(seed)
    candidates = rng.uniform(-math.pi, math.pi, (500, 2))
    qs = [q for q in candidates if reference.conditioning(q) > 0.05][:5]
    assume(qs)
    with tempfile.TemporaryDirectory() as folder:
        robot = pinfivebar.load_robot(geometry.write_urdf(Path(folder) / "random.urdf"))
    for q in qs:
        np.testing.assert_allclose(robot.endpoint(q), reference.endpoint(q), rtol=0, atol=1e-12)
        assert robot.closure_residual(robot.full_configuration(q)) <= 1e-12


@settings(max_examples=30, deadline=None)
@given(field=st.sampled_from(["length", "mass", "inertia"]),
       value=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
def test_non_positive_link_values_are_rejected(field, value):
    """Any length, mass or inertia <= 0 fails where it is written, naming the value."""
    values = {"length": 0.2, "mass": 1.0, "com_distance": 0.1, "inertia": 0.01, field: value}
    with pytest.raises(GeometryError,
                       match=rf"Link {field} \[.*\] must be > 0, got {re.escape(repr(value))}$"):
        Link(**values)


@settings(max_examples=30, deadline=None)
@given(separation=st.floats(0.0, 2.0), reach=st.lists(st.floats(0.05, 0.5), min_size=4,
                                                       max_size=4))
def test_assembly_check_matches_annulus_intersection(separation, reach):
    """The geometry builds exactly when the two legs' reachable annuli overlap.

    Reference: the right annulus is connected, so the distances from the left motor of
    its points fill the interval [nearest, farthest]; the left annulus is exactly the
    points at distances [inner_l, outer_l], so the two overlap iff those intervals do.
    Cases within 1e-9 m of touching are skipped.
    """
    l1l, l2l, l1r, l2r = reach
    inner_l, outer_l = abs(l1l - l2l), l1l + l2l
    inner_r, outer_r = abs(l1r - l2r), l1r + l2r
    # The distances from the left motor of the right annulus's points fill an interval.
    nearest = max(0.0, separation - outer_r, inner_r - separation)
    farthest = separation + outer_r
    margin = 1e-9
    overlap = nearest < outer_l - margin and farthest > inner_l + margin
    disjoint = nearest > outer_l + margin or farthest < inner_l - margin
    assume(overlap or disjoint)
    event("builds" if overlap else "cannot assemble")
    make = [Link(length, 1.0, length / 2, 0.01) for length in reach]
    if overlap:
        FiveBarGeometry(separation, *make)
    else:
        with pytest.raises(GeometryError, match="cannot assemble"):
            FiveBarGeometry(separation, *make)
