"""The MJCF (MuJoCo XML) of a loaded five-bar :class:`~pinfivebar.Robot`, from its model.

:func:`robot_mjcf` writes what the robot's Pinocchio model holds, so that MuJoCo runs the
same dynamics as pinfivebar:

- one MJCF body per joint, placed as Pinocchio places the joint (``pos``/``quat`` in the
  parent joint's frame), with its hinge (or slide) on the joint's axis and the joint's
  whole inertia (the links fixed to it, a payload included) as ``<inertial pos mass
  fullinertia>`` at its centre of mass; the tree configuration is then MuJoCo's ``qpos``;
- ``armature``, ``damping`` and ``frictionloss`` of each joint from ``model.armature``,
  ``model.damping`` and ``model.friction``; ``limited="false"``, as pinfivebar's dynamics
  do not enforce position limits;
- a ``<motor>`` actuator (gear 1) per motor whose ``ctrlrange`` and the joint's
  ``actuatorfrcrange`` are the effort limit (none when it is 0 or not finite);
- the speed limits as pinfivebar's ``<custom><numeric>``
  (:data:`~pinfivebar.io.mujoco_model.VELOCITY_LIMIT_KEY`; MuJoCo has none), gravity in
  ``<option>``;
- a site per closure frame, joined by a ``connect`` equality, and a ``home`` keyframe at
  an assembled configuration in the robot's modes.

As in the geometry's MJCF, every chain hangs from one jointless ``base`` body, so that
Pinocchio's own MJCF parser (which reads the first root body only) reads the file too.
Each body has a capsule to its children and sites for viewers (no collisions, no mass).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInputError, PinFiveBarError
from ..model.description import COLOURS
from ..model.workspace import five_bar_solution
from ..robot import Robot
from .mujoco_model import VELOCITY_LIMIT_KEY

__all__ = ["robot_mjcf"]

_GREY = (0.6, 0.6, 0.6, 1.0)
#: Limits at or above this are none (Pinocchio's default is the largest double).
_NONE = 1e300


def _f(x: float) -> str:
    return repr(float(x))


def _vec(values) -> str:
    return " ".join(_f(v) for v in values)


def _joint_axis(jm: pin.JointModel) -> tuple[str, np.ndarray]:
    """MuJoCo's joint type and axis (in the joint's frame) of a Pinocchio joint."""
    name = jm.shortname()
    aligned = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return "hinge", np.array(aligned[name[-1]])
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return "slide", np.array(aligned[name[-1]])
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        kind = "hinge" if "Revolute" in name else "slide"
        return kind, np.array(jm.extract().axis, dtype=float)
    raise InvalidInputError(f"write_mjcf writes revolute and prismatic joints, got {name}")


def _home(robot: Robot) -> np.ndarray | None:
    """An assembled tree configuration [rad] in the robot's modes, or None.

    The endpoint is the best-conditioned reachable point on the perpendicular bisector
    of the motors (in front of them, +y side of the base line, if possible).
    """
    legs = robot.legs
    assert legs is not None  # a five-bar (checked by the caller)
    a, b = np.array(legs.left.motor), np.array(legs.right.motor)
    middle, base = 0.5 * (a + b), b - a
    normal = (np.array([-base[1], base[0]]) / np.linalg.norm(base) if np.linalg.norm(base) > 0
              else np.array([0.0, 1.0]))
    reach = max(leg.reach[1] for leg in legs)
    s = np.linspace(-reach, reach, 2001)
    px, py = middle[0] + s * normal[0], middle[1] + s * normal[1]
    sol = five_bar_solution(legs, robot.working_mode, px, py)
    score = np.where(sol.reach, 1.0 / sol.condition_number, -1.0) + (s > 0.0)
    for i in np.argsort(-score)[:50]:
        if score[i] < 0.0:
            break
        try:
            q = robot.inverse_kinematics(np.array([px[i], py[i]]))
            return robot.full_configuration(q)
        except PinFiveBarError:
            continue
    return None


def _body_names(model: pin.Model) -> list[str]:
    """A unique MJCF body name per joint: its child link's, else ``<joint>_body``."""
    names = ["world"]
    for j in range(1, model.njoints):
        joint_frame = model.getFrameId(model.names[j], pin.FrameType.JOINT)
        child = [f.name for f in model.frames if f.parentJoint == j
                 and f.type == pin.FrameType.BODY and f.parentFrame == joint_frame]
        name = child[0] if child else f"{model.names[j]}_body"
        names.append(name if name not in names else f"{model.names[j]}_body")
    return names


def _limit(value: float) -> float | None:
    """A limit, or None for none (0, inf or Pinocchio's default)."""
    return None if not (0.0 < value < _NONE) else value


