r"""The identified model: motor-space dynamics predicted from identified parameters.

With the base regressor ``W_B`` (the base columns of
:class:`~.regressor.MotorRegressor`) and the identified base parameters ``beta``, in
motor coordinates and with the robot's own kinematics (the closed configuration, ``S``
and ``S_dot``):

.. math::

    H(q)_{:, j} = W_B(q, 0, e_j)|_{g = 0}\, \beta, \qquad
    b(q, v) = W_B(q, v, 0)\, \beta, \qquad
    \tau = H a + b + \tau_f(v),

with the friction ``tau_f,i = b_i v_i + c_i sgn(v_i)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .base import BaseParameters
from .regressor import MotorRegressor, friction_regressor, stacked_states

__all__ = ["IdentifiedModel"]


@dataclass(frozen=True)
class IdentifiedModel:
    """Dynamics in motor coordinates predicted from identified parameters.

    Every method takes one state (arrays of shape (n,)) or N states (shape (N, n)) and
    returns the same leading shape.

    Attributes:
        regressor: The robot's motor regressor (kinematics and parameter names).
        base: The base set the parameters refer to.
        parameters: Base parameter values ``beta``, shape (r,) (units of their
            combinations: [kg], [kg m], [kg m^2]).
        viscous: Viscous friction coefficients [N m s/rad], shape (n,) (zeros if not
            identified).
        coulomb: Coulomb friction torques [N m], shape (n,) (zeros if not identified).
        coulomb_tolerance: Speed scale of the smooth sign [rad/s] (0: ``sign``).
    """

    regressor: MotorRegressor = field(repr=False)
    base: BaseParameters = field(repr=False)
    parameters: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_tolerance: float = 0.0

    def __post_init__(self) -> None:
        for name in ("parameters", "viscous", "coulomb"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_motors(self) -> int:
        """Number of motors n."""
        return self.regressor.n_motors

    def _rigid(self, q, v, a, gravity: bool = True) -> np.ndarray:
        w = self.regressor(q, v, a, gravity=gravity)
        return w[..., self.base.columns] @ self.parameters

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix H(q) [kg m^2], shape (n, n) (or (N, n, n)), from the parameters."""
        q = np.asarray(q, dtype=float)
        qs = np.atleast_2d(q)
        stacked_states(qs, qs, qs, self.n_motors)
        cols = self.base.columns
        out = np.array([np.einsum("jip,p->ij", self.regressor.mass_matrix_columns(x)[..., cols],
                                  self.parameters) for x in qs])
        return out[0] if q.ndim == 1 else out

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques [N m]: ``tau = H a + bias``."""
        return self._rigid(q, v, np.zeros_like(np.asarray(v, dtype=float)))

    def gravity_forces(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques [N m]: the bias at zero speed."""
        zero = np.zeros_like(np.asarray(q, dtype=float))
        return self._rigid(q, zero, zero)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Rigid-body and armature torques ``H a + bias`` [N m], without friction.

        The same quantity as :meth:`pinfivebar.Robot.inverse_dynamics`.
        """
        return self._rigid(q, v, a)

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torques ``b_i v_i + c_i sgn(v_i)`` [N m] at motor speeds v [rad/s]."""
        v = np.asarray(v, dtype=float)
        f = friction_regressor(np.atleast_2d(v), coulomb_tolerance=self.coulomb_tolerance)
        out = f @ np.concatenate([self.viscous, self.coulomb])
        return out[0] if v.ndim == 1 else out

    def motor_torque(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Torques the motors apply [N m]: :meth:`inverse_dynamics` plus friction."""
        return self.inverse_dynamics(q, v, a) + self.friction_torque(v)
