"""Five-bars written as a CAD exporter writes them, for the general-loop tests.

Written here, independently of pinfivebar: the planar geometry (motors, elbows, the tip
where the distal circles meet) is placed in an arbitrary plane of the world by a
rotation, every joint frame gets its own random orientation (its axis written in that
frame), the base link is heavy, the closure and effector frames are 1e-9 kg links with
zero inertia on fixed joints, and visuals are meshes under ``package://`` URIs. The
configuration q = 0 is the assembled pose (as CAD files are written).

- :func:`weld_robot` ("a"): a ``6d`` weld between a frame after the left leg's tip joint
  and a frame after the right elbow; 5 joints, motors at the bases.
- :func:`twist_robot` ("b"): a ``3d`` contact, an extra passive joint on the left distal
  link whose axis lies in the plane (orthogonal to the others: the spatial model is
  isostatic), motors ``motor_left`` (base) and ``elbow_right`` (an elbow).

Each function returns a :class:`CadRobot` with the URDF/YAML text and the world data
needed to write an MJCF of the same robot (:func:`mjcf_text`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import pinfivebar

#: Planar geometry (plane coordinates [m]): bases, link lengths, motor angles at q = 0.
BASE_LEFT, BASE_RIGHT = np.array([-0.1, 0.0]), np.array([0.1, 0.0])
PROXIMAL = (0.2, 0.22)
DISTAL = (0.25, 0.24)
ANGLES = (math.radians(105.0), math.radians(70.0))
#: (mass [kg], principal inertia about the centre [kg m^2]) of the links.
LINK = {"proximal": (0.4, 2e-3), "distal": (0.3, 1.5e-3), "tip": (0.05, 2e-5),
        "twist": (0.02, 1e-5)}
TINY = 1e-9


def unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def planar_pose() -> dict[str, np.ndarray]:
    """Elbows and tip in plane coordinates at q = 0 (the upper intersection)."""
    e_l = BASE_LEFT + PROXIMAL[0] * unit(ANGLES[0])
    e_r = BASE_RIGHT + PROXIMAL[1] * unit(ANGLES[1])
    d = e_r - e_l
    dist = float(np.linalg.norm(d))
    a = (DISTAL[0] ** 2 - DISTAL[1] ** 2 + dist**2) / (2 * dist)
    h = math.sqrt(DISTAL[0] ** 2 - a**2)
    mid = e_l + a * d / dist
    perp = np.array([-d[1], d[0]]) / dist
    tip = mid + h * perp
    return {"base_left": BASE_LEFT, "base_right": BASE_RIGHT, "elbow_left": e_l,
            "elbow_right": e_r, "tip": tip}


@dataclass
class Body:
    """A link of the tree in world coordinates at q = 0."""

    name: str
    parent: str | None
    joint: str | None
    kind: str  # revolute or fixed
    origin: np.ndarray  # world position of the joint (the link frame)
    rotation: np.ndarray  # world orientation of the link frame
    axis_world: np.ndarray | None = None
    mass: float = 0.0
    com: np.ndarray | None = None  # world centre of mass
    inertia: float = 0.0  # isotropic principal moment about the centre [kg m^2]
    mesh: str | None = None


@dataclass
class CadRobot:
    name: str
    bodies: list[Body]
    closure: tuple[str, str]
    contact: str
    motors: list[str]
    normal: np.ndarray
    world_from_plane: np.ndarray  # (3, 3): columns e1, e2, n
    origin: np.ndarray
    gravity: np.ndarray
    effector: str = "effector"
    extra: dict = field(default_factory=dict)

    def world(self, p2: np.ndarray) -> np.ndarray:
        return self.origin + self.world_from_plane[:, :2] @ p2


def _frame(rng: np.random.Generator) -> np.ndarray:
    return Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()


def _rpy(r: np.ndarray) -> str:
    roll, pitch, yaw = Rotation.from_matrix(r).as_euler("xyz")  # URDF: R = Rz Ry Rx
    return f"{roll:.17g} {pitch:.17g} {yaw:.17g}"


def _vec(v) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def urdf_text(robot: CadRobot, package: str = "cadbot") -> str:
    """The URDF: joint origins relative to the parent link frame, axes in the joint frame."""
    by_name = {b.name: b for b in robot.bodies}
    out = [f'<robot name="{robot.name}">']
    for b in robot.bodies:
        out.append(f'  <link name="{b.name}">')
        mass = b.mass if b.mass > 0.0 else TINY
        com_local = (b.rotation.T @ (b.com - b.origin)) if b.com is not None else np.zeros(3)
        i = b.inertia
        out.append(f'    <inertial><origin xyz="{_vec(com_local)}" rpy="0 0 0"/>'
                   f'<mass value="{mass:.17g}"/><inertia ixx="{i:.17g}" ixy="0" ixz="0" '
                   f'iyy="{i:.17g}" iyz="0" izz="{i:.17g}"/></inertial>')
        if b.mesh is not None:
            out.append(f'    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry>'
                       f'<mesh filename="package://{package}/meshes/{b.mesh}" '
                       f'scale="0.001 0.001 0.001"/></geometry></visual>')
        out.append("  </link>")
    for b in robot.bodies:
        if b.parent is None:
            continue
        p = by_name[b.parent]
        xyz = p.rotation.T @ (b.origin - p.origin)
        rel = p.rotation.T @ b.rotation
        out.append(f'  <joint name="{b.joint}" type="{b.kind}">')
        out.append(f'    <origin xyz="{_vec(xyz)}" rpy="{_rpy(rel)}"/>')
        out.append(f'    <parent link="{p.name}"/><child link="{b.name}"/>')
        if b.kind == "revolute":
            axis = b.rotation.T @ b.axis_world
            out.append(f'    <axis xyz="{_vec(axis)}"/>')
            out.append('    <limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def sidecar_text(robot: CadRobot, effector: bool = False) -> str:
    lines = [f"closed_loop: [['{robot.closure[0]}', '{robot.closure[1]}']]",
             f"type: ['{robot.contact}']", f"name_mot: {robot.motors}",
             f"gravity: [{', '.join(f'{g:.17g}' for g in robot.gravity)}]"]
    if effector:
        lines.append(f"effector: {robot.effector}")
    return "\n".join(lines) + "\n"


#: A tetrahedron in ASCII STL (mm), the mesh of every link.
STL = """solid part
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 10 0 0
  vertex 0 10 0
 endloop
