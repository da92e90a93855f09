"""Inverse and forward kinematics of every five-bar, in every working and assembly mode.

The reference is the closed-form planar geometry written below (elbows on circles
around the motors, endpoint at an intersection of the two distal circles), not
pinfivebar's code. Also: the named geometry families, and the errors on bad input.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinfivebar
from pinfivebar import (
    FiveBarGeometry,
    GeometryError,
    InvalidInputError,
    Link,
    Robot,
    RobotFileError,
    WorkspaceError,
)

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

MODES = [(w, a) for w in ("+-", "-+", "++", "--") for a in ("+", "-")]
#: Keep samples where |sin| of every elbow angle and of the distal angle exceeds this.
CONDITIONING = 0.1


# ---------------------------------------------------------------- closed-form reference
def unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def motors(g: FiveBarGeometry) -> tuple[np.ndarray, np.ndarray]:
    h = g.base_separation / 2.0
    return np.array([-h, 0.0]), np.array([h, 0.0])


def elbows(g: FiveBarGeometry, q) -> tuple[np.ndarray, np.ndarray]:
    al, ar = motors(g)
    return al + g.proximal_left.length * unit(q[0]), ar + g.proximal_right.length * unit(q[1])


def circle_intersections(c1, r1, c2, r2) -> tuple[np.ndarray, np.ndarray] | None:
    """The two intersections of two circles, the one left of c1 -> c2 first."""
    d = float(np.linalg.norm(c2 - c1))
    if d == 0.0 or d >= r1 + r2 or d <= abs(r1 - r2):
        return None
    a = (r1**2 - r2**2 + d**2) / (2 * d)
    h = math.sqrt(r1**2 - a**2)
    u = (c2 - c1) / d
    n = np.array([-u[1], u[0]])
    base = c1 + a * u
    return base + h * n, base - h * n


def endpoint(g: FiveBarGeometry, q, assembly: str) -> np.ndarray | None:
    el, er = elbows(g, q)
    both = circle_intersections(el, g.distal_left.length, er, g.distal_right.length)
    if both is None:
        return None
    return both[0] if assembly == "+" else both[1]


def modes_of(g: FiveBarGeometry, q, p) -> tuple[str, str]:
    """(working mode, assembly mode) of a closed configuration with endpoint p."""
    el, er = elbows(g, q)
    work = "".join("+" if cross(p - a, e - a) > 0 else "-"
                   for a, e in zip(motors(g), (el, er), strict=True))
    return work, "+" if cross(er - el, p - el) > 0 else "-"


def conditioning(g: FiveBarGeometry, q, p) -> float:
    el, er = elbows(g, q)
    sines = [cross(e - a, p - e) / (np.linalg.norm(e - a) * np.linalg.norm(p - e))
             for a, e in zip(motors(g), (el, er), strict=True)]
    sines.append(cross(p - el, p - er) / (np.linalg.norm(p - el) * np.linalg.norm(p - er)))
    return min(abs(s) for s in sines)


def robot_of(g: FiveBarGeometry) -> Robot:
    """The geometry's robot, built in memory from its URDF text."""
    model = pin.buildModelFromXML(g.urdf_string())
    return Robot(model, ("motor_left", "motor_right"), ("tip_left", "tip_right"))


def wrap(angle):
    return np.angle(np.exp(1j * np.asarray(angle)))


def random_geometry(rng: np.random.Generator) -> FiveBarGeometry:
    def link() -> Link:
        length = rng.uniform(0.08, 0.3)
        return Link(length, rng.uniform(0.1, 1.0), rng.uniform(-0.2, 0.8) * length,
                    rng.uniform(1e-4, 1e-2))

    while True:
        try:
            return FiveBarGeometry(rng.uniform(0.0, 0.25), link(), link(), link(), link())
        except GeometryError:
            continue


