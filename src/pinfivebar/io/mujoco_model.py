r"""The Pinocchio model of an MJCF file, built from MuJoCo's own compilation of it.

MuJoCo's compiler gives a file its MuJoCo meaning -- defaults and classes, ``<frame>``
elements, every way of writing an orientation, ``fromto`` geoms, ``autolimits``, and the
inertias it computes from the geoms (``inertiafromgeom``, ``inertiagrouprange``, mesh
volumes, densities, ``boundmass``) -- so pinfivebar lets MuJoCo compile the file
(:func:`compile_mjcf`) and reads the compiled ``MjModel`` (:func:`pinocchio_tree`):

- each body with one joint (``body_pos``, ``body_quat``, ``jnt_pos``, ``jnt_axis`` and
  the reference position ``qpos0``) becomes a Pinocchio joint of the same name, so that
  the tree configuration is MuJoCo's ``qpos``; a body without a joint is welded to its
  parent's joint (its inertia appended), as bodies under ``<worldbody>`` are welded to the
  world -- one root body per chain is fine;
- a body's inertia is MuJoCo's ``body_mass``, ``body_ipos`` and principal inertia
  ``body_inertia`` along ``body_iquat``;
- each site becomes a frame of its name;
- ``dof_armature``, ``dof_damping`` and ``dof_frictionloss`` become the model's
  ``armature``, ``damping`` and ``friction`` (zero where ``<flag>`` disables them), the
  ranges of limited joints its position limits (which the dynamics do not enforce, as
  for a URDF);
- the torque limit of an actuated joint is what MuJoCo lets its actuators apply
  (:func:`actuator_torque_range`), the joint's ``actuatorfrcrange`` included;
- gravity is ``<option gravity>`` (zero if ``<flag gravity="disable"/>``);
- MuJoCo has no speed limits: a joint's is pinfivebar's ``<custom><numeric>``
  :data:`VELOCITY_LIMIT_KEY` (one number, or one per degree of freedom), else none
  (inf).

What pinfivebar cannot model is refused with the reason, rather than loaded with other
dynamics than MuJoCo's: ball and free joints, a body with several joints, joint springs
(``stiffness``) and polynomial damping, gravity compensation (``gravcomp``), actuators on
tendons, sites or bodies, torque ranges that are not symmetric about 0, equalities other
than one ``connect``, and an inactive ``connect``.

MuJoCo is an optional dependency of pinfivebar (``pip install "pinfivebar[mujoco]"``):
only loading an MJCF needs it (:func:`import_mujoco`); writing one does not.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import PinFiveBarError, RobotFileError

__all__ = ["VELOCITY_LIMIT_KEY", "MujocoTree", "actuator_torque_range", "compile_mjcf",
           "import_mujoco", "pinocchio_tree"]

#: Name of the MJCF ``<custom><numeric>`` holding the joints' speed limit [rad/s].
VELOCITY_LIMIT_KEY = "pinfivebar_velocity_limit"
#: MuJoCo's joint types (``mjtJoint``) that are not one degree of freedom.
_MULTI_DOF = {0: "free", 1: "ball"}
_SLIDE, _HINGE = 2, 3
#: MuJoCo's transmission types (``mjtTrn``) by number, for messages.
_TRANSMISSIONS = {0: "joint", 1: "joint in parent frame", 2: "slider-crank", 3: "tendon",
                  4: "site", 5: "body"}
_EQUALITIES = {0: "connect", 1: "weld", 2: "joint", 3: "tendon"}
_OBJ_BODY, _OBJ_SITE = 1, 6  # mjtObj values of eq_objtype
_ALIGNED = {(1.0, 0.0, 0.0): (pin.JointModelRX, pin.JointModelPX),
            (0.0, 1.0, 0.0): (pin.JointModelRY, pin.JointModelPY),
            (0.0, 0.0, 1.0): (pin.JointModelRZ, pin.JointModelPZ)}


class MujocoTree(NamedTuple):
    """The tree of an MJCF as Pinocchio sees it, with its loop closure and motors.

    Attributes:
        model: Pinocchio model of the tree (joints in MuJoCo's order: ``q`` is ``qpos``).
        closure_frames: The two frames of the ``connect`` equality, or None (no equality).
        motor_joints: The joints the actuators drive, in the order of the actuators.
    """

    model: pin.Model
    closure_frames: tuple[str, str] | None
    motor_joints: list[str]


def import_mujoco() -> Any:
    """The ``mujoco`` module, or an error saying how to install it.

    Raises:
        PinFiveBarError: If MuJoCo is not installed.
    """
    try:
        import mujoco
    except ImportError as exc:
        raise PinFiveBarError(
            "loading an MJCF file needs MuJoCo, whose compiler gives the file its meaning "
            "(inertias from geoms, defaults, frames): pip install \"pinfivebar[mujoco]\" "
            "(or pip install mujoco); writing one (write_mjcf) does not") from exc
    return mujoco


def compile_mjcf(path: Path) -> Any:
    """MuJoCo's compiled model (``mujoco.MjModel``) of an MJCF file.

    Raises:
        PinFiveBarError: If MuJoCo is not installed.
        RobotFileError: With MuJoCo's message, if it cannot compile the file.
    """
    mujoco = import_mujoco()
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        reason = "; ".join(line.strip() for line in str(exc).removeprefix("Error: ").splitlines()
                           if line.strip())
        raise RobotFileError(f"MuJoCo cannot compile the MJCF {path}: {reason}") from exc


def _name(mj: Any, kind: str, i: int) -> str:
    """Name of MuJoCo object ``i`` of ``kind`` ("body", "joint", ...), or ``<kind><i>``."""
    return getattr(mj, kind)(i).name or f"{kind}{i}"


def _se3(quat: np.ndarray, pos: np.ndarray) -> pin.SE3:
    """The placement of MuJoCo's ``(quat (w, x, y, z), pos)``."""
    w, x, y, z = (float(c) for c in quat)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.array(pos, dtype=float))