endfacet
facet normal 0 -1 0
 outer loop
  vertex 0 0 0
  vertex 0 0 10
  vertex 10 0 0
 endloop
endfacet
facet normal -1 0 0
 outer loop
  vertex 0 0 0
  vertex 0 10 0
  vertex 0 0 10
 endloop
endfacet
facet normal 1 1 1
 outer loop
  vertex 10 0 0
  vertex 0 0 10
  vertex 0 10 0
 endloop
endfacet
endsolid part
"""


def write(robot: CadRobot, directory: Path, effector_entry: bool = False) -> Path:
    """Write <dir>/cadbot/{robot.urdf, robot.yaml, meshes/*.stl, package.xml}."""
    package = directory / "cadbot"
    (package / "meshes").mkdir(parents=True, exist_ok=True)
    (package / "package.xml").write_text("<package><name>cadbot</name></package>\n")
    for b in robot.bodies:
        if b.mesh is not None:
            (package / "meshes" / b.mesh).write_text(STL)
    urdf = package / f"{robot.name}.urdf"
    urdf.write_text(urdf_text(robot))
    urdf.with_suffix(".yaml").write_text(sidecar_text(robot, effector_entry))
    return urdf


def _link(name, parent, joint, origin, rotation, axis, kind_key, start, end, mesh=True):
    mass, inertia = LINK[kind_key]
    return Body(name, parent, joint, "revolute", origin, rotation, axis, mass,
                (start + end) / 2.0, inertia, f"{name}.stl" if mesh else None)


def _base(rng, origin):
    """The heavy root link: its frame is the world's (URDF), its centre of mass anywhere."""
    _frame(rng)  # keeps the random stream of the other frames
    return Body("base_link", None, None, "fixed", np.zeros(3), np.eye(3), mass=8.0,
                com=origin + 0.01, inertia=0.2, mesh="base_link.stl")


def _frame_link(name, parent, origin, rotation):
    return Body(name, parent, f"{name}_fixed", "fixed", origin, rotation)


def _common(seed: int, plane: np.ndarray | None):
    rng = np.random.default_rng(seed)
    rot = _frame(rng) if plane is None else plane
    origin = np.array([0.3, -0.2, 0.5])
    pose = planar_pose()
    world = {k: origin + rot[:, :2] @ v for k, v in pose.items()}
    return rng, rot, origin, rot[:, 2].copy(), world


def weld_robot(seed: int = 1, plane: np.ndarray | None = None,
               gravity=(0.0, 0.0, -9.81)) -> CadRobot:
    """Robot (a): a 6d weld after the left tip joint and the right elbow."""
    rng, rot, origin, n, w = _common(seed, plane)
    weld_rotation = _frame(rng)
    tip_dir = w["tip"] + 0.03 * (w["tip"] - w["elbow_right"]) / DISTAL[1]
    bodies = [
        _base(rng, origin),
        _link("proximal_left", "base_link", "motor_left", w["base_left"], _frame(rng), n,
              "proximal", w["base_left"], w["elbow_left"]),
        _link("distal_left", "proximal_left", "elbow_left", w["elbow_left"], _frame(rng), n,
              "distal", w["elbow_left"], w["tip"]),
        _link("tip_body", "distal_left", "tip_left", w["tip"], _frame(rng), n, "tip",
              w["tip"], tip_dir),
        _frame_link("closure_left", "tip_body", w["tip"], weld_rotation),
        _frame_link("effector", "tip_body", tip_dir, _frame(rng)),
        _link("proximal_right", "base_link", "motor_right", w["base_right"], _frame(rng), n,
              "proximal", w["base_right"], w["elbow_right"]),
        _link("distal_right", "proximal_right", "elbow_right", w["elbow_right"], _frame(rng),
              n, "distal", w["elbow_right"], w["tip"]),
        _frame_link("closure_right", "distal_right", w["tip"], weld_rotation),
    ]
    return CadRobot("weld_fivebar", bodies, ("closure_left", "closure_right"), "6d",
                    ["motor_left", "motor_right"], n, rot, origin, np.asarray(gravity, float),
                    extra={"effector_world": tip_dir})


def twist_robot(seed: int = 2, plane: np.ndarray | None = None,
                gravity=(0.0, 0.0, -9.81), motors=("motor_left", "elbow_right")) -> CadRobot:
    """Robot (b): a 3d contact, an in-plane twist joint, a motor at the right elbow."""
    rng, rot, origin, n, w = _common(seed, plane)
    d = (w["tip"] - w["elbow_left"]) / DISTAL[0]
    twist_axis = np.cross(n, d)  # in the plane, orthogonal to the distal link
    bodies = [
        _base(rng, origin),
        _link("proximal_left", "base_link", "motor_left", w["base_left"], _frame(rng), n,
              "proximal", w["base_left"], w["elbow_left"]),
        _link("yoke_left", "proximal_left", "elbow_left", w["elbow_left"], _frame(rng), n,
              "twist", w["elbow_left"], w["elbow_left"] + 0.01 * d, mesh=False),
        _link("distal_left", "yoke_left", "twist_left", w["elbow_left"], _frame(rng),
              twist_axis, "distal", w["elbow_left"], w["tip"]),
        _frame_link("closure_left", "distal_left", w["tip"], _frame(rng)),
        _link("proximal_right", "base_link", "motor_right", w["base_right"], _frame(rng), n,
              "proximal", w["base_right"], w["elbow_right"]),
        _link("distal_right", "proximal_right", "elbow_right", w["elbow_right"], _frame(rng),
              n, "distal", w["elbow_right"], w["tip"]),
        _frame_link("closure_right", "distal_right", w["tip"], _frame(rng)),
        _frame_link("effector", "distal_right", w["tip"], _frame(rng)),
    ]
    return CadRobot("twist_fivebar", bodies, ("closure_left", "closure_right"), "3d",
                    list(motors), n, rot, origin, np.asarray(gravity, float),
                    extra={"effector_world": w["tip"]})


def mjcf_text(robot: CadRobot, damping: float = 0.0) -> str:
    """An MJCF of the same tree with the closure as a weld or connect equality."""
    by_parent: dict[str, list[Body]] = {}
    for b in robot.bodies:
        by_parent.setdefault(b.parent, []).append(b)

    def quat(r):
        x, y, z, w_ = Rotation.from_matrix(r).as_quat()
        return f"{w_:.17g} {x:.17g} {y:.17g} {z:.17g}"

    def emit(b: Body, parent: Body, depth: int) -> list[str]:
        pad = "  " * depth
        pos = parent.rotation.T @ (b.origin - parent.origin)
        rel = parent.rotation.T @ b.rotation
        lines = [f'{pad}<body name="{b.name}" pos="{_vec(pos)}" quat="{quat(rel)}">']
        mass = b.mass if b.mass > 0.0 else TINY
        com = b.rotation.T @ (b.com - b.origin) if b.com is not None else np.zeros(3)
        inertia = max(b.inertia, 1e-12)
        lines.append(f'{pad}  <inertial pos="{_vec(com)}" mass="{mass:.17g}" '
                     f'diaginertia="{inertia:.17g} {inertia:.17g} {inertia:.17g}"/>')
        if b.kind == "revolute":
            axis = b.rotation.T @ b.axis_world
            lines.append(f'{pad}  <joint name="{b.joint}" type="hinge" axis="{_vec(axis)}" '
                         f'damping="{damping}"/>')
        if b.name in robot.closure:
            lines.append(f'{pad}  <site name="{b.name}" pos="0 0 0"/>')
        for child in by_parent.get(b.name, []):
            lines += emit(child, b, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    root = by_parent[None][0]
    world = [f'<mujoco model="{robot.name}">',
             '  <option timestep="1e-4" integrator="RK4" gravity="'
             f'{_vec(robot.gravity)}"><flag contact="disable"/></option>', "  <worldbody>"]
    world += emit(root, Body("world", None, None, "fixed", np.zeros(3), np.eye(3)), 2)
    world.append("  </worldbody>")
    a, b_ = robot.closure
    if robot.contact == "6d":
        world.append(f'  <equality><weld site1="{a}" site2="{b_}" '
                     'solref="0.0005 1" solimp="0.9999 0.99999 0.001"/></equality>')
    else:
        world.append(f'  <equality><connect site1="{a}" site2="{b_}" '
                     'solref="0.0005 1" solimp="0.9999 0.99999 0.001"/></equality>')
    world.append("</mujoco>")
    return "\n".join(world) + "\n"


#: Rotation that puts the plane coordinates (e1, e2, n) on the world (y, z, x): the
#: mechanism stands in the world's y-z plane and gravity -z lies in its plane.
YZ_PLANE = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def load(urdf: Path, test_backend: str, **kwargs) -> pinfivebar.Robot:
    """``load_robot(urdf)`` under the test's backend; a general loop always runs on Python.

    Under the compiled backend (the autouse ``backend`` fixture sets what ``"auto"``
    means) a general loop falls back to the Python backend with a ``RuntimeWarning``:
    this checks that it does, once, and that the robot then runs on Python.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = pinfivebar.load_robot(urdf, **kwargs)
    fallback = [w for w in caught if issubclass(w.category, RuntimeWarning)
                and "using the Python backend" in str(w.message)]
    assert robot.backend == "python"
    if test_backend == "compiled" and "backend" not in kwargs:
        assert len(fallback) == 1 and "general loop" in str(fallback[0].message)
    else:
        assert not fallback
    return robot