def samples_by_mode(g: FiveBarGeometry, rng: np.random.Generator, per_mode: int,
                    tries: int = 20000) -> dict[tuple[str, str], list]:
    """Well-conditioned (q, endpoint) pairs bucketed by (working mode, assembly mode)."""
    out: dict[tuple[str, str], list] = {m: [] for m in MODES}
    for _ in range(tries):
        q = rng.uniform(-math.pi, math.pi, 2)
        assembly = "+" if rng.random() < 0.5 else "-"
        p = endpoint(g, q, assembly)
        if p is None or conditioning(g, q, p) < CONDITIONING:
            continue
        mode = modes_of(g, q, p)
        assert mode[1] == assembly
        if len(out[mode]) < per_mode:
            out[mode].append((q, p))
        if all(len(v) >= per_mode for v in out.values()):
            break
    return out


# ---------------------------------------------------------------- round trips
def check_inverse_kinematics(robot: Robot, g: FiveBarGeometry, q, p, mode) -> None:
    working, assembly = mode
    r = robot.with_modes(working, assembly)
    q_ik = r.inverse_kinematics(p)
    np.testing.assert_allclose(r.endpoint(q_ik), p, rtol=0, atol=1e-10)
    # the IK solution of a working mode is unique: it is the sampled configuration
    np.testing.assert_allclose(wrap(q_ik - q), 0.0, atol=1e-8)
    assert modes_of(g, q_ik, p) == mode
    # in the other assembly mode this working mode does not reach the point
    other = "-" if assembly == "+" else "+"
    with pytest.raises(WorkspaceError, match=re.escape(
            f"assembly mode '{other}': in this working mode it is reached only in assembly "
            f"mode '{assembly}'")):
        r.with_modes(assembly_mode=other).inverse_kinematics(p)


def test_inverse_kinematics_in_every_mode_of_random_five_bars(rng):
    for _ in range(6):
        g = random_geometry(rng)
        robot = robot_of(g)
        buckets = samples_by_mode(g, rng, per_mode=3)
        for mode, pairs in buckets.items():
            assert pairs, f"no sample in mode {mode} for {g}"
            for q, p in pairs:
                check_inverse_kinematics(robot, g, q, p, mode)


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much])
@given(separation=st.floats(0.0, 0.3), lengths=st.lists(st.floats(0.05, 0.35), min_size=4,
                                                         max_size=4),
       q=st.tuples(st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi)),
       assembly=st.sampled_from(["+", "-"]))
def test_inverse_kinematics_round_trip_hypothesis(separation, lengths, q, assembly):
    links = [Link(length, 0.5, length / 2, 1e-3) for length in lengths]
    try:
        g = FiveBarGeometry(separation, *links)
    except GeometryError:
        return
    q = np.array(q)
    p = endpoint(g, q, assembly)
    if p is None or conditioning(g, q, p) < CONDITIONING:
        return
    check_inverse_kinematics(robot_of(g), g, q, p, modes_of(g, q, p))


def test_forward_kinematics_gives_both_circle_intersections(rng):
    for _ in range(5):
        g = random_geometry(rng)
        robot = robot_of(g)
        found = 0
        while found < 10:
            q = rng.uniform(-math.pi, math.pi, 2)
            el, er = elbows(g, q)
            both = circle_intersections(el, g.distal_left.length, er, g.distal_right.length)
            if both is None or any(conditioning(g, q, p) < CONDITIONING for p in both):
                continue
            found += 1
            plus = robot.with_modes(assembly_mode="+").endpoint(q)
            minus = robot.with_modes(assembly_mode="-").endpoint(q)
            np.testing.assert_allclose(plus, both[0], atol=1e-12)
            np.testing.assert_allclose(minus, both[1], atol=1e-12)
            for p in (plus, minus):  # on both distal circles
                assert np.linalg.norm(p - el) == pytest.approx(g.distal_left.length, abs=1e-12)
                assert np.linalg.norm(p - er) == pytest.approx(g.distal_right.length, abs=1e-12)