def _disabled(mj: Any, flag: str) -> bool:
    """True if ``<flag>`` disables ``mjDSBL_<flag>`` (a flag this MuJoCo lacks: False)."""
    import mujoco

    bit = getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag}", None)
    return bit is not None and bool(int(mj.opt.disableflags) & int(bit))


def _check_supported(mj: Any, path: Path) -> None:
    """Refuse what pinfivebar's dynamics cannot reproduce, naming it."""
    for b in range(1, mj.nbody):
        if mj.body_jntnum[b] > 1:
            joints = [_name(mj, "joint", j) for j in
                      range(mj.body_jntadr[b], mj.body_jntadr[b] + mj.body_jntnum[b])]
            raise RobotFileError(
                f"{path}: body {_name(mj, 'body', b)!r} has {mj.body_jntnum[b]} joints "
                f"{joints}; pinfivebar reads one hinge or slide joint per body (nest a "
                "body per joint)")
        if mj.body_gravcomp[b] != 0.0:
            raise RobotFileError(
                f"{path}: body {_name(mj, 'body', b)!r} has gravity compensation (gravcomp="
                f"{mj.body_gravcomp[b]:g}), which pinfivebar's dynamics do not have; "
                "remove it")
    springs = not _disabled(mj, "SPRING")
    for j in range(mj.njnt):
        kind = int(mj.jnt_type[j])
        if kind in _MULTI_DOF:
            raise RobotFileError(
                f"{path}: joint {_name(mj, 'joint', j)!r} is a {_MULTI_DOF[kind]} joint; "
                "pinfivebar reads hinge and slide joints (one degree of freedom each)")
        stiffness = [float(mj.jnt_stiffness[j])]
        if hasattr(mj, "jnt_stiffnesspoly"):
            stiffness += [float(k) for k in mj.jnt_stiffnesspoly[j]]
        if springs and any(stiffness):
            raise RobotFileError(
                f"{path}: joint {_name(mj, 'joint', j)!r} has a spring (stiffness "
                f"{stiffness[0]:g}), which pinfivebar's dynamics do not have; remove it or "
                "set stiffness=\"0\"")
    if hasattr(mj, "dof_dampingpoly") and np.any(np.asarray(mj.dof_dampingpoly) != 0.0) \
            and not _disabled(mj, "DAMPER"):
        dof = int(np.flatnonzero(np.any(np.asarray(mj.dof_dampingpoly) != 0.0, axis=1))[0])
        raise RobotFileError(
            f"{path}: joint {_name(mj, 'joint', int(mj.dof_jntid[dof]))!r} has polynomial "
            "damping (dampingpoly), which pinfivebar's dynamics do not have (linear damping "
            "only)")


