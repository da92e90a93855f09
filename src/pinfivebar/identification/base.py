r"""Base parameters: the identifiable combinations of a closed chain's parameters.

Many of the full parameters ``p`` (:func:`~.regressor.parameter_names`) never appear
in the motor torques (``m c_z`` of a robot lying flat, ``I_xx`` of a planar motion) or
appear only in fixed combinations (a proximal link's ``I_zz`` with its motor's
armature, a distal link's mass with the proximal link's). The base set is found
numerically on a regressor ``W`` stacked over random states:

1. QR with column pivoting, ``W P = Q R`` (:func:`scipy.linalg.qr`, ``pivoting=True``);
2. rank ``r``: the number of ``|R_kk| > tolerance |R_00|``;
3. the first ``r`` pivoted columns are the base (independent) columns ``B``, the others
   ``D`` are their combinations, ``W_D = W_B K`` with ``K = R_11^-1 R_12``;
4. the base parameters are ``beta = p_B + K p_D = T p`` (the ``projection`` ``T``), and
   ``W p = W_B beta`` for every state.

Entries of ``K`` below ``tolerance`` are rounded to zero (they are round-off).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_positive_float
from ..exceptions import ClosureError, InvalidInputError, SingularityError
from .regressor import MotorRegressor

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["BaseParameters", "base_parameters", "random_states"]

#: Smallest type 1 / |type 2| measure of a random state used to find the base set.
_SAMPLE_MARGIN = 0.1


@dataclass(frozen=True)
class BaseParameters:
    """An identifiable base set of a robot's parameters.

    Attributes:
        names: The full parameters' names (:func:`~.regressor.parameter_names`), (P,).
        columns: Indices [-] of the base (independent) columns in the full set, (r,).
        projection: ``T``, shape (r, P): base values ``beta = T p`` of full values ``p``
            (entries in [1], [m] or [m^2]: lengths of the kinematics).
        rank: Number of base parameters r.
        tolerance: Relative tolerance of the rank decision (on ``|R_kk| / |R_00|``) [-].
    """

    names: tuple[str, ...]
    columns: np.ndarray
    projection: np.ndarray
    rank: int
    tolerance: float

    def __post_init__(self) -> None:
        for name in ("columns", "projection"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def base_names(self) -> tuple[str, ...]:
        """Each base parameter as its combination of full parameters.

        For example ``"motor_left.Izz + 1 motor_left.armature + 0.04 passive_left.m"``.
        """
        out = []
        for k, row in enumerate(self.projection):
            head = self.names[self.columns[k]]
            terms = [f"{row[j]:+.6g} {self.names[j]}" for j in np.flatnonzero(row)
                     if j != self.columns[k]]
            out.append(" ".join([head] + [t[0] + " " + t[1:] for t in terms]))
        return tuple(out)

    def reduce(self, values: np.ndarray) -> np.ndarray:
        """Base values ``T p`` of full parameter values ``p`` (shape (P,)), shape (r,)."""
        values = np.asarray(values, dtype=float)
        if values.shape != (len(self.names),):
            raise InvalidInputError(
                f"full parameters must have shape ({len(self.names)},), got {values.shape}")
        return self.projection @ values


def random_states(robot: Robot, count: int, rng: np.random.Generator,
                  margin: float = _SAMPLE_MARGIN) -> np.ndarray:
    """Random motor states (q, v, a) where the loop closes away from singularities.

    Motor angles are uniform on the circle, kept where the loop closes in the robot's
    assembly mode with ``type1`` and ``|type2|`` above ``margin``; speeds and
    accelerations are standard normal [rad/s, rad/s^2].

    Returns:
        Shape (count, 3, n): ``[k, 0]`` angles [rad], ``[k, 1]`` speeds, ``[k, 2]``
        accelerations.
    """
    from ..robot.singularities import singularity_measures

    n = robot.n_motors
    out = np.empty((count, 3, n))
    k = tries = 0
    while k < count:
        tries += 1
        if tries > 1000 * count:
            raise InvalidInputError(
                f"found only {k} of {count} configurations of {robot.model.name!r} with "
                f"singularity measures above {margin}")
        q = rng.uniform(-np.pi, np.pi, n)
        if robot.is_closed:
            try:
                m = singularity_measures(robot, q)
            except (ClosureError, SingularityError):
                continue
            if m.type1 < margin or abs(m.type2) < margin:
                continue
        out[k] = (q, rng.standard_normal(n), rng.standard_normal(n))
        k += 1
    return out


def base_parameters(robot: Robot, *, armature: bool = True, samples: int = 60,
                    tolerance: float = 1e-8, seed: int = 0) -> BaseParameters:
    """The base parameters of a robot, from its regressor on random states.

    Args:
        robot: A five-bar (or a serial robot).
        armature: Include the motors' armature columns; False takes the armature as
            zero (its parameters then get a zero column in ``projection``).
        samples: Number of random states (:func:`random_states`) stacked.
        tolerance: Relative rank tolerance on the pivoted QR's diagonal [-].
        seed: Seed of the random states.

    Returns:
        The :class:`BaseParameters`.

    Raises:
        InvalidInputError: On a non-positive ``samples`` or ``tolerance``.
    """
    if not isinstance(samples, int | np.integer) or samples < 1:
        raise InvalidInputError(f"samples must be a positive integer, got {samples!r}")
    tolerance = as_positive_float(tolerance, "tolerance")
    regressor = MotorRegressor(robot)
    states = random_states(robot, int(samples), np.random.default_rng(seed))
    w = regressor(states[:, 0], states[:, 1], states[:, 2]).reshape(-1, regressor.n_parameters)
    if not armature:
        w[:, -robot.n_motors:] = 0.0
    return reduce_columns(w, regressor.names, tolerance)


def reduce_columns(w: np.ndarray, names: tuple[str, ...], tolerance: float) -> BaseParameters:
    """The base set of a stacked regressor ``w`` (rows: equations, columns: ``names``).

    A column of zeros (a parameter that never acts, or one left out) is never a base
    column and has zeros in ``projection``.
    """
    import scipy.linalg  # not needed by the rest of pinfivebar: imported here

    _, r, perm = scipy.linalg.qr(w, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.count_nonzero(diag > tolerance * diag[0])) if diag[0] > 0.0 else 0
    base, dependent = perm[:rank], perm[rank:]
    k = scipy.linalg.solve_triangular(r[:rank, :rank], r[:rank, rank:])
    k[np.abs(k) < tolerance] = 0.0
    order = np.argsort(base)  # base columns in the full set's order
    projection = np.zeros((rank, w.shape[1]))
    projection[np.arange(rank), base] = 1.0
    projection[:, dependent] = k
    return BaseParameters(tuple(names), base[order], projection[order], rank, tolerance)
