r"""Motors behind gearboxes: rotor inertia, friction and torque limits of each actuated joint.

A :class:`MotorModel` describes one motor as the joint sees it through its gearbox:

- the rotor's inertia ``I_r`` [kg m^2] (motor side) reflected through the gear ratio ``N``
  adds ``N^2 I_r`` to the joint's diagonal of the mass matrix: Pinocchio's *armature*,
  which ``crba``, ``rnea`` and ``constraintDynamics`` include;
- viscous friction ``b`` [N m s/rad] and Coulomb friction ``c`` [N m], joint side, oppose
  the joint's speed: ``tau_f = b v + c sign(v)``; they go to Pinocchio's ``damping`` and
  ``friction`` vectors of the model (the ones a URDF's ``<dynamics damping friction>``
  fills for the passive joints);
- the torque limit [N m], joint side: the model's ``effortLimit`` (the simulator's
  default saturation).

How friction enters the simulation (both backends, :mod:`pinfivebar.backends`): the
viscous term at every integrator stage, as a torque ``-b v`` of the stage's speeds; the
Coulomb term once per step by *maximal dissipation* (a time-stepping stick/slip law, as
in Moreau's and Stewart-Trinkle's schemes). With ``v_free`` the motor speeds one step
``h`` ahead without Coulomb friction and ``H`` the mass matrix in motor coordinates, the
speeds after the step are

.. math::

    v^+ = \arg\min_v \tfrac12 (v - v_{free})^T H (v - v_{free})
          + h \sum_j c_j |s_j^T v|

(``s_j``: row ``j`` of ``S``, the speed of joint ``j``), solved exactly (a convex problem
in ``n`` motor speeds: the minimum over the faces where each joint slides forward,
backward or sticks). The friction torque ``H (v_free - v^+) / h`` is then held over the
step, like a control torque. A joint whose driving torque stays below ``c`` sticks
exactly (its speed is driven to zero at every step, no chattering and no creep); a
sliding joint gets ``c sign(v)``. The friction torque changes only at step boundaries, so
the law is first order in time where a joint starts or stops sliding.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInputError

__all__ = [
    "COULOMB_DEADBAND",
    "MotorModel",
    "apply_motors",
    "check_motors",
    "coulomb_sign",
    "friction_torque",
    "motors_match",
]


def _nonnegative(value: Any, name: str, unit: str, allow_inf: bool = False) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"MotorModel {name} must be a number [{unit}], got {value!r}"
                                ) from exc
    if math.isnan(out) or (math.isinf(out) and not allow_inf) or out < 0.0:
        valid = ">= 0 (inf: none)" if allow_inf else "finite and >= 0"
        raise InvalidInputError(f"MotorModel {name} must be {valid} [{unit}], got {value!r}")
    return out


@dataclass(frozen=True)
class MotorModel:
    """One motor with its gearbox, as the joint it drives sees it.

    Attributes:
        rotor_inertia: Inertia of the rotor about its axis, motor side [kg m^2].
        gear_ratio: Motor turns per joint turn [-] (> 0; 1 for a direct drive).
        viscous_friction: Viscous friction coefficient, joint side [N m s/rad].
        coulomb_friction: Coulomb (dry) friction torque, joint side [N m].
        torque_limit: Largest joint torque the motor gives, joint side [N m] (inf: none;
            None: keep the robot's, the URDF's effort limit).
    """

    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    torque_limit: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotor_inertia",
                           _nonnegative(self.rotor_inertia, "rotor_inertia", "kg m^2"))
        ratio = _nonnegative(self.gear_ratio, "gear_ratio", "-")
        if ratio == 0.0:
            raise InvalidInputError(
                f"MotorModel gear_ratio must be > 0 [-], got {self.gear_ratio!r}")
        object.__setattr__(self, "gear_ratio", ratio)
        object.__setattr__(self, "viscous_friction",
                           _nonnegative(self.viscous_friction, "viscous_friction", "N m s/rad"))
        object.__setattr__(self, "coulomb_friction",
                           _nonnegative(self.coulomb_friction, "coulomb_friction", "N m"))
        if self.torque_limit is not None:
            limit = _nonnegative(self.torque_limit, "torque_limit", "N m", allow_inf=True)
            if limit == 0.0:
                raise InvalidInputError(f"MotorModel torque_limit must be > 0 (inf: none) "
                                        f"[N m], got {self.torque_limit!r}")
            object.__setattr__(self, "torque_limit", limit)

    @property
    def reflected_inertia(self) -> float:
        """The rotor's inertia seen at the joint, ``gear_ratio^2 rotor_inertia`` [kg m^2]."""
        return self.gear_ratio ** 2 * self.rotor_inertia

    def as_dict(self) -> dict[str, float | str | None]:
        """The fields as a plain mapping for YAML/JSON (a torque limit of inf as "inf")."""
        out = asdict(self)
        if out["torque_limit"] is not None and math.isinf(out["torque_limit"]):
            out["torque_limit"] = "inf"
        return out

    @classmethod
    def from_dict(cls, values: object) -> MotorModel:
        """A motor from a mapping of its fields (the sidecar's ``motors:`` entries).

        Raises:
            InvalidInputError: On a value that is not a mapping, an unknown key or a bad value.
        """
        if not isinstance(values, dict):
            raise InvalidInputError(
                f"a motor must be a mapping of {sorted(_FIELDS)}, got {values!r}")
        unknown = sorted(set(values) - set(_FIELDS))
        if unknown:
            raise InvalidInputError(
                f"unknown motor fields {unknown}; valid fields: {sorted(_FIELDS)}")
        kwargs = dict(values)
        if kwargs.get("torque_limit") == "inf":
            kwargs["torque_limit"] = math.inf
        return cls(**kwargs)


