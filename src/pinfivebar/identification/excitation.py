r"""Excitation trajectories: finite Fourier series in motor space, optimised for identification.

Each motor follows a finite Fourier series of ``H`` harmonics of the base pulsation
``omega = 2 pi / T`` around a centre configuration ``q_c`` (Swevers et al. 1997), with
``tau = t - t_0``:

.. math::

    q_i(t) = q_{c,i} + \sum_{l=1}^{H} \frac{a_{il}}{l \omega} \sin(l \omega \tau)
             - \frac{b_{il}}{l \omega} \cos(l \omega \tau),

so that ``v_i = sum_l a_il cos(l omega tau) + b_il sin(l omega tau)`` and the
accelerations follow analytically. The motion is periodic (several periods may be
averaged or stacked) and band-limited to ``H / T`` [Hz].

:func:`excitation_trajectory` picks the coefficients ``(a, b)`` that minimise the
condition number of the stacked base regressor (rigid-body base parameters and the
friction columns) over ``samples`` points of a period, subject to, at every sample:

- the loop closes in the robot's assembly mode with the working mode of the centre
  (the signs of the elbow sines and of the type 2 measure unchanged), i.e. the motion
  stays in the workspace of those modes;
- ``type1 >= margin`` and ``|type2| >= margin``
  (:func:`pinfivebar.singularity_measures`);
- ``|v_i| <= max_speed``, ``|a_i| <= max_acceleration`` and the nominal model's torques
  ``|tau_i| <= max_torque``.

The search is scipy's Nelder-Mead on ``log10(cond)`` plus a quadratic penalty on the
constraints' violations, from a seeded random start shrunk until it is feasible; the
best feasible point met is kept, then checked again on a grid ``check_factor`` times
finer (and moved towards the start, then the start shrunk towards the centre, until it
passes there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_positive_float, as_vector
from ..control.planner import MinimumJerkPath
from ..control.reference import TrajectorySample
from ..exceptions import ClosureError, InvalidInputError, SingularityError
from .base import base_parameters
from .derivatives import DerivativeFilter
from .regressor import MotorRegressor, friction_regressor, model_parameters

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["ExcitationPath", "FourierExcitation", "excitation_trajectory"]


@dataclass(frozen=True)
class FourierExcitation:
    """A finite Fourier series per motor around a centre configuration (see the module).

    Attributes:
        centre: Centre configuration ``q_c`` [rad], shape (n,).
        period: Period ``T`` [s].
        sine: Coefficients ``a_il`` [rad/s], shape (n, H).
        cosine: Coefficients ``b_il`` [rad/s], shape (n, H).
        start_time: Time ``t_0`` at which the series' phase is zero [s].
        condition_number: Condition number [-] of the stacked base regressor over one
            period, as optimised (NaN if not computed).
        initial_condition_number: The same [-] at the optimisation's feasible start.
    """

    centre: np.ndarray
    period: float
    sine: np.ndarray
    cosine: np.ndarray
    start_time: float = 0.0
    condition_number: float = field(default=math.nan, compare=False)
    initial_condition_number: float = field(default=math.nan, compare=False)

    def __post_init__(self) -> None:
        centre = np.array(self.centre, dtype=float)
        if centre.ndim != 1 or not np.all(np.isfinite(centre)):
            raise InvalidInputError(f"centre must be a finite vector [rad], got {self.centre!r}")
        n = len(centre)
        coeffs = []
        for name in ("sine", "cosine"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] < 1 \
                    or not np.all(np.isfinite(arr)):
                raise InvalidInputError(
                    f"{name} must be finite with shape ({n}, harmonics >= 1), got shape "
                    f"{arr.shape}")
            coeffs.append(arr)
        if coeffs[0].shape != coeffs[1].shape:
            raise InvalidInputError(
                f"sine and cosine must have the same shape, got {coeffs[0].shape} and "
                f"{coeffs[1].shape}")
        object.__setattr__(self, "period", as_positive_float(self.period, "period [s]"))
        start = float(self.start_time)
        if not math.isfinite(start):
            raise InvalidInputError(f"start_time [s] must be finite, got {self.start_time!r}")
        object.__setattr__(self, "start_time", start)
        for name, arr in (("centre", centre), ("sine", coeffs[0]), ("cosine", coeffs[1])):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def harmonics(self) -> int:
        """Number of harmonics H."""
        return int(self.sine.shape[1])

    @property
    def bandwidth(self) -> float:
        """Frequency of the highest harmonic, H / T [Hz]."""
        return self.harmonics / self.period

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """Motor angles [rad], speeds [rad/s] and accelerations [rad/s^2] at time(s) t [s].

        Returns:
            A :class:`~pinfivebar.control.planner.TrajectorySample`, arrays of shape (n,)
            for a scalar time, (N, n) for N times.
        """
        times = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(times)):
            raise InvalidInputError(f"sample times must be finite numbers [s], got {t!r}")
        scalar = times.ndim == 0
        w = 2.0 * math.pi / self.period * np.arange(1, self.harmonics + 1)  # (H,)
        phase = (np.atleast_1d(times) - self.start_time)[:, None] * w  # (N, H)
        sin, cos = np.sin(phase), np.cos(phase)
        a, b = self.sine, self.cosine
        q = self.centre + (sin / w) @ a.T - (cos / w) @ b.T
        v = cos @ a.T + sin @ b.T
        acc = (-sin * w) @ a.T + (cos * w) @ b.T
        if scalar:
            return TrajectorySample(q[0], v[0], acc[0])
        return TrajectorySample(q, v, acc)

    def q(self, t: float | np.ndarray) -> np.ndarray:
        """Motor angles [rad] at time(s) t [s]."""
        return self.sample(t).position

    def v(self, t: float | np.ndarray) -> np.ndarray:
        """Motor speeds [rad/s] at time(s) t [s]."""
        return self.sample(t).velocity

    def a(self, t: float | np.ndarray) -> np.ndarray:
        """Motor accelerations [rad/s^2] at time(s) t [s]."""
        return self.sample(t).acceleration

    def derivative_filter(self, factor: float = 10.0) -> DerivativeFilter:
        """A :class:`DerivativeFilter` with its cut-off ``factor`` times the bandwidth [Hz]."""
        return DerivativeFilter(cutoff=as_positive_float(factor, "factor") * self.bandwidth)

    def reference(self, periods: int = 1) -> ExcitationPath:
        """This series as a joint-space reference for pinfivebar's controllers.

        Args:
            periods: Number of periods the reference lasts (from ``start_time``).

        Returns:
            An :class:`ExcitationPath` (a :class:`~pinfivebar.MinimumJerkPath` whose
            :meth:`~ExcitationPath.sample` is this series), e.g. for
            ``ComputedTorqueController(excitation.reference(3), kp, kd)``.
        """
        if not isinstance(periods, int | np.integer) or periods < 1:
            raise InvalidInputError(f"periods must be a positive integer, got {periods!r}")
        end = self.start_time + periods * self.period
        points = np.array([self.q(self.start_time), self.q(end)])
        return ExcitationPath(points, np.array([periods * self.period]), space="joint",
                              start_time=self.start_time, excitation=self)


@dataclass(frozen=True)
class ExcitationPath(MinimumJerkPath):
    """A :class:`FourierExcitation` as a joint-space controller reference.

    pinfivebar's controllers take a :class:`~pinfivebar.MinimumJerkPath`; this subclass
    keeps its start, goal, duration and times and samples the Fourier series instead of
    the minimum-jerk segment (the series holds its last state past the end).

    Attributes:
        excitation: The series sampled.
    """

    excitation: FourierExcitation | None = None

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """Motor angles [rad], speeds [rad/s] and accelerations [rad/s^2] of the series."""
        if self.excitation is None:
            return super().sample(t)
        times = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(times)):
            raise InvalidInputError(f"sample times must be finite numbers [s], got {t!r}")
        return self.excitation.sample(np.minimum(times, self.end_time))


class _Design:
    """The constraints and the criterion of the optimisation, on one time grid."""

    def __init__(self, robot: Robot, centre: np.ndarray, period: float, harmonics: int,
                 samples: int, margin: float, limits: tuple[np.ndarray, np.ndarray, np.ndarray],
                 armature: bool, friction: bool) -> None:
        from ..robot.singularities import singularity_measures

        self.robot = robot
        self.measures = singularity_measures
        self.centre = centre
        self.period = period
        self.shape = (robot.n_motors, harmonics)
        self.times = np.arange(samples) * period / samples
        self.margin = margin
        self.max_speed, self.max_acceleration, self.max_torque = limits
        self.regressor = MotorRegressor(robot)
        self.columns = base_parameters(robot, armature=armature).columns
        nominal = model_parameters(robot)
        self.nominal = nominal if armature else np.concatenate(
            [nominal[:-robot.n_motors], np.zeros(robot.n_motors)])
        self.friction = friction
        m = singularity_measures(robot, centre)
        self.signs = (np.sign(m.legs[0]), np.sign(m.legs[1]), np.sign(m.type2))
        self.best: tuple[float, np.ndarray] | None = None

    def series(self, x: np.ndarray, times: np.ndarray | None = None) -> TrajectorySample:
        n = x.size // 2
        ex = FourierExcitation(self.centre, self.period, x[:n].reshape(self.shape),
                               x[n:].reshape(self.shape))
        return ex.sample(self.times if times is None else times)

    def evaluate(self, x: np.ndarray, times: np.ndarray | None = None
                 ) -> tuple[float, float]:
        """(violation, condition number) of coefficients x; violation 0 when feasible."""
        s = self.series(x, times)
        violation = float(np.sum(np.maximum(np.abs(s.velocity) / self.max_speed - 1.0, 0.0)**2)
                          + np.sum(np.maximum(np.abs(s.acceleration) / self.max_acceleration
                                              - 1.0, 0.0)**2))
        rows = []
        for q, v, a in zip(s.position, s.velocity, s.acceleration, strict=True):
            try:
                m = self.measures(self.robot, q)
            except (ClosureError, SingularityError):
                violation += 1.0 + float(np.sum((q - self.centre)**2))
                continue
            for sign, value in zip(self.signs, (*m.legs, m.type2), strict=True):
                violation += max(self.margin - sign * value, 0.0)**2 / self.margin**2
            w = self.regressor(q, v, a)
            tau = w @ self.nominal
            violation += float(np.sum(np.maximum(np.abs(tau) / self.max_torque - 1.0, 0.0)**2))
            rows.append(w[:, self.columns])
        if violation > 0.0:
            return violation, math.inf
        w = np.concatenate(rows)
        if self.friction:
            f = friction_regressor(s.velocity)
            w = np.hstack([w, f.reshape(-1, f.shape[2])])
        return 0.0, float(np.linalg.cond(w))

    def objective(self, x: np.ndarray) -> float:
        violation, cond = self.evaluate(x)
        if violation > 0.0:
            return 20.0 + 100.0 * violation
        value = math.log10(cond)
        if self.best is None or value < self.best[0]:
            self.best = (value, x.copy())
        return value


def excitation_trajectory(robot: Robot, period: float = 10.0, harmonics: int = 5, *,
                          centre: np.ndarray | None = None, margin: float = 0.2,
                          max_speed: float | np.ndarray | None = None,
                          max_acceleration: float | np.ndarray = math.inf,
                          max_torque: float | np.ndarray | None = None,
                          samples: int | None = None, max_evaluations: int = 400,
                          armature: bool = True, friction: bool = True,
                          check_factor: int = 8, seed: int = 0) -> FourierExcitation:
    """An excitation trajectory optimised for the condition number of the base regressor.

    Args:
        robot: The five-bar to excite (its nominal model gives the torque check).
        period: Period T of the series [s].
        harmonics: Number of harmonics H (the bandwidth is H / T [Hz]).
        centre: Centre configuration [rad]; default: the motor angles of the workspace
            grid point farthest from both singularity types (largest
            ``min(type1, |type2|)``).
        margin: Smallest ``type1`` and ``|type2|`` allowed at a sample [-].
        max_speed: Bound on each motor's speed [rad/s]; default the URDF velocity limits.
        max_acceleration: Bound on each motor's acceleration [rad/s^2].
        max_torque: Bound on each motor's nominal torque [N m]; default the URDF effort
            limits.
        samples: Samples per period of the criterion and constraints; default 12 H.
        max_evaluations: Budget of criterion evaluations of the search.
        armature: Include the armature in the base set whose regressor is conditioned.
        friction: Include the viscous and Coulomb columns in the conditioned regressor.
        check_factor: The final check runs on a grid this many times finer.
        seed: Seed of the random start.

    Returns:
        The :class:`FourierExcitation`, with its condition numbers before and after the
        search.

    Raises:
        InvalidInputError: On bad arguments, a centre within ``margin`` of a singularity,
            or when no feasible start is found.
    """
    import scipy.optimize  # slow to import: only where it is used

    from ..robot.singularities import singularity_measures

    if not getattr(robot, "is_closed", False):
        raise InvalidInputError(
            f"excitation_trajectory needs a five-bar Robot, got {robot!r}")
    period = as_positive_float(period, "period [s]")
    for name, value, low in (("harmonics", harmonics, 1), ("max_evaluations", max_evaluations, 1),
                             ("check_factor", check_factor, 1)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise InvalidInputError(f"{name} must be an integer >= {low}, got {value!r}")
    if samples is None:
        samples = 12 * harmonics
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) \
            or samples < 2 * harmonics + 1:
        raise InvalidInputError(
            f"samples must be an integer >= 2 harmonics + 1 = {2 * harmonics + 1}, got "
            f"{samples!r}")
    margin = as_positive_float(margin, "margin")
    if margin >= 1.0:
        raise InvalidInputError(f"margin must be in (0, 1) (a sine), got {margin}")
    n = robot.n_motors
    limits = (_bound(max_speed, robot.velocity_limit, n, "max_speed [rad/s]"),
              _bound(max_acceleration, None, n, "max_acceleration [rad/s^2]"),
              _bound(max_torque, robot.effort_limit, n, "max_torque [N m]"))
    centre = _default_centre(robot) if centre is None else as_vector(centre, n, "centre [rad]")
    try:
        m = singularity_measures(robot, centre)
    except (ClosureError, SingularityError) as exc:
        raise InvalidInputError(f"the loop does not close at centre {centre.tolist()} rad: "
                                f"{exc}") from exc
    if m.type1 < margin or abs(m.type2) < margin:
        raise InvalidInputError(
            f"centre {centre.tolist()} rad is within margin {margin} of a singularity "
            f"(type1 = {m.type1:.3g}, |type2| = {abs(m.type2):.3g}); choose another centre "
            "or a smaller margin")
    design = _Design(robot, centre, period, harmonics, samples, margin, limits, armature,
                     friction)
    rng = np.random.default_rng(seed)
    w = 2.0 * math.pi / period * np.arange(1, harmonics + 1)
    # Start: each harmonic moves its motor by about 0.3 rad / H, then shrink until feasible.
    x0 = np.concatenate([rng.standard_normal((n, harmonics)) * w * 0.3 / harmonics
                         for _ in range(2)], axis=None)
    for _ in range(40):
        violation, initial = design.evaluate(x0)
        if violation == 0.0:
            break
        x0 *= 0.7
    else:
        raise InvalidInputError(
            f"no feasible excitation found around centre {centre.tolist()} rad with margin "
            f"{margin} and the bounds given")
    design.best = (math.log10(initial), x0.copy())
    scipy.optimize.minimize(design.objective, x0, method="Nelder-Mead",
                            options={"maxfev": int(max_evaluations), "adaptive": True,
                                     "xatol": 1e-6, "fatol": 1e-6})
    x = design.best[1]
    fine = np.arange(samples * check_factor) * period / (samples * check_factor)
    # The finer check: move towards the start, then shrink the start, until it passes.
    candidates = [0.5**k * x + (1.0 - 0.5**k) * x0 for k in range(12)]
    candidates += [0.7**k * x0 for k in range(40)]
    for x in candidates:
        if design.evaluate(x, fine)[0] == 0.0:
            break
    else:
        raise InvalidInputError(
            f"no excitation around centre {centre.tolist()} rad passes the constraints on "
            f"{len(fine)} samples; lower the margin or the bounds' demands")
    cond = design.evaluate(x)[1]
    half = x.size // 2
    return FourierExcitation(centre, period, x[:half].reshape(n, harmonics),
                             x[half:].reshape(n, harmonics), condition_number=cond,
                             initial_condition_number=initial)


def _bound(value, default, n: int, name: str) -> np.ndarray:
    """A positive bound per motor (inf: none); ``default`` when value is None (0: none)."""
    if value is None:
        value = np.inf if default is None else np.where(np.asarray(default) > 0.0,
                                                         default, np.inf)
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if arr.shape != (n,) or np.any(np.isnan(arr)) or np.any(arr <= 0.0):
        raise InvalidInputError(f"{name} must be > 0, one value or {n}, got {value!r}")
    return np.array(arr)


def _default_centre(robot: Robot) -> np.ndarray:
    """Motor angles of the workspace point farthest from both singularity types."""
    from ..model.workspace import compute_workspace

    ws = compute_workspace(robot, resolution=81)
    score = np.where(ws.reachable, np.minimum(ws.type1, np.abs(ws.type2)), -np.inf)
    iy, ix = np.unravel_index(int(np.argmax(score)), score.shape)
    return robot.inverse_kinematics(np.array([ws.x[ix], ws.y[iy]]))
