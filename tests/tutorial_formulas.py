"""The tutorial's closed-form kinematics, written in the tests as an independent oracle."""

import numpy as np

L = 0.2  # tutorial link length [m]


def analytic_ik(x):
    """The tutorial's IK: A = atan2(y, x), B = acos(|x| / 2l), q = (A + B, A - B)."""
    x = np.atleast_2d(x)
    a = np.arctan2(x[:, 1], x[:, 0])
    b = np.arccos(np.hypot(x[:, 0], x[:, 1]) / (2 * L))
    return np.stack([a + b, a - b], axis=1)


def analytic_jacobian(q):
    """J(q) = l [[-sin q_L, -sin q_R], [cos q_L, cos q_R]]."""
    return L * np.array([[-np.sin(q[0]), -np.sin(q[1])], [np.cos(q[0]), np.cos(q[1])]])


def start_angles():
    """The tutorial's start angles [rad]: its IK of (0.273, 0.273) m."""
    return analytic_ik(np.array([0.273, 0.273]))[0]


def smallest_inertia(q):
    """lambda_min of H = [[alpha, beta], [beta, alpha]]: alpha - |beta| [kg m^2].

    The tutorial's links: masses 1 kg, lengths l = 0.2 m, centres of mass at l / 2,
    inertias 0.01 kg m^2 about them.
    """
    alpha = 2 * 1.0 * 0.1**2 + 1.0 * L**2 + 2 * 0.01
    beta = 2 * 1.0 * L * 0.1 * np.cos(q[1] - q[0])
    return float(alpha - abs(beta))
