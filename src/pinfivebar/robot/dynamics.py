"""The dynamics part of a robot: its terms in motor coordinates, and the joints' friction.

The backend computes ``H``, the bias, the forward and inverse dynamics at the state's
configuration (:mod:`pinfivebar.backends`); this module names the one-pass result
(:class:`MotorDynamics`) and maps the joints' friction (the Pinocchio model's ``damping``
and ``friction`` arrays, where :class:`~pinfivebar.MotorModel` s are written) to motor
coordinates.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

__all__ = ["MotorDynamics", "friction_torque"]


class MotorDynamics(NamedTuple):
    """Dynamics and kinematics terms at one state, in motor coordinates.

    Attributes:
        mass_matrix: H(q), shape (n, n) [kg m^2].
        bias_forces: Coriolis, centrifugal and gravity torques, shape (n,) [N m].
        jacobian: Endpoint Jacobian dx/dq, shape (2, n) [m/rad] (closed robots).
        jacobian_derivative: Its time derivative, shape (2, n) [m/(rad s)].
    """

    mass_matrix: np.ndarray
    bias_forces: np.ndarray
    jacobian: np.ndarray | None
    jacobian_derivative: np.ndarray | None


def friction_torque(model: pin.Model, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The joints' friction in motor coordinates at a sliding state [N m], shape (n,).

    ``S^T (b * v_tree + c * sign(v_tree))`` with ``v_tree = S v`` and the joints'
    viscous ``b`` (``model.damping``) and Coulomb ``c`` (``model.friction``) coefficients.

    Args:
        model: Pinocchio model of the tree.
        s: Map S from motor to tree speeds at the configuration, shape (nv, n).
        v: Motor speeds [rad/s], shape (n,).
    """
    v_tree = s @ v
    return s.T @ (np.asarray(model.damping) * v_tree
                  + np.asarray(model.friction) * np.sign(v_tree))
