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

The arrays read are live, read-only views of the state (as ``MjData.qpos`` is live):
write by assigning (``state.q_tree = q``, which copies ``q``), so that every change goes
through one place and the robot knows its state changed (:attr:`State.version`); take
``state.q_tree.copy()`` to keep a configuration.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import InvalidInputError
from ..model.legs import ARRAYS, Legs

__all__ = ["State"]

_FLOAT64 = np.dtype(np.float64)
# np.copyto past the __array_function__ dispatcher (a write per control tick).
_copyto = getattr(np.copyto, "__wrapped__", np.copyto)


def _checked(value: object, size: int, name: str) -> np.ndarray:
    """``value`` as a finite float64 array of shape (size,) (a new array or ``value``)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be {size} numbers, got {value!r}") from exc
    if array.shape != (size,):
        raise InvalidInputError(f"{name} must have shape ({size},), got {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidInputError(f"{name} must be finite, got {array.tolist()}")
    return array


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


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

    __slots__ = ("_legs", "_motor_values", "_q", "_q_buffer", "_v", "_v_buffer", "motor_idx",
                 "passive_idx", "version")

    def __init__(self, motor_idx: tuple[int, ...], passive_idx: tuple[int, ...],
                 q_tree: np.ndarray, v_tree: np.ndarray | None = None,
                 legs: Legs | None = None) -> None:
        self.motor_idx = tuple(int(i) for i in motor_idx)
        self.passive_idx = tuple(int(i) for i in passive_idx)
        self._legs = legs
        self.version = 0
        q = _checked(q_tree, np.size(q_tree), "q_tree")
        v = np.zeros(len(q)) if v_tree is None else _checked(v_tree, len(q), "v_tree")
        # Private buffers, written in place; the arrays read are read-only views of them.
        self._q_buffer, self._v_buffer = q.copy(), v.copy()
        self._q, self._v = _read_only(self._q_buffer), _read_only(self._v_buffer)
        self._motor_values = self._motor_list(q)

    def _motor_list(self, q: np.ndarray) -> list[float]:
        values = q.tolist()
        return [values[i] for i in self.motor_idx]

    @property
    def q_tree(self) -> np.ndarray:
        """Tree configuration [rad], shape (nq,) (read-only; assign to write)."""
        return self._q

    @q_tree.setter
    def q_tree(self, value: np.ndarray) -> None:
        # The simulator writes a state per control tick: a float64 array of the right
        # shape is checked with one sum of its values (NaN and inf make it non-finite).
        buffer = self._q_buffer
        if type(value) is np.ndarray and value.dtype is _FLOAT64 \
                and value.shape == buffer.shape:
            values = value.tolist()
            if not math.isfinite(sum(values)):
                raise InvalidInputError(f"q_tree must be finite, got {values}")
            _copyto(buffer, value)
        else:
            checked = _checked(value, len(buffer), "q_tree")
            _copyto(buffer, checked)
            values = checked.tolist()
        self._motor_values = [values[i] for i in self.motor_idx]
        self.version += 1

    @property
    def v_tree(self) -> np.ndarray:
        """Tree speeds [rad/s], shape (nv,) (read-only; assign to write)."""
        return self._v

    @v_tree.setter
    def v_tree(self, value: np.ndarray) -> None:
        _copyto(self._v_buffer, _checked(value, len(self._v_buffer), "v_tree"))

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
        """An independent copy (the same values, version 0)."""
        return State(self.motor_idx, self.passive_idx, self._q, self._v, self._legs)

    def __repr__(self) -> str:
        return (f"State(q_tree={self._q.tolist()}, v_tree={self._v.tolist()}, "
                f"assembly_mode={self.assembly_mode!r})")