def _build_tree(mj: Any, name: str) -> tuple[pin.Model, list[int], list[pin.SE3]]:
    """Pinocchio's tree of the bodies; per body, its joint and its placement in that joint.

    A body's joint frame is the body frame moved to the joint's anchor ``jnt_pos`` and
    turned by ``-qpos0`` about the axis (slid by ``-qpos0`` for a slide), so that
    Pinocchio's ``q`` is MuJoCo's ``qpos``: the body is then at ``T(-jnt_pos)`` in it.
    """
    model = pin.Model()
    model.name = name
    joint_of = [0] * mj.nbody
    in_joint = [pin.SE3.Identity()] * mj.nbody
    frame_of = [0] * mj.nbody
    for b in range(1, mj.nbody):
        parent = int(mj.body_parentid[b])
        placement = in_joint[parent] * _se3(mj.body_quat[b], mj.body_pos[b])
        if mj.body_jntnum[b] == 0:
            joint, frame, body_in_joint = joint_of[parent], frame_of[parent], placement
        else:
            j = int(mj.body_jntadr[b])
            anchor = np.array(mj.jnt_pos[j], dtype=float)
            axis = np.array(mj.jnt_axis[j], dtype=float)
            ref = float(mj.qpos0[mj.jnt_qposadr[j]])
            hinge = int(mj.jnt_type[j]) == _HINGE
            offset = (pin.SE3(pin.exp3(-ref * axis), np.zeros(3)) if hinge
                      else pin.SE3(np.eye(3), -ref * axis))
            aligned = _ALIGNED.get(tuple(axis.tolist()))
            joint_model = (aligned[0 if hinge else 1]() if aligned is not None
                           else pin.JointModelRevoluteUnaligned(axis) if hinge
                           else pin.JointModelPrismaticUnaligned(axis))
            joint = model.addJoint(joint_of[parent], joint_model,
                                   placement * pin.SE3(np.eye(3), anchor) * offset,
                                   _name(mj, "joint", j))
            frame = model.addJointFrame(joint, frame_of[parent])
            body_in_joint = pin.SE3(np.eye(3), -anchor)
        joint_of[b], in_joint[b] = joint, body_in_joint
        frame_of[b] = model.addBodyFrame(_name(mj, "body", b), joint, body_in_joint, frame)
        if joint != 0:
            principal = _se3(mj.body_iquat[b], mj.body_ipos[b])
            rotational = principal.rotation @ np.diag(mj.body_inertia[b]) @ principal.rotation.T
            inertia = pin.Inertia(float(mj.body_mass[b]), principal.translation,
                                  0.5 * (rotational + rotational.T))
            model.appendBodyToJoint(joint, inertia, body_in_joint)
    return model, joint_of, in_joint


def _add_sites(mj: Any, model: pin.Model, joint_of: list[int], in_joint: list[pin.SE3],
               path: Path, required: set[int]) -> None:
    """A frame per named site (and per site in ``required``, the closure's)."""
    for s in range(mj.nsite):
        name = mj.site(s).name
        if not name and s not in required:
            continue
        name = name or f"site{s}"
        b = int(mj.site_bodyid[s])
        if model.existFrame(name):
            if s in required:
                raise RobotFileError(
                    f"{path}: site {name!r} of the connect equality has the name of a body "
                    "or joint; pinfivebar names frames by their names, so rename the site")
            continue
        parent = model.getFrameId(_name(mj, "body", b)) if b else 0
        model.addFrame(pin.Frame(name, joint_of[b], parent,
                                 in_joint[b] * _se3(mj.site_quat[s], mj.site_pos[s]),
                                 pin.FrameType.OP_FRAME), False)


def _closure_frame(model: pin.Model, joint: int, placement: pin.SE3, name: str) -> str:
    """Name of an operational frame on ``joint`` at ``placement``, added if there is none."""
    for frame in model.frames:
        if frame.parentJoint == joint and frame.placement.isApprox(placement, 1e-12) \
                and frame.type == pin.FrameType.OP_FRAME:
            return frame.name
    if model.existFrame(name):
        raise RobotFileError(
            f"cannot add closure frame {name!r}: a frame of that name exists elsewhere")
    parent_frame = 0 if joint == 0 else model.getFrameId(model.names[joint],
                                                         pin.FrameType.JOINT)
    model.addFrame(pin.Frame(name, joint, parent_frame, placement, pin.FrameType.OP_FRAME),
                   False)
    return name