def test_closure_order_need_not_follow_the_tree(tmp_path):
    """A sidecar listing the right leg first describes the same robot, mirrored modes."""
    g = FiveBarGeometry.dextar()
    urdf = g.write_urdf(tmp_path / "dextar.urdf")
    swapped = tmp_path / "swapped.yaml"
    swapped.write_text("closed_loop: [['tip_right', 'tip_left']]\ntype: ['3d']\n"
                       "name_mot: ['motor_right', 'motor_left']\n")
    robot = pinfivebar.load_robot(urdf)
    mirror = pinfivebar.load_robot(urdf, sidecar=swapped, working_mode="-+", assembly_mode="-")
    for x in ([0.05, 0.25], [-0.1, 0.3], [0.0, 0.2]):
        q = robot.inverse_kinematics(x)
        np.testing.assert_allclose(mirror.endpoint(q[::-1]), x, atol=1e-12)
        np.testing.assert_allclose(mirror.inverse_kinematics(x), q[::-1], atol=1e-10)


# ---------------------------------------------------------------- geometry families
FAMILIES = ["tutorial", "dextar", "pantograph", "vertical", "bordalba"]


@pytest.mark.parametrize("family", FAMILIES)
def test_family_writes_loads_and_round_trips(family, tmp_path, rng):
    g = getattr(FiveBarGeometry, family)()
    urdf = g.write_urdf(tmp_path / f"{family}.urdf")
    assert urdf.is_file() and urdf.with_suffix(".yaml").is_file()
    robot = pinfivebar.load_robot(urdf)
    assert robot.is_closed
    assert robot.motor_joints == ("motor_left", "motor_right")
    np.testing.assert_allclose(robot.model.gravity.linear, g.gravity)
    np.testing.assert_allclose(robot.effort_limit, [g.motor_effort_limit] * 2)
    # the parallelogram's "++"/"--" elbows coincide: only "+-"/"-+" are usable there
    buckets = samples_by_mode(g, rng, per_mode=2)
    tried = 0
    for mode, pairs in buckets.items():
        for q, p in pairs:
            check_inverse_kinematics(robot, g, q, p, mode)
            tried += 1
            # FK -> IK: the endpoint of q in this assembly mode gives q back
            r = robot.with_modes(*mode)
            np.testing.assert_allclose(wrap(r.inverse_kinematics(r.endpoint(q)) - q), 0,
                                       atol=1e-10)
    assert tried >= (4 if family == "tutorial" else 16)


def test_tutorial_start_pose_in_default_modes(tmp_path):
    robot = pinfivebar.load_robot(FiveBarGeometry.tutorial().write_urdf(tmp_path / "t.urdf"))
    q = robot.inverse_kinematics([0.273, 0.273])
    # the tutorial's q_L ~ 60.16 deg, q_R ~ 29.84 deg
    l = 0.2
    b = math.acos(math.hypot(0.273, 0.273) / (2 * l))
    np.testing.assert_allclose(q, [math.pi / 4 + b, math.pi / 4 - b], atol=1e-12)


# ---------------------------------------------------------------- bad input
def test_geometry_that_cannot_assemble():
    short = Link(0.1, 1.0, 0.05, 1e-3)
    with pytest.raises(GeometryError, match=r"cannot assemble: base_separation 0\.5 m >= total "
                                            r"leg reach 0\.2 \+ 0\.2 = 0\.4 m"):
        FiveBarGeometry(0.5, short, short, short, short)
    long = Link(1.0, 1.0, 0.5, 1e-3)
    with pytest.raises(GeometryError, match=r"cannot assemble: one leg's reachable annulus "
                                            r"\(left \[0\.9, 1\.1\] m"):
        FiveBarGeometry(0.0, long, short, short, short)


@pytest.mark.parametrize("kwargs, kind", [({"working_mode": "+"}, "working"),
                                          ({"working_mode": "up"}, "working"),
                                          ({"assembly_mode": "0"}, "assembly")])
def test_unknown_mode_lists_the_valid_ones(tutorial_urdf_path, kwargs, kind):
    valid = "['+-', '-+', '++', '--']" if kind == "working" else "['+', '-']"
    value = next(iter(kwargs.values()))
    message = f"unknown {kind} mode {value!r}; valid modes: {valid}"
    with pytest.raises(InvalidInputError, match=f"^{_escape(message)}$"):
        pinfivebar.load_robot(tutorial_urdf_path, **kwargs)
    robot = pinfivebar.load_robot(tutorial_urdf_path)
    with pytest.raises(InvalidInputError, match=f"^{_escape(message)}$"):
        robot.with_modes(**kwargs)


