"""URDF and loop-closure sidecar text for a :class:`~pinfivebar.FiveBarGeometry`.

The URDF holds the kinematic *tree*: a base link, and per leg a motor joint, the
proximal link, a passive joint, the distal link and a fixed ``tip_<side>`` frame at
the distal tip. The loop closure (the two tips coincide) and the actuated joints live
in a YAML sidecar following the Extended-URDF convention of Gepetto's
example-parallel-robots::

    closed_loop: [[tip_left, tip_right]]
    type: [3d]
    name_mot: [motor_left, motor_right]

plus pinfivebar's keys, ``gravity`` and ``motors``, that other readers ignore. A motor's
viscous and Coulomb friction are also the motor joint's ``<dynamics damping friction>``
in the URDF, and its finite torque limit the joint's effort limit, so that every URDF
reader sees them (the rotor inertia has no URDF element: it is in the sidecar only).

Joint angles: a motor angle is the proximal link's absolute angle from +x [rad]; a
passive angle is the distal link's angle relative to its proximal link [rad].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .geometry import FiveBarGeometry, Link
    from .motors import MotorModel

__all__ = ["CLOSURE_FRAMES", "MOTOR_JOINTS", "PASSIVE_JOINTS", "motor_effort_limit", "sidecar_yaml",
           "urdf_xml"]

SIDES = ("left", "right")
MOTOR_JOINTS = ("motor_left", "motor_right")
PASSIVE_JOINTS = ("passive_left", "passive_right")
CLOSURE_FRAMES = ("tip_left", "tip_right")

#: RGBA colours of the visuals, also used to find the robot in screenshots.
COLOURS = {
    "base": (0.35, 0.35, 0.38, 1.0),
    "proximal_left": (0.12, 0.47, 0.71, 1.0),
    "distal_left": (0.40, 0.70, 0.90, 1.0),
    "proximal_right": (0.85, 0.33, 0.10, 1.0),
    "distal_right": (0.98, 0.62, 0.25, 1.0),
}

_JOINT_RANGE = 6.283185307179586  # +-2 pi [rad]: limits are not enforced by the dynamics


def _f(x: float) -> str:
    """Shortest text that reads back as the same float."""
    return repr(float(x))


def _visual_sizes(geometry: FiveBarGeometry) -> tuple[float, float]:
    lengths = [geometry.proximal_left.length, geometry.distal_left.length,
               geometry.proximal_right.length, geometry.distal_right.length]
    width = 0.08 * sum(lengths) / 4.0
    return width, width / 2.0  # (in-plane width, thickness) [m]


def _link_xml(name: str, link: Link, z: float, width: float, thickness: float) -> str:
    r, g, b, a = COLOURS[name]
    izz = link.inertia
    return f"""  <link name="{name}">
    <inertial>
      <origin xyz="{_f(link.com_distance)} 0 0" rpy="0 0 0"/>
      <mass value="{_f(link.mass)}"/>
      <inertia ixx="{_f(izz * 1e-3)}" ixy="0" ixz="0" iyy="{_f(izz)}" iyz="0" izz="{_f(izz)}"/>
    </inertial>
    <visual>
      <origin xyz="{_f(link.length / 2.0)} 0 {_f(z)}" rpy="0 0 0"/>
      <geometry>
        <box size="{_f(link.length)} {_f(width)} {_f(thickness)}"/>
      </geometry>
      <material name="{name}_colour">
        <color rgba="{r} {g} {b} {a}"/>
      </material>
    </visual>
  </link>