def _connect(mj: Any, path: Path) -> int | None:
    """Index of the file's one ``connect`` equality, or None without equalities."""
    if mj.neq == 0:
        return None
    kinds = [int(t) for t in mj.eq_type]
    welds = kinds.count(1)
    if welds:
        raise RobotFileError(
            f"{path}: weld equalities are not supported ({welds} found); pinfivebar "
            "closes a planar loop with one connect equality")
    others = [f"{_name(mj, 'equality', e)!r} ({_EQUALITIES.get(k, f'type {k}')})"
              for e, k in enumerate(kinds) if k != 0]
    if others:
        raise RobotFileError(
            f"{path}: equalities {others} are not supported; pinfivebar closes a loop with "
            "one connect equality")
    if len(kinds) > 1:
        raise RobotFileError(
            f"{path}: pinfivebar handles robots with exactly one loop, got {len(kinds)} "
            "connect equalities")
    if not mj.eq_active0[0]:
        raise RobotFileError(
            f"{path}: the connect equality {_name(mj, 'equality', 0)!r} is inactive "
            "(active=\"false\"), so MuJoCo leaves the loop open; activate it, or remove it "
            "for a serial robot")
    return 0


def _closure(mj: Any, model: pin.Model, joint_of: list[int], in_joint: list[pin.SE3],
             path: Path) -> tuple[str, str] | None:
    """The frames of the ``connect`` equality (its sites', or frames at its anchors)."""
    e = _connect(mj, path)
    kind = None if e is None else int(mj.eq_objtype[e])
    sites = set()
    if e is not None and kind == _OBJ_SITE:
        sites = {int(mj.eq_obj1id[e]), int(mj.eq_obj2id[e])}
    _add_sites(mj, model, joint_of, in_joint, path, sites)
    if e is None:
        return None
    a, b = int(mj.eq_obj1id[e]), int(mj.eq_obj2id[e])
    if kind == _OBJ_SITE:
        return model.frames[model.getFrameId(mj.site(a).name or f"site{a}")].name, \
            model.frames[model.getFrameId(mj.site(b).name or f"site{b}")].name
    if kind != _OBJ_BODY:
        raise RobotFileError(f"{path}: the connect equality joins objects of type {kind}; "
                             "pinfivebar reads a connect between two sites or two bodies")
    # body1's anchor, and where MuJoCo puts that point on body2 (its place at qpos0).
    data = np.asarray(mj.eq_data[e], dtype=float)
    return (_closure_frame(model, joint_of[a], in_joint[a] * pin.SE3(np.eye(3), data[0:3]),
                           "closure_a"),
            _closure_frame(model, joint_of[b], in_joint[b] * pin.SE3(np.eye(3), data[3:6]),
                           "closure_b"))


