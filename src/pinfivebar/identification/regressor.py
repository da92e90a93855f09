r"""The closed chain's dynamics as a linear function of its parameters.

Pinocchio's joint-torque regressor ``Y(q, v, a)`` (``computeJointTorqueRegressor``) gives
the tree's joint torques as ``Y pi`` with ten parameters per body, in the body's joint
frame (Pinocchio's ``Inertia.toDynamicParameters`` order):
``m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz`` [kg, kg m, kg m^2].
In motor coordinates the loop closure projects it with the null-space map ``S``:

.. math::

    \tau = S^T Y(q_t, S v, S a + \dot S v)\, \pi + \operatorname{diag}(a)\, I_a,

where ``q_t`` is the closed tree configuration, ``S = d q_t / d q`` and ``I_a`` the
motors' reflected armature [kg m^2] (Pinocchio adds ``armature * a`` to every joint; only
the motors' armature is a parameter here, the passive joints' must be zero). The tree
acceleration ``S a + S_dot v`` is the one that keeps the loop closed: ``S a`` corrected
on the passive joints by ``-J_p^-1 (J_c (S a) + J_c_dot S v)``, the difference of the
two closure frames' classical accelerations.

The full parameter vector is ``(pi, I_a)``: :func:`parameter_names` names its entries and
:func:`model_parameters` reads them off a robot's model. The friction columns
(:func:`friction_regressor`) are separate: they do not enter the mass matrix.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInputError

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["BODY_PARAMETERS", "MotorRegressor", "friction_regressor", "model_parameters",
           "parameter_names"]

#: Names of the ten inertial parameters of a body, in Pinocchio's order.
BODY_PARAMETERS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def parameter_names(robot: Robot) -> tuple[str, ...]:
    """Names of the full parameter vector: ten per body, then one armature per motor.

    A body is named by its parent joint (``"motor_left.m"``, ``"passive_left.Izz"``); the
    armature of a motor is ``"<motor joint>.armature"``.
    """
    names = [f"{robot.model.names[j]}.{p}" for j in range(1, robot.model.njoints)
             for p in BODY_PARAMETERS]
    return tuple(names + [f"{joint}.armature" for joint in robot.motor_joints])


def model_parameters(robot: Robot) -> np.ndarray:
    """The full parameter vector of a robot's model (see :func:`parameter_names`).

    Returns:
        Body parameters [kg, kg m, kg m^2] then motor armatures [kg m^2], shape
        (10 n_bodies + n_motors,).

    Raises:
        InvalidInputError: If a passive joint has an armature (it has no parameter here).
    """
    model = robot.model
    armature = np.asarray(model.armature, dtype=float)
    passive = [int(i) for i in robot.passive_v_idx if armature[i] != 0.0]
    if passive:
        raise InvalidInputError(
            f"passive joints {[model.names[i + 1] for i in passive]} have an armature "
            f"{armature[passive].tolist()} kg m^2; the regressor models the motors' "
            f"armature only (joints {list(robot.motor_joints)})")
    bodies = [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
    return np.concatenate(bodies + [armature[robot.motor_v_idx]])


def friction_regressor(v: np.ndarray, *, viscous: bool = True, coulomb: bool = True,
                       coulomb_tolerance: float = 0.0) -> np.ndarray:
    r"""Friction columns of each motor: viscous ``v_i`` then Coulomb ``sign(v_i)``.

    The friction torque of motor ``i`` is ``b_i v_i + c_i sgn(v_i)``; with
    ``coulomb_tolerance`` ``eps`` > 0 the sign is the smooth ``tanh(v_i / eps)``.

    Args:
        v: Motor speeds [rad/s], shape (N, n).
        viscous: Include the viscous columns (coefficients ``b`` [N m s/rad]).
        coulomb: Include the Coulomb columns (coefficients ``c`` [N m]).
        coulomb_tolerance: Speed scale ``eps`` of the smooth sign [rad/s]; 0: ``sign``.

    Returns:
        Shape (N, n, k n) with k the number of friction kinds included (viscous first,
        motor by motor within a kind).
    """
    v = np.asarray(v, dtype=float)
    n = v.shape[1]
    eye = np.eye(n)
    blocks = []
    if viscous:
        blocks.append(v[:, :, None] * eye)
    if coulomb:
        sign = np.sign(v) if coulomb_tolerance == 0.0 else np.tanh(v / coulomb_tolerance)
        blocks.append(sign[:, :, None] * eye)
    if not blocks:
        return np.zeros((len(v), n, 0))
    return np.concatenate(blocks, axis=2)


class MotorRegressor:
    r"""The motor-space regressor ``S^T Y`` (plus armature columns) of one robot.

    Holds private copies of the robot's model, with and without gravity, so that its
    evaluations do not disturb the robot; the closed configuration and ``S`` come from
    the robot itself (:meth:`Robot.full_configuration`, :meth:`Robot.null_space`).

    Args:
        robot: A five-bar or a serial robot.

    Attributes:
        robot: The robot.
        names: Names of the columns (:func:`parameter_names`).
    """

    def __init__(self, robot: Robot) -> None:
        from ..robot import Robot

        if not isinstance(robot, Robot):
            raise InvalidInputError(
                f"robot must be a pinfivebar.Robot (see load_robot), got {type(robot).__name__}")
        self.robot = robot
        self.names = parameter_names(robot)
        self._model = pin.Model(robot.model)
        self._data = self._model.createData()
        self._still = pin.Model(robot.model)
        self._still.gravity.linear = np.zeros(3)
        self._still_data = self._still.createData()
        self._frames = (None if robot.closure_frames is None
                        else tuple(self._model.getFrameId(f) for f in robot.closure_frames))
        self._m = np.array(robot.motor_v_idx, dtype=int)
        self._p = np.array(robot.passive_v_idx, dtype=int)
        self.n_motors = robot.n_motors
        self.n_parameters = len(self.names)

    def tree_state(self, q: np.ndarray, v: np.ndarray, a: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Tree state of a motor state, with the loop closed to second order.

        Args:
            q: Motor angles [rad], shape (n,).
            v: Motor speeds [rad/s], shape (n,).
            a: Motor accelerations [rad/s^2], shape (n,).

        Returns:
            ``(q_tree [rad], S, v_tree = S v [rad/s], a_tree = S a + S_dot v [rad/s^2])``.
        """
        robot = self.robot
        q_tree = robot.full_configuration(q)
        s = robot.null_space(q)
        v_tree = s @ v
        a_tree = s @ a
        if self._frames is not None:
            fa, fb = self._frames
            model, data = self._model, self._data
            pin.forwardKinematics(model, data, q_tree, v_tree, a_tree)
            d = (pin.getFrameClassicalAcceleration(model, data, fa, _LWA).linear
                 - pin.getFrameClassicalAcceleration(model, data, fb, _LWA).linear)[:2]
            jp = robot.closure_jacobian(q_tree)[:, self._p]
            a_tree[self._p] -= np.linalg.solve(jp, d)
        return q_tree, s, v_tree, a_tree

    def _row(self, q_tree, s, v_tree, a_tree, a, gravity: bool) -> np.ndarray:
        model, data = (self._model, self._data) if gravity else (self._still, self._still_data)
        y = pin.computeJointTorqueRegressor(model, data, q_tree, v_tree, a_tree)
        return np.hstack([s.T @ y, np.diag(a)])

    def __call__(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, *,
                 gravity: bool = True) -> np.ndarray:
        """The regressor at motor states: ``tau = W (pi, I_a)``.

        Args:
            q: Motor angles [rad], shape (n,) or (N, n).
            v: Motor speeds [rad/s], same shape.
            a: Motor accelerations [rad/s^2], same shape.
            gravity: False evaluates it with zero gravity.

        Returns:
            Shape (n, P) for one state, (N, n, P) for N states, P = ``n_parameters``.

        Raises:
            InvalidInputError: On arrays of different or wrong shapes, or non-finite values.
        """
        q, v, a, single = stacked_states(q, v, a, self.n_motors)
        out = np.empty((len(q), self.n_motors, self.n_parameters))
        for k in range(len(q)):
            out[k] = self._row(*self.tree_state(q[k], v[k], a[k]), a[k], gravity)
        return out[0] if single else out

    def mass_matrix_columns(self, q: np.ndarray) -> np.ndarray:
        """The regressor of the mass matrix: ``H[:, j] = W_j (pi, I_a)``.

        ``W_j`` is the zero-gravity regressor at zero speed and unit acceleration of motor
        ``j``, so that ``H(q) = [W_1 p, ..., W_n p]``.

        Args:
            q: Motor angles [rad], shape (n,).

        Returns:
            Shape (n, n, P): index ``[j]`` is ``W_j`` (rows: motors).
        """
        q_tree = self.robot.full_configuration(q)
        s = self.robot.null_space(q)
        still = np.zeros(self._model.nv)
        unit = np.eye(self.n_motors)
        return np.array([self._row(q_tree, s, still, s[:, j], unit[j], False)
                         for j in range(self.n_motors)])


def stacked_states(q, v, a, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """q, v, a as (N, n) finite float arrays and whether one state was given."""
    arrays = []
    for name, value in (("q", q), ("v", v), ("a", a)):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"{name} must be numeric with shape (N, {n}) or ({n},), got {value!r}") from exc
        arrays.append(arr)
    single = arrays[0].ndim == 1
    arrays = [np.atleast_2d(arr) for arr in arrays]
    for name, arr in zip("qva", arrays, strict=True):
        if arr.ndim != 2 or arr.shape[1] != n or arr.shape != arrays[0].shape:
            raise InvalidInputError(
                f"q, v and a must have the same shape (N, {n}) or ({n},); {name} has shape "
                f"{arr.shape} (q: {arrays[0].shape})")
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name} must be finite")
    return arrays[0], arrays[1], arrays[2], single
