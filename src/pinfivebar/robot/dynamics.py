"""The dynamics part of a robot: its terms in motor coordinates, and the joints' friction.

The backend computes ``H``, the bias, the forward and inverse dynamics at the state's
configuration (:mod:`pinfivebar.backends`); this module names the one-pass result
(:class:`MotorDynamics`) and the terms along a path (:class:`PathDynamics`). The joints'
friction in motor coordinates is :func:`pinfivebar.model.motors.friction_torque`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["MotorDynamics", "PathDynamics"]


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


class PathDynamics(NamedTuple):
    r"""The motor torques along a path q(s), in the form a time-optimal planner needs.

    For a motion along the path at speed ``s_dot`` and acceleration ``s_ddot``:

    .. math::

        \tau = a(s)\,\ddot s + b(s)\,\dot s^2 + c(s) + f(s)\,\dot s

    with ``a = H q'``, ``b = H q'' + C(q, q') q'``, ``c = g(q) + S^T c_f sign(S q')`` (gravity
    and the joints' Coulomb friction, for a forward motion) and ``f = S^T diag(b_f) S q'``
    (their viscous friction). For N path points and n motors:

    Attributes:
        s: Path parameter [m] (task space) or [rad] (joint space), shape (N,).
        q: Motor angles q(s) [rad], shape (N, n).
        q_tree: Tree configurations with the loop closed [rad], shape (N, nq).
        a: Coefficient of s_ddot [N m per unit/s^2], shape (N, n).
        b: Coefficient of s_dot^2, shape (N, n).
        c: Gravity plus Coulomb friction [N m], shape (N, n).
        f: Viscous friction's coefficient of s_dot, shape (N, n).
    """

    s: np.ndarray
    q: np.ndarray
    q_tree: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    f: np.ndarray