def _interval_sum(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    return a[0] + b[0], a[1] + b[1]


def actuator_torque_range(mj: Any, actuator: int) -> tuple[float, float]:
    r"""The joint torques [N m] (forces [N]) actuator ``actuator`` can apply, (low, high).

    MuJoCo's actuator force is ``gain * u + bias`` with ``u`` the control (or the
    activation, with activation dynamics), clamped to ``forcerange`` if force-limited;
    the joint receives ``gear`` times it. For a motor (fixed gain, no bias) ``u`` is
    bounded by ``ctrlrange`` (``actrange`` with activation dynamics); a servo's force
    (``<position>``, ``<velocity>``: a bias) depends on the state, so only its
    ``forcerange`` bounds it.

    .. math::

        \tau \in \mathrm{gear} \cdot \big(\mathrm{gain} \cdot [u_{lo}, u_{hi}]
        \cap [f_{lo}, f_{hi}]\big)
    """
    force = (-math.inf, math.inf)
    motor = int(mj.actuator_gaintype[actuator]) == 0 and int(mj.actuator_biastype[actuator]) == 0
    if motor:
        activation = int(mj.actuator_dyntype[actuator]) != 0
        limited = (bool(mj.actuator_actlimited[actuator]) if activation
                   else bool(mj.actuator_ctrllimited[actuator]) and not _disabled(mj, "CLAMPCTRL"))
        if limited:
            lo, hi = (mj.actuator_actrange if activation else mj.actuator_ctrlrange)[actuator]
            gain = float(mj.actuator_gainprm[actuator, 0])
            force = tuple(sorted((gain * float(lo), gain * float(hi))))  # type: ignore[assignment]
    if mj.actuator_forcelimited[actuator]:
        lo, hi = (float(f) for f in mj.actuator_forcerange[actuator])
        force = (max(force[0], lo), min(force[1], hi))
    gear = float(mj.actuator_gear[actuator, 0])
    ends = [gear * f if math.isfinite(f) else math.copysign(math.inf, gear * f) for f in force]
    return (min(ends), max(ends)) if gear != 0.0 else (0.0, 0.0)


def _motors(mj: Any, model: pin.Model, path: Path) -> list[str]:
    """The actuated joints; their torque limits written into ``model.effortLimit``."""
    ranges: dict[int, tuple[float, float]] = {}
    for a in range(mj.nu):
        kind = int(mj.actuator_trntype[a])
        if kind not in (0, 1):
            raise RobotFileError(
                f"{path}: actuator {_name(mj, 'actuator', a)!r} drives a "
                f"{_TRANSMISSIONS.get(kind, f'transmission of type {kind}')}; pinfivebar "
                "reads actuators on joints")
        j = int(mj.actuator_trnid[a, 0])
        ranges[j] = _interval_sum(ranges.get(j, (0.0, 0.0)), actuator_torque_range(mj, a))
    motors = []
    for j, (lo, hi) in ranges.items():
        if mj.jnt_actfrclimited[j]:  # the joint's clamp on its actuators' total torque
            low, high = (float(t) for t in mj.jnt_actfrcrange[j])
            lo, hi = max(lo, low), min(hi, high)
        name = _name(mj, "joint", j)
        if not (lo < 0.0 < hi) or abs(lo + hi) > 1e-12 * max(1.0, hi):
            raise RobotFileError(
                f"{path}: the actuators of joint {name!r} apply torques in [{lo:g}, {hi:g}] "
                "(gear x ctrlrange, forcerange, actuatorfrcrange); pinfivebar's motor limits "
                "are symmetric, |tau| <= limit: make the range symmetric about 0")
        i = int(model.joints[model.getJointId(name)].idx_v)
        model.effortLimit[i] = hi
        model.upperEffortLimit[i], model.lowerEffortLimit[i] = hi, -hi
        motors.append(name)
    return motors


def _speed_limits(mj: Any, path: Path) -> np.ndarray:
    """The joints' speed limits [rad/s] (inf: none), from :data:`VELOCITY_LIMIT_KEY`."""
    for k in range(mj.nnumeric):
        if mj.numeric(k).name == VELOCITY_LIMIT_KEY:
            data = np.array(mj.numeric(k).data, dtype=float)
            if data.size not in (1, mj.nv) or not np.all(data > 0.0):
                raise RobotFileError(
                    f"{path}: custom numeric {VELOCITY_LIMIT_KEY!r} must hold one speed limit "
                    f"> 0 [rad/s] for every joint or one per joint ({mj.nv}), got "
                    f"{data.tolist()}")
            return np.broadcast_to(data, (mj.nv,)).copy()
    return np.full(mj.nv, math.inf)


def pinocchio_tree(mj: Any, path: Path) -> MujocoTree:
    """The Pinocchio model of a compiled MJCF, its loop closure and its motors.

    Args:
        mj: MuJoCo's compiled model of the file (:func:`compile_mjcf`).
        path: The file (named in messages).

    Returns:
        The tree, with MuJoCo's inertias, armature, damping, friction, gravity, torque
        limits of the actuated joints and the file's speed limits.

    Raises:
        RobotFileError: On what pinfivebar cannot model (see the module's docstring).
    """
    _check_supported(mj, path)
    names = bytes(mj.names)
    model, joint_of, in_joint = _build_tree(mj, names[:names.index(b"\0")].decode())
    closure = _closure(mj, model, joint_of, in_joint, path)
    dofs = np.asarray(mj.jnt_dofadr, dtype=int)  # Pinocchio's joint j + 1 is MuJoCo's j
    model.armature[:] = np.asarray(mj.dof_armature)[dofs]
    if not _disabled(mj, "DAMPER"):
        model.damping[:] = np.asarray(mj.dof_damping)[dofs]
    if not _disabled(mj, "FRICTIONLOSS"):
        model.friction[:] = np.asarray(mj.dof_frictionloss)[dofs]
    model.upperDryFrictionLimit[:] = model.friction
    model.lowerDryFrictionLimit[:] = -model.friction
    for j in range(mj.njnt):
        if mj.jnt_limited[j]:
            model.lowerPositionLimit[j], model.upperPositionLimit[j] = mj.jnt_range[j]
    model.effortLimit[:] = math.inf
    model.upperEffortLimit[:], model.lowerEffortLimit[:] = math.inf, -math.inf
    model.velocityLimit[:] = _speed_limits(mj, path)
    model.upperVelocityLimit[:] = model.velocityLimit
    model.lowerVelocityLimit[:] = -model.velocityLimit
    gravity = np.zeros(3) if _disabled(mj, "GRAVITY") else np.array(mj.opt.gravity, dtype=float)
    model.gravity = pin.Motion(gravity, np.zeros(3))
    motors = _motors(mj, model, path)
    return MujocoTree(model, closure, motors)