"""


def urdf_xml(geometry: FiveBarGeometry) -> str:
    """Return the URDF of the five-bar's tree.

    Args:
        geometry: The five-bar.

    Returns:
        URDF text (two open chains, a ``tip_left`` / ``tip_right`` frame at each distal
        tip, box visuals with colours, joint effort and velocity limits; with motors, each
        motor joint's ``<dynamics damping friction>`` (viscous and Coulomb friction) and
        its motor's finite torque limit as the effort limit). The rotor inertia has no
        URDF element: it is in the sidecar only.
    """
    width, thickness = _visual_sizes(geometry)
    (xl, _), (xr, _) = geometry.motor_positions
    r, g, b, a = COLOURS["base"]
    plate = geometry.base_separation + 2.0 * width
    parts = [
        '<?xml version="1.0"?>\n',
        f"<!-- Planar five-bar '{geometry.name}' written by pinfivebar. The loop closure and\n"
        "     the motors are declared in the sidecar YAML beside this file. -->\n",
        f'<robot name="{geometry.name}">\n',
        f"""  <link name="base">
    <visual>
      <origin xyz="0 0 {_f(-2.0 * thickness)}" rpy="0 0 0"/>
      <geometry>
        <box size="{_f(plate)} {_f(2.0 * width)} {_f(thickness)}"/>
      </geometry>
      <material name="base_colour">
        <color rgba="{r} {g} {b} {a}"/>
      </material>
    </visual>
  </link>
""",
    ]
    legs = (
        ("left", xl, geometry.proximal_left, geometry.distal_left, 0.0, 1.2),
        ("right", xr, geometry.proximal_right, geometry.distal_right, -1.2, 2.4),
    )
    motors = geometry.motors or (None, None)
    for (side, x_motor, proximal, distal, z_prox, z_dist), motor in zip(legs, motors,
                                                                        strict=True):
        limit = (f'<limit lower="{_f(-_JOINT_RANGE)}" upper="{_f(_JOINT_RANGE)}" '
                 f'effort="{{effort}}" velocity="{_f(geometry.motor_velocity_limit)}"/>')
        parts.append(_link_xml(f"proximal_{side}", proximal, z_prox * thickness, width, thickness))
        parts.append(_link_xml(f"distal_{side}", distal, z_dist * thickness, width, thickness))
        parts.append(f'  <link name="tip_{side}"/>\n')
        parts.append(f"""  <joint name="motor_{side}" type="revolute">
    <parent link="base"/>
    <child link="proximal_{side}"/>
    <origin xyz="{_f(x_motor)} 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    {limit.format(effort=_f(motor_effort_limit(geometry, motor)))}{_dynamics_xml(motor)}
  </joint>
  <joint name="passive_{side}" type="revolute">
    <parent link="proximal_{side}"/>
    <child link="distal_{side}"/>
    <origin xyz="{_f(proximal.length)} 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    {limit.format(effort="0.0")}
  </joint>
  <joint name="tip_{side}_fixed" type="fixed">
    <parent link="distal_{side}"/>
    <child link="tip_{side}"/>
    <origin xyz="{_f(distal.length)} 0 0" rpy="0 0 0"/>
  </joint>
""")
    parts.append("</robot>\n")
    return "".join(parts)


def motor_effort_limit(geometry: FiveBarGeometry, motor: MotorModel | None) -> float:
    """A motor joint's effort limit [N m] in the URDF and MJCF.

    Its motor's torque limit if finite, else the geometry's ``motor_effort_limit`` (a
    URDF holds finite numbers; the sidecar's ``motors:`` entry carries a limit of inf).
    """
    if motor is None or motor.torque_limit is None or math.isinf(motor.torque_limit):
        return geometry.motor_effort_limit
    return motor.torque_limit


def _dynamics_xml(motor: MotorModel | None) -> str:
    """A motor joint's ``<dynamics damping friction>`` ("" without a motor).

    Its motor's viscous and Coulomb friction, for every URDF reader (pinfivebar reads
    them from the sidecar too).
    """
    if motor is None:
        return ""
    return (f'\n    <dynamics damping="{_f(motor.viscous_friction)}" '
            f'friction="{_f(motor.coulomb_friction)}"/>')


def sidecar_yaml(geometry: FiveBarGeometry) -> str:
    """Return the sidecar declaring the loop closure, the motors and gravity.

    Args:
        geometry: The five-bar.
    """
    gx, gy, gz = (_f(g) for g in geometry.gravity)
    return (
        "# Loop closure and motors of the URDF beside this file (Extended-URDF sidecar,\n"
        "# Gepetto example-parallel-robots convention). 'gravity' [m/s^2] is pinfivebar's.\n"
        f"closed_loop: [['{CLOSURE_FRAMES[0]}', '{CLOSURE_FRAMES[1]}']]\n"
        "type: ['3d']\n"
        f"name_mot: ['{MOTOR_JOINTS[0]}', '{MOTOR_JOINTS[1]}']\n"
        f"gravity: [{gx}, {gy}, {gz}]\n"
        + _motors_yaml(geometry)
    )


def _motors_yaml(geometry: FiveBarGeometry) -> str:
    """The sidecar's ``motors:`` entry (pinfivebar's), or "" for ideal motors."""
    if geometry.motors is None:
        return ""
    lines = ["# Motors behind their gearboxes (pinfivebar.MotorModel fields; SI, joint side\n"
             "# except the rotor inertia, motor side).\n", "motors:\n"]
    for joint, motor in zip(MOTOR_JOINTS, geometry.motors, strict=True):
        fields = ", ".join(f"{k}: {_yaml_value(v)}" for k, v in motor.as_dict().items())
        lines.append(f"  {joint}: {{{fields}}}\n")
    return "".join(lines)


def _yaml_value(value: float | str | None) -> str:
    """A float as YAML 1.1 reads it back exactly (``1e-05`` would be a string there)."""
    if value is None:
        return "null"
    if isinstance(value, str):
        return value
    text = _f(value)
    mantissa, _, exponent = text.partition("e")
    if exponent and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text
