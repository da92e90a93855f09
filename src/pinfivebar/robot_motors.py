"""The motor-model part of :class:`~pinfivebar.Robot`'s API (a base class of it).

:class:`MotorMethods` holds the methods about the robot's motors and friction: the
declared :class:`~pinfivebar.MotorModel` s, a copy with other motors, and the friction
torques in motor coordinates. They read the Pinocchio model's ``armature``,
``damping``, ``friction`` and ``effortLimit`` arrays, where the motors are written.
"""

from __future__ import annotations

import numpy as np

from .model.motors import MotorModel

__all__ = ["MotorMethods"]


class MotorMethods:
    """Motor models and friction of a robot (mixed into :class:`~pinfivebar.Robot`)."""

    @property
    def motors(self) -> tuple[MotorModel, ...] | None:
        """The motors declared (sidecar ``motors:`` or :meth:`with_motors`), or None.

        Their reflected inertia, friction and torque limit are in ``model.armature``,
        ``model.damping``, ``model.friction`` and ``model.effortLimit``; a later change of
        those arrays in ``robot.model`` drops the declaration (None).
        """
        self._sync()
        return self._motors

    def with_motors(self, motors: MotorModel | tuple[MotorModel, ...] | list[MotorModel]
                    ) -> Robot:
        """A copy of this robot with motor models (same modes, backend and settings).

        Args:
            motors: One :class:`~pinfivebar.MotorModel` per motor, in motor order, or one
                for every motor.

        Returns:
            The new robot; its mass matrix includes each motor's reflected inertia
            ``gear_ratio^2 rotor_inertia`` and its simulations the motors' friction.

        Raises:
            InvalidInputError: If ``motors`` is not MotorModel(s), one per motor.
        """
        return self._copy(motors=motors)

    def friction_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The joints' friction in motor coordinates at a sliding state [N m], shape (n,).

        ``S^T (b * v_tree + c * sign(v_tree))`` with ``v_tree = S v`` and the joints'
        viscous ``b`` (``model.damping``) and Coulomb ``c`` (``model.friction``)
        coefficients: the torque the motors must add to keep moving at ``v``. (A joint at
        rest gets 0 here; in a simulation it sticks, see :mod:`pinfivebar.model.motors`.)

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
        """
        s = self.null_space(q)
        v_tree = s @ self._vector(v, "v")
        model = self.model
        return s.T @ (np.asarray(model.damping) * v_tree
                      + np.asarray(model.friction) * np.sign(v_tree))

    def motor_torque(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Torques the motors apply for accelerations ``a`` at a sliding state [N m].

        :meth:`inverse_dynamics` plus :meth:`friction_torque`: what a model-based
        controller that knows the friction commands.

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
            a: Motor accelerations [rad/s^2], shape (n,).
        """
        return self.inverse_dynamics(q, v, a) + self.friction_torque(q, v)
