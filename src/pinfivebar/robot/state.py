"""A robot's explicit state: the configuration and speeds of every joint of its tree.

:class:`State` is to a :class:`~pinfivebar.robot.Robot` what ``MjData`` is to a MuJoCo
model or pink's ``Configuration`` to a Pinocchio model: the one object through which the
tree configuration ``q_tree`` [rad] and speeds ``v_tree`` [rad/s] of every joint, passive
ones included, are read and written. Everything else is read from it:

- the motor angles and speeds, ``q_tree[motor_idx]`` and ``v_tree[motor_idx]``;
- the assembly mode of a planar five-bar, the sign of the sine of the angle between its
  distal links (:meth:`~pinfivebar.model.legs.Legs.distal_cross`).

Motor coordinates are one *chart* of this state: a motor-coordinate call of the robot
(``robot.mass_matrix(q)``) evaluates at the state when ``q`` is its motor angles, and
otherwise first moves the state to the loop closed at ``q`` in the robot's assembly mode.
The chart is valid away from type 2 singularities, where the passive block of the
constraint Jacobian is regular; the tree state is valid on both sides of them.

The arrays read are read-only views: write by assigning (``state.q_tree = q``), so that
every change goes through one place and the robot knows its state changed
(:attr:`State.version`).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInputError
from ..model.legs import ARRAYS, Legs

__all__ = ["State"]

_FLOAT64 = np.dtype(np.float64)


def _frozen(value: object, size: int, name: str) -> np.ndarray:
    """A read-only float64 copy of ``value``, shape (size,) and finite."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == (size,):
        array = value.copy()
    else:
        try:
            array = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"{name} must be {size} numbers, got {value!r}") from exc
        if array.shape != (size,):
            raise InvalidInputError(f"{name} must have shape ({size},), got {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidInputError(f"{name} must be finite, got {array.tolist()}")
    array.flags.writeable = False
    return array


class State:
    """The configuration and speeds of every joint of a robot's tree.

    Args:
        motor_idx: Indices of the motors in the tree configuration, in motor order.
        passive_idx: Indices of the passive joints (a five-bar's: in leg order).
        q_tree: Tree configuration [rad], shape (nq,).
        v_tree: Tree speeds [rad/s], shape (nv,); zeros if None.
        legs: The closed-form legs of a planar five-bar (for :attr:`assembly_mode`),
            or None.

    Attributes:
        motor_idx: Indices of the motors in ``q_tree`` and ``v_tree``.
        passive_idx: Indices of the passive joints.
        version: Counts the writes of ``q_tree`` (what a robot checks to know the
            configuration changed).
    """

    __slots__ = ("_legs", "_motor_values", "_q", "_v", "motor_idx", "passive_idx",
                 "version")

    def __init__(self, motor_idx: tuple[int, ...], passive_idx: tuple[int, ...],
                 q_tree: np.ndarray, v_tree: np.ndarray | None = None,
                 legs: Legs | None = None) -> None:
        self.motor_idx = tuple(int(i) for i in motor_idx)
        self.passive_idx = tuple(int(i) for i in passive_idx)
        self._legs = legs
        self.version = 0
        q = _frozen(q_tree, len(np.asarray(q_tree).reshape(-1)), "q_tree")
        self._q = q
        self._motor_values = self._motor_list(q)
        self._v = _frozen(np.zeros(len(q)) if v_tree is None else v_tree, len(q), "v_tree")

    def _motor_list(self, q: np.ndarray) -> list[float]:
        values = q.tolist()
        return [values[i] for i in self.motor_idx]

    @property
    def q_tree(self) -> np.ndarray:
        """Tree configuration [rad], shape (nq,) (read-only; assign to write)."""
        return self._q

    @q_tree.setter
    def q_tree(self, value: np.ndarray) -> None:
        q = _frozen(value, len(self._q), "q_tree")
        self._q = q
        self._motor_values = self._motor_list(q)
        self.version += 1

    @property
    def v_tree(self) -> np.ndarray:
        """Tree speeds [rad/s], shape (nv,) (read-only; assign to write)."""
        return self._v

    @v_tree.setter
    def v_tree(self, value: np.ndarray) -> None:
        self._v = _frozen(value, len(self._v), "v_tree")

    @property
    def motor_values(self) -> list[float]:
        """The motor angles [rad] as a list of floats (the cheap form to compare)."""
        return self._motor_values

    @property
    def motor_angles(self) -> np.ndarray:
        """Motor angles [rad], shape (n,): the motor chart's coordinates of the state."""
        return np.array(self._motor_values)

    @property
    def motor_speeds(self) -> np.ndarray:
        """Motor speeds [rad/s], shape (n,)."""
        return self._v[list(self.motor_idx)]

    @property
    def passive_angles(self) -> np.ndarray:
        """Passive joint angles [rad], shape (n_passive,)."""
        return self._q[list(self.passive_idx)]

    @property
    def distal_cross(self) -> float | None:
        """sin(phi_R - phi_L) of a five-bar's distal links at this state (None otherwise).

        Zero at a type 2 singularity; its sign is the assembly mode.
        """
        if self._legs is None:
            return None
        return float(self._legs.distal_cross(self.motor_angles, self.passive_angles, ARRAYS))

    @property
    def assembly_mode(self) -> str | None:
        """``"+"`` or ``"-"``: the side on which a five-bar's distal links meet.

        Read from the tree state (the sign of :attr:`distal_cross`); None for a serial
        tree or a general loop, and for a five-bar exactly at a type 2 singularity.
        """
        cross = self.distal_cross
        if cross is None or cross == 0.0:
            return None
        return "+" if cross > 0.0 else "-"

    def copy(self) -> State:
        """An independent copy (same arrays' values, version 0)."""
        return State(self.motor_idx, self.passive_idx, self._q, self._v, self._legs)

    def __repr__(self) -> str:
        return (f"State(q_tree={self._q.tolist()}, v_tree={self._v.tolist()}, "
                f"assembly_mode={self.assembly_mode!r})")