def robot_mjcf(robot: Robot) -> str:
    """Return the MJCF of a loaded five-bar as text, from its Pinocchio model.

    Args:
        robot: A five-bar loaded by :func:`~pinfivebar.load_robot` (or changed since).

    Returns:
        MJCF text (see the module): its joints are the robot's, its sites the closure
        frames (joined by a ``connect`` equality), one actuator per motor.

    Raises:
        InvalidInputError: If the robot is not a closed five-bar.
    """
    if robot.legs is None or robot.closure_frames is None:
        kind = "serial tree" if not robot.is_closed else "general loop"
        raise InvalidInputError(
            f"write_mjcf writes a five-bar; robot {robot.model.name!r} is a {kind}")
    model = robot.model
    bodies = _body_names(model)
    reserved = set(bodies) | set(model.names)
    sites: dict[int, list[tuple[str, pin.SE3]]] = {}
    site_names = []
    for frame in robot.closure_frames:
        f = model.frames[model.getFrameId(frame)]
        name = frame if frame not in reserved else f"{frame}_site"
        sites.setdefault(f.parentJoint, []).append((name, f.placement))
        site_names.append(name)
    scale = robot.legs.length_scale
    radius = 0.01 * scale
    idx_v = [int(model.joints[j].idx_v) for j in range(model.njoints)]
    order: list[int] = []

    def body(j: int, depth: int) -> list[str]:
        order.append(j)
        pad = "  " * depth
        kind, axis = _joint_axis(model.joints[j])
        placement = model.jointPlacements[j]
        quat = pin.Quaternion(placement.rotation)
        i = idx_v[j]
        inertia = model.inertias[j]
        rot = np.array(inertia.inertia)
        full = (rot[0, 0], rot[1, 1], rot[2, 2], rot[0, 1], rot[0, 2], rot[1, 2])
        ends = [np.array(model.jointPlacements[c].translation) for c in model.children[j]]
        ends += [np.array(p.translation) for _, p in sites.get(j, [])]
        rgba = _vec(COLOURS.get(bodies[j], _GREY))
        lines = [
            f'{pad}<body name="{bodies[j]}" pos="{_vec(placement.translation)}" '
            f'quat="{_vec((quat.w, quat.x, quat.y, quat.z))}">',
            f'{pad}  <joint name="{model.names[j]}" type="{kind}" axis="{_vec(axis)}" '
            f'limited="false" armature="{_f(model.armature[i])}" '
            f'damping="{_f(model.damping[i])}" frictionloss="{_f(model.friction[i])}"'
            + (f' actuatorfrclimited="true" actuatorfrcrange="{_f(-e)} {_f(e)}"'
               if model.names[j] in robot.motor_joints
               and (e := _limit(model.effortLimit[i])) is not None else "") + "/>",
            f'{pad}  <inertial pos="{_vec(inertia.lever)}" mass="{_f(inertia.mass)}" '
            f'fullinertia="{_vec(full)}"/>',
        ]
        for k, end in enumerate(e for e in ends if np.linalg.norm(e) > 1e-9 * scale):
            lines.append(f'{pad}  <geom name="{bodies[j]}_visual{k}" type="capsule" '
                         f'fromto="0 0 0 {_vec(end)}" size="{_f(radius)}" rgba="{rgba}" '
                         'contype="0" conaffinity="0" group="1"/>')
        for name, p in sites.get(j, []):
            q = pin.Quaternion(p.rotation)
            lines.append(f'{pad}  <site name="{name}" pos="{_vec(p.translation)}" '
                         f'quat="{_vec((q.w, q.x, q.y, q.z))}" size="{_f(radius)}"/>')
        for c in model.children[j]:
            lines += body(int(c), depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    tree = [line for c in model.children[0] for line in body(int(c), 3)]
    speeds = [float(model.velocityLimit[idx_v[j]]) for j in order]
    custom = ""
    if any(_limit(v) is not None for v in speeds):
        data = _f(speeds[0]) if len(set(speeds)) == 1 else _vec(speeds)
        custom = (f'  <custom>\n    <numeric name="{VELOCITY_LIMIT_KEY}" data="{data}"/>\n'
                  "  </custom>\n")
    actuators = []
    for motor in robot.motor_joints:
        e = _limit(model.effortLimit[idx_v[model.getJointId(motor)]])
        limits = ('ctrllimited="false"' if e is None
                  else f'ctrllimited="true" ctrlrange="{_f(-e)} {_f(e)}"')
        actuators.append(f'    <motor name="{motor}" joint="{motor}" gear="1" {limits}/>')
    home = _home(robot)
    keyframe = ("" if home is None else
                "  <keyframe>\n"
                f'    <key name="home" qpos="{_vec(home[[idx_v[j] for j in order]])}"/>\n'
                "  </keyframe>\n")
    base_rgba = _vec(COLOURS["base"])
    return (
        f'<mujoco model="{model.name}">\n'
        f"  <!-- Robot '{model.name}' written by pinfivebar from its Pinocchio model"
        f"{f' (loaded from {robot.source.name})' if robot.source is not None else ''}:\n"
        "       joint angles as the robot's tree configuration [rad]; the closure frames\n"
        "       are joined by the connect equality. -->\n"
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>\n'
        f'  <option gravity="{_vec(model.gravity.linear)}"/>\n'
        f"{custom}"
        "  <worldbody>\n"
        '    <body name="base">\n'
        "      <!-- placeholder inertia: the base is welded to the world; Pinocchio needs\n"
        "           one when inertiafromgeom is false -->\n"
        '      <inertial pos="0 0 0" mass="1.0" diaginertia="0.001 0.001 0.001"/>\n'
        f'      <geom name="base_visual" type="sphere" size="{_f(2.0 * radius)}" '
        f'rgba="{base_rgba}" contype="0" conaffinity="0" group="1"/>\n'
        + "\n".join(tree) + "\n"
        "    </body>\n"
        "  </worldbody>\n"
        "  <equality>\n"
        f'    <connect name="closure" site1="{site_names[0]}" site2="{site_names[1]}"/>\n'
        "  </equality>\n"
        "  <actuator>\n"
        + "\n".join(actuators) + "\n"
        "  </actuator>\n"
        f"{keyframe}"
        "</mujoco>\n"
    )