_FIELDS = ("rotor_inertia", "gear_ratio", "viscous_friction", "coulomb_friction",
           "torque_limit")


def check_motors(motors, n: int) -> tuple[MotorModel, ...]:
    """``motors`` as a tuple of n MotorModel (one given: the same for all)."""
    if isinstance(motors, MotorModel):
        return (motors,) * n
    if not isinstance(motors, (tuple, list)) or not all(isinstance(m, MotorModel) for m in motors):
        raise InvalidInputError(
            f"motors must be a pinfivebar.MotorModel or a list of {n} of them, got {motors!r}")
    if len(motors) != n:
        raise InvalidInputError(f"motors must list one MotorModel per motor ({n}), got "
                                f"{len(motors)}")
    return tuple(motors)


def apply_motors(model: pin.Model, motor_joints: tuple[str, ...],
                  motors: tuple[MotorModel, ...]) -> pin.Model:
    """A copy of ``model`` with the motors' armature, friction and limits on their joints."""
    out = pin.Model(model)
    names = list(out.names)
    for joint, motor in zip(motor_joints, motors, strict=True):
        if joint not in names:  # _read_topology reports it with the valid names
            return out
        i = int(out.joints[out.getJointId(joint)].idx_v)
        out.armature[i] = motor.reflected_inertia
        out.damping[i] = motor.viscous_friction
        out.friction[i] = motor.coulomb_friction
        out.upperDryFrictionLimit[i] = motor.coulomb_friction
        out.lowerDryFrictionLimit[i] = -motor.coulomb_friction
        if motor.torque_limit is not None:
            out.effortLimit[i] = motor.torque_limit
            out.upperEffortLimit[i] = motor.torque_limit
            out.lowerEffortLimit[i] = -motor.torque_limit
    return out


def motors_match(model: pin.Model, idx: np.ndarray, motors: tuple[MotorModel, ...]) -> bool:
    """True if the model's motor-joint arrays hold the motors' values."""
    for i, motor in zip(idx.tolist(), motors, strict=True):
        limit_ok = motor.torque_limit is None or model.effortLimit[i] == motor.torque_limit
        if not (model.armature[i] == motor.reflected_inertia
                and model.damping[i] == motor.viscous_friction
                and model.friction[i] == motor.coulomb_friction and limit_ok):
            return False
    return True


#: Joint speed [rad/s] up to which :func:`friction_torque` counts a joint as at rest (no
#: Coulomb torque): a joint the simulator holds stuck moves at round-off speeds (1e-14
#: rad/s), whose sign is noise. The compiled engine's laws use the same value
#: (``_engine.COULOMB_DEADBAND``).
COULOMB_DEADBAND = 1e-9


def coulomb_sign(v_tree: np.ndarray) -> np.ndarray:
    """sign(v) of each joint speed [rad/s], 0 within :data:`COULOMB_DEADBAND` of rest."""
    return np.where(np.abs(v_tree) > COULOMB_DEADBAND, np.sign(v_tree), 0.0)


def friction_torque(model: pin.Model, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The joints' friction in motor coordinates at a sliding state [N m], shape (n,).

    ``S^T (b * v_tree + c * sign(v_tree))`` with ``v_tree = S v`` and the joints'
    viscous ``b`` (``model.damping``) and Coulomb ``c`` (``model.friction``) coefficients;
    a joint within :data:`COULOMB_DEADBAND` of rest gets no Coulomb torque.

    Args:
        model: Pinocchio model of the tree.
        s: Map S from motor to tree speeds at the configuration, shape (nv, n).
        v: Motor speeds [rad/s], shape (n,).
    """
    v_tree = s @ v
    return s.T @ (np.asarray(model.damping) * v_tree
                  + np.asarray(model.friction) * coulomb_sign(v_tree))
