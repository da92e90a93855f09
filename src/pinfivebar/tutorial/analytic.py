"""The tutorial's handwritten model of the parallelogram robot: a test oracle.

These are the formulas of the tutorial (alpha, beta, gamma), kept apart from the
Pinocchio engine so that tests can compare the two. They hold only for the tutorial's
geometry family: motors on one axis and four identical links.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TutorialModel"]


@dataclass(frozen=True)
class TutorialModel:
    """The tutorial's analytic dynamics and kinematics of the parallelogram.

    Attributes:
        length: Link length l [m].
        mass: Link mass m [kg].
        com_distance: Centre of mass distance l_m from the proximal joint [m].
        inertia: Link inertia I about its centre of mass [kg m^2].
    """

    length: float = 0.2
    mass: float = 1.0
    com_distance: float = 0.1
    inertia: float = 0.01

    @property
    def alpha(self) -> float:
        """Alpha = 2 m l_m^2 + m l^2 + 2 I [kg m^2]."""
        m, length, lm, i = self.mass, self.length, self.com_distance, self.inertia
        return 2 * m * lm**2 + m * length**2 + 2 * i

    def beta(self, q: np.ndarray) -> float:
        """Beta = 2 m l l_m cos(q_R - q_L) [kg m^2]."""
        return 2 * self.mass * self.length * self.com_distance * float(np.cos(q[1] - q[0]))

    def gamma(self, q: np.ndarray) -> float:
        """Gamma = 2 m l l_m sin(q_R - q_L) [kg m^2]."""
        return 2 * self.mass * self.length * self.com_distance * float(np.sin(q[1] - q[0]))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``H(q) = [[alpha, beta], [beta, alpha]]`` [kg m^2]."""
        a, b = self.alpha, self.beta(q)
        return np.array([[a, b], [b, a]])

    def coriolis_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``[[0, -gamma], [gamma, 0]] (v_L^2, v_R^2)`` [N m]."""
        g = self.gamma(q)
        return np.array([-g * v[1] ** 2, g * v[0] ** 2])

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations H^-1 (tau - V) [rad/s^2]."""
        return np.linalg.solve(self.mass_matrix(q), np.asarray(tau) - self.coriolis_forces(q, v))

    def endpoint(self, q: np.ndarray) -> np.ndarray:
        """X = l (cos q_L + cos q_R), y = l (sin q_L + sin q_R) [m]."""
        return self.length * np.array([np.cos(q[0]) + np.cos(q[1]), np.sin(q[0]) + np.sin(q[1])])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``J(q) = l [[-sin q_L, -sin q_R], [cos q_L, cos q_R]]`` [m/rad]."""
        return self.length * np.array([[-np.sin(q[0]), -np.sin(q[1])],
                                       [np.cos(q[0]), np.cos(q[1])]])

    def jacobian_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``J_dot = l [[-cos q_L v_L, -cos q_R v_R], [-sin q_L v_L, -sin q_R v_R]]``.

        Returns:
            The Jacobian's time derivative, shape (2, 2) [m/(rad s)].
        """
        return self.length * np.array([[-np.cos(q[0]) * v[0], -np.cos(q[1]) * v[1]],
                                       [-np.sin(q[0]) * v[0], -np.sin(q[1]) * v[1]]])

    def inverse_kinematics(self, x: np.ndarray) -> np.ndarray:
        """The tutorial's IK: A = atan2(y, x), B = acos(|x| / 2l), q = (A + B, A - B)."""
        a = np.arctan2(x[1], x[0])
        b = np.arccos(np.hypot(x[0], x[1]) / (2 * self.length))
        return np.array([a + b, a - b])
