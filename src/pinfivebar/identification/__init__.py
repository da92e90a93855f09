"""Identification of a closed chain's dynamics from motion and torque data.

- :mod:`.regressor`: the motor-space regressor ``S^T Y`` from Pinocchio's joint-torque
  regressor, armature and friction columns;
- :mod:`.base`: the identifiable base set (QR with column pivoting);
- :mod:`.derivatives`: speeds and accelerations from sampled angles;
- :mod:`.excitation`: optimised finite-Fourier-series excitation trajectories;
- :mod:`.estimate`: :func:`identify`, weighted least squares with standard deviations;
- :mod:`.model`: :class:`IdentifiedModel`, the dynamics predicted from the estimate.
"""

from .base import BaseParameters, base_parameters, random_states
from .derivatives import DerivativeEstimate, DerivativeFilter
from .estimate import Identification, identify
from .excitation import ExcitationPath, FourierExcitation, excitation_trajectory
from .model import IdentifiedModel
from .regressor import MotorRegressor, friction_regressor, model_parameters, parameter_names

__all__ = [
    "BaseParameters",
    "DerivativeEstimate",
    "DerivativeFilter",
    "ExcitationPath",
    "FourierExcitation",
    "Identification",
    "IdentifiedModel",
    "MotorRegressor",
    "base_parameters",
    "excitation_trajectory",
    "friction_regressor",
    "identify",
    "model_parameters",
    "parameter_names",
    "random_states",
]
