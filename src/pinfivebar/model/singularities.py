r"""Serial (type 1) and parallel (type 2) singularities of a five-bar.

Write ``A_k`` for a motor axis, ``E_k`` for the elbow (passive joint) of leg ``k`` and
``P`` for the endpoint. Differentiating the two leg constraints ``|P - E_k| = l_{2k}``
gives ``A_x xdot = B theta_dot`` with

.. math::

    A_x = \begin{bmatrix} (P - E_L)^T \\ (P - E_R)^T \end{bmatrix}, \qquad
    B = \operatorname{diag}\big((E_k - A_k) \times (P - E_k)\big),

so that the endpoint Jacobian is ``J = A_x^{-1} B`` (up to the signs of the motor axes).

- **Type 1** (serial): ``det B = 0``: a leg is fully stretched or folded and the endpoint
  loses a direction of motion. ``det B`` is the product of the legs' own serial Jacobian
  determinants (tip with respect to the leg's motor and passive joint).
- **Type 2** (parallel): ``det A_x = 0``: the distal links are aligned, the passive part
  ``J_p`` of the closure Jacobian is singular and the loop gains an uncontrolled motion.

The measures below are these determinants made dimensionless by the link lengths:

.. math::

    s_k = \frac{(P - A_k) \times (E_k - A_k)}{l_{1k} l_{2k}}, \qquad
    \text{type1} = \min_k |s_k|, \qquad
    \text{type2} = \frac{(P - E_L) \times (P - E_R)}{l_{2L} l_{2R}},

so that ``det B = l_{1L} l_{2L} l_{1R} l_{2R} s_L s_R`` and
``det A_x = l_{2L} l_{2R} type2``. ``s_k`` is the sine of leg ``k``'s elbow angle (the
normalised determinant of the leg's own Jacobian) and its sign is the leg's
working-mode sign; the sign of ``type2`` is the assembly mode (see
:mod:`pinfivebar.model.modes`). For the tutorial's parallelogram
``det J = l^2 sin(q_R - q_L) = l^2 s_L s_R / type2``. The values come from Pinocchio's
frame Jacobians at the closed tree configuration, and use the same definitions as the
batch checks of :func:`pinfivebar.model.kinematics.five_bar_path` and the workspace
grid of :func:`pinfivebar.model.workspace.five_bar_solution`.

:func:`five_bar_measures` takes the model data (the Pinocchio model and data, the legs,
the indices and a closed tree configuration); :mod:`pinfivebar.robot.singularities`
applies it to a robot's motor angles and checks paths.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .legs import Legs

__all__ = ["DEFAULT_TOLERANCE", "PathMeasures", "SingularityMeasures", "five_bar_measures"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Default tolerance on the dimensionless measures (|type1|, |type2|).
DEFAULT_TOLERANCE = 1e-2


class SingularityMeasures(NamedTuple):
    """How far one configuration is from the two kinds of singularity.

    Attributes:
        type1: ``min(|s_L|, |s_R|)`` (dimensionless, in [0, 1]); 0 at a serial
            singularity (a leg stretched or folded).
        type2: Normalised ``det A_x`` = sine of the angle between the distal links
            (dimensionless, in [-1, 1]); 0 at a parallel singularity. Its sign is the
            assembly mode.
        condition_number: Condition number of the endpoint Jacobian in motor
            coordinates (dimensionless, >= 1; ``inf`` at a type 2 singularity).
        legs: ``(s_L, s_R)``, the sines of the elbow angles [-]; their signs are the
            working mode.
    """

    type1: float
    type2: float
    condition_number: float
    legs: tuple[float, float]


class PathMeasures(NamedTuple):
    """Motor angles and singularity measures along a checked endpoint path.

    Attributes:
        q: Motor angles [rad], shape (N, 2), from the robot's inverse kinematics.
        type1: Type 1 measure at each sample, shape (N,).
        type2: Type 2 measure at each sample, shape (N,).
        condition_number: Condition number of the Jacobian at each sample, shape (N,).
    """

    q: np.ndarray
    type1: np.ndarray
    type2: np.ndarray
    condition_number: np.ndarray


def five_bar_measures(model: pin.Model, data: pin.Data, legs: Legs,
                      frame_ids: tuple[int, int], motor_idx: tuple[int, ...],
                      passive_idx: tuple[int, ...], q_tree: np.ndarray,
                      jacobian: np.ndarray | None) -> SingularityMeasures:
    """Type 1 and type 2 singularity measures of a five-bar at a closed tree configuration.

    Args:
        model: Pinocchio model of the tree.
        data: Pinocchio data (overwritten).
        legs: The five-bar's legs.
        frame_ids: The two closure frames (leg order).
        motor_idx: Velocity indices of the motors (leg order).
        passive_idx: Velocity indices of the passive joints (leg order).
        q_tree: Closed tree configuration [rad], shape (nq,).
        jacobian: The endpoint Jacobian there [m/rad] (None: singular, condition inf).

    Returns:
        The measures (see :class:`SingularityMeasures`).
    """
    pin.computeJointJacobians(model, data, q_tree)
    tip_jacobians = [pin.getFrameJacobian(model, data, f, _LWA)[:2] for f in frame_ids]
    s = []
    for k, (leg, jac) in enumerate(zip(legs, tip_jacobians, strict=True)):
        cols = [motor_idx[k], passive_idx[k]]
        # det J_leg = motor_sign passive_sign (E - A) x (P - E) = -ms ps l1 l2 s_k
        det_leg = float(np.linalg.det(jac[:, cols]))
        s.append(-leg.motor_sign * leg.passive_sign * det_leg / (leg.proximal * leg.distal))
    jp = (tip_jacobians[0] - tip_jacobians[1])[:, list(passive_idx)]
    # det J_p = -ps_L ps_R (P - E_L) x (P - E_R)
    type2 = (-legs[0].passive_sign * legs[1].passive_sign * float(np.linalg.det(jp))
             / (legs[0].distal * legs[1].distal))
    condition = float("inf") if jacobian is None else float(np.linalg.cond(jacobian))
    return SingularityMeasures(min(abs(s[0]), abs(s[1])), type2, condition, (s[0], s[1]))
