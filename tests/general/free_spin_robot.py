"""A five-bar in Gepetto's ``5bar_linkage`` convention, whose welded tip body spins freely.

Written here, independently of pinfivebar, as example-parallel-robots writes it: a URDF
of the tree (proximal links on the motors ``mot1``, ``mot2``; distal links on the
passive elbows ``passive1``, ``passive2``; on each distal link a revolute tip joint
``tip1``, ``tip2`` and a small tip body, ``tip_body_A``, ``tip_body_B``, carrying the
closure frames ``closedloop1_A``, ``closedloop1_B`` at the tip point) and the sidecar
``robot.yaml`` that welds the two frames (``6d``). Every link frame is parallel to the
world's and every axis is z, so q = 0 is the assembled pose of
:func:`cad_robots.planar_pose` in the x-y plane, with both closure frames at the tip in
the world's orientation (coincident). A frame ``spin_marker`` sits on tip body A off
the axis.

The weld makes the two tip bodies one body hung on both tip joints, whose axes
coincide: it turns freely about the tip axis. Six joints, rank 3 (the planar weld),
mobility 3, two motors. Each tip body has an inertia about the axis and its centre of
mass off the axis, so the spin couples to the rest of the loop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from cad_robots import LINK, TINY, planar_pose

#: The tip bodies: mass [kg], isotropic inertia about the centre [kg m^2] and the
#: centre's offset from the tip axis in the link frame [m].
TIP = {"tip_body_A": (0.06, 1e-4, (0.02, 0.0, 0.0)), "tip_body_B": (0.04, 5e-5, (0.0, -0.015, 0.0))}
#: A frame on tip body A, 3 cm off the tip axis (the free spin moves it).
MARKER = "spin_marker"
#: The sidecar, in the Extended-URDF convention.
SIDECAR = ("closed_loop: [['closedloop1_A', 'closedloop1_B']]\n"
           "type: ['6d']\n"
           "name_mot: ['mot1', 'mot2']\n")


def _inertial(mass: float, inertia: float, com) -> str:
    com = " ".join(f"{c:.17g}" for c in com)
    return (f'<inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{mass:.17g}"/>'
            f'<inertia ixx="{inertia:.17g}" ixy="0" ixz="0" iyy="{inertia:.17g}" iyz="0" '
            f'izz="{inertia:.17g}"/></inertial>')


def urdf_text(tip: dict | None = None, marker: bool = True) -> str:
    """The tree's URDF.

    Args:
        tip: Other tip bodies, as in :data:`TIP`.
        marker: Write the :data:`MARKER` frame, a 1e-9 kg link off the tip axis.
    """
    tip = TIP if tip is None else tip
    pose = {k: np.append(v, 0.0) for k, v in planar_pose().items()}
    links = [("base_link", 5.0, 0.1, (0.0, 0.0, 0.0))]
    joints = []

    def chain(side: str, motor: str, passive: str, tip_joint: str, body: str, frame: str,
              base: str, elbow: str) -> None:
        for name, parent, joint, start, end, kind in (
                (f"proximal_{side}", "base_link", motor, pose[base], pose[elbow], "proximal"),
                (f"distal_{side}", f"proximal_{side}", passive, pose[elbow], pose["tip"],
                 "distal")):
            mass, inertia = LINK[kind]
            links.append((name, mass, inertia, tuple((end - start) / 2.0)))
            joints.append((joint, "revolute", parent, name, start))
        mass, inertia, com = tip[body]
        links.append((body, mass, inertia, com))
        joints.append((tip_joint, "revolute", f"distal_{side}", body, pose["tip"]))
        links.append((frame, TINY, 0.0, (0.0, 0.0, 0.0)))
        joints.append((f"{frame}_fixed", "fixed", body, frame, pose["tip"]))
        if side == "1" and marker:  # a mark on the spinning body, off its axis
            links.append((MARKER, TINY, 0.0, (0.0, 0.0, 0.0)))
            joints.append((f"{MARKER}_fixed", "fixed", body, MARKER,
                           pose["tip"] + np.array([0.03, 0.0, 0.0])))

    chain("1", "mot1", "passive1", "tip1", "tip_body_A", "closedloop1_A", "base_left",
          "elbow_left")
    chain("2", "mot2", "passive2", "tip2", "tip_body_B", "closedloop1_B", "base_right",
          "elbow_right")
    where = {"base_link": np.zeros(3)}
    for _, _, _, child, origin in joints:
        where[child] = origin
    out = ['<robot name="5bar_linkage">']
    for name, mass, inertia, com in links:
        out.append(f'  <link name="{name}">{_inertial(mass, inertia, com)}</link>')
    for name, kind, parent, child, origin in joints:
        xyz = " ".join(f"{x:.17g}" for x in origin - where[parent])
        out.append(f'  <joint name="{name}" type="{kind}"><origin xyz="{xyz}" rpy="0 0 0"/>'
                   f'<parent link="{parent}"/><child link="{child}"/>')
        if kind == "revolute":
            out.append('    <axis xyz="0 0 1"/>'
                       '<limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def write(directory: Path, tip: dict | None = None, sidecar: str = SIDECAR,
          gravity: tuple[float, float, float] | None = None, marker: bool = True) -> Path:
    """Write ``<directory>/robot.urdf`` and ``robot.yaml`` beside it; the URDF's path."""
    directory.mkdir(parents=True, exist_ok=True)
    urdf = directory / "robot.urdf"
    urdf.write_text(urdf_text(tip, marker))
    extra = "" if gravity is None else f"gravity: [{', '.join(map(str, gravity))}]\n"
    (directory / "robot.yaml").write_text(sidecar + extra)
    return urdf