def _escape(text: str) -> str:
    return re.escape(text)


@pytest.fixture
def tutorial_urdf_path(tmp_path):
    return FiveBarGeometry.tutorial().write_urdf(tmp_path / "tutorial.urdf")


@pytest.mark.parametrize("target, side, distance", [((0.5, 0.0), "left", 0.5),
                                                    ((0.0, 0.45), "left", 0.45)])
def test_targets_outside_the_workspace(tutorial_urdf_path, target, side, distance):
    robot = pinfivebar.load_robot(tutorial_urdf_path)
    with pytest.raises(WorkspaceError, match=_escape(
            f"endpoint {list(map(float, target))} m is outside the workspace: it is "
            f"{distance:.6g} m from the {side} motor at [0.0, 0.0] m, which reaches only "
            "between 0 and 0.4 m")) as info:
        robot.inverse_kinematics(target)
    np.testing.assert_array_equal(info.value.point, target)


def test_path_through_a_motor_axis_names_the_singular_point(tutorial_urdf_path):
    """A straight minimum-jerk path from (0.1, 0.1) to (-0.1, -0.1) m over 2 s is at the
    motors' common axis (0, 0) at t = 1 s, where both 0.2 + 0.2 m legs fold back: the
    message says so instead of "0 m from the left motor, which reaches only between 0
    and 0.4 m"."""
    from pinfivebar.robot.paths import task_to_joint

    robot = pinfivebar.load_robot(tutorial_urdf_path)
    t = np.linspace(0.0, 2.0, 201)
    sample = pinfivebar.minimum_jerk([0.1, 0.1], [-0.1, -0.1], 2.0).sample(t)
    with pytest.raises(WorkspaceError, match=_escape(
            "the path leaves the workspace at t = 1 s, endpoint [0.0, 0.0] m is outside the "
            "workspace: it is 0 m from the left motor at [0.0, 0.0] m, on the motor axis, "
            "where the leg is folded (a type 1 singularity): the leg reaches only the open "
            "annulus 0 < r < 0.4 m around its motor")) as info:
        task_to_joint(robot, sample.position, sample.velocity, sample.acceleration, times=t)
    assert info.value.time == 1.0
    np.testing.assert_array_equal(info.value.point, [0.0, 0.0])


def test_target_in_the_other_assembly_mode(tmp_path):
    robot = pinfivebar.load_robot(FiveBarGeometry.dextar().write_urdf(tmp_path / "d.urdf"))
    # below the type 2 curve on the axis, "+-" reaches only in assembly mode "-"
    with pytest.raises(WorkspaceError, match=_escape(
            "endpoint [0.0, 0.1] m is outside the workspace of working mode '+-' and assembly "
            "mode '+': in this working mode it is reached only in assembly mode '-'")):
        robot.inverse_kinematics([0.0, 0.1])
    q = robot.with_modes(assembly_mode="-").inverse_kinematics([0.0, 0.1])
    np.testing.assert_allclose(robot.with_modes(assembly_mode="-").endpoint(q), [0.0, 0.1],
                               atol=1e-12)


@pytest.mark.parametrize("motors, free, count", [("['motor_left']", 2, 1),
                                                 ("['motor_left', 'motor_right', "
                                                  "'passive_left']", 2, 3)])
def test_sidecar_with_wrong_number_of_motors(tmp_path, motors, free, count):
    urdf = FiveBarGeometry.dextar().write_urdf(tmp_path / "d.urdf")
    sidecar = tmp_path / "bad.yaml"
    sidecar.write_text(f"closed_loop: [['tip_left', 'tip_right']]\ntype: ['3d']\n"
                       f"name_mot: {motors}\n")
    with pytest.raises(RobotFileError, match=_escape(
            f"the closure leaves {free} free motions (4 joints minus 2 independent closure "
            f"equations) but {count} motors are declared")):
        pinfivebar.load_robot(urdf, sidecar=sidecar)
