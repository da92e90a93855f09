r"""Time-optimal retiming of a geometric path within the motors' limits (toppra).

Along a path ``x(s)`` the motor angles are ``q(s)`` (task space: through the inverse
kinematics and the Jacobians), and the motor torques of a closed chain take the form

.. math::

    \tau = a(s)\,\ddot s + b(s)\,\dot s^2 + c(s) + f(s)\,\dot s

(:meth:`pinfivebar.Robot.path_dynamics`: ``a = H q'``, ``b = H q'' + C(q, q') q'``,
``c`` gravity plus the joints' Coulomb friction, ``f`` their viscous friction), one
backend call per grid. The fastest motion is the largest ``\dot s(s)`` for which every
motor stays within ``|\tau| <= \tau_{max}`` and ``|\dot q| <= \dot q_{max}`` (and, if
asked, the endpoint within an acceleration box): toppra's reachability analysis
(Pham & Pham, IEEE T-RO 2018) solves it on a grid of ``s``.

Five details make the result respect the limits at every instant, not only at the grid,
and make it a reference a controller can follow:

- **The grid.** ``grid`` uniform intervals per rest-to-rest piece, and at least
  :data:`PER_PIECE` in each line and each blend of the path (where the dynamics change
  fast).
- **Timing between grid points.** toppra's *interpolation* discretisation enforces each
  interval's constraints at both of its ends, for a constant ``\ddot s`` on the interval
  (``\dot s^2`` linear in ``s``), not a spline through the grid speeds (which overshoots
  the torque limits between grid points).
- **No chattering.** Where the fastest profile rides a limit, toppra's greedy steps
  switch ``\ddot s`` between its extremes from one interval to the next. A linear program
  (:func:`_smooth`) replaces it by the profile of least total variation of ``\ddot s``
  within :data:`SMOOTHING` of it (in ``\dot s^2``), under the same constraints; then
  ``\dot s^2`` is interpolated on :data:`REFINE` knots per interval by cubic Hermite
  pieces whose slope is continuous where ``\ddot s`` is smooth and breaks where it
  switches (a bang-bang corner). Without both, the torque would jump at every grid point
  (a saw-tooth at the grid's rate, which a controller's feedforward passes on).
- **Dense check and tightening.** The torques and speeds of the returned timing are then
  evaluated at least at 2 kHz in time and 4 points per interval. If they exceed a limit
  by a factor ``r > 1``, that limit is scaled by ``1/r`` and the path is retimed again.
- **Viscous friction** ``f(s) \dot s`` is linear in ``\dot s``, not of toppra's form.
  It is bounded: each pass tightens the torque limits by ``|f(s)| \dot s_{prev}(s)``,
  the viscous torque at the previous pass's speeds, the first pass's being those of a
  retiming without viscous friction. A tighter limit gives a pointwise slower profile,
  so the bound holds and the result is feasible; it is conservative by the gap between
  two passes' speeds (the closing dense check uses the real friction at the real
  speeds). Coulomb friction is exact: for a forward motion its sign depends on ``s``
  only, so it is part of ``c(s)`` (at rest, where the joints stick, it is the
  breakaway torque the motors must overcome).

The interpolation scheme is conservative by O(1 / grid): on the tutorial reach the
duration is 1.2 % above a 1500-point linear program's at ``grid=100``, 0.3 % at 400.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._validation import as_finite_float
from ..control.reference import TrajectorySample
from ..exceptions import InfeasibleError, InvalidInputError
from ..robot.paths import task_to_joint
from .limits import as_limit
from .path import Path

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["DEFAULT_GRID", "TimedPath", "TimingReport", "time_optimal"]

#: Grid intervals per rest-to-rest piece of a path, by default.
DEFAULT_GRID = 100
#: Dense check: points per grid interval at least, and the sampling rate at least [Hz].
_DENSE_PER_INTERVAL = 4
_DENSE_RATE = 1000.0
#: Retiming passes at most (friction bound and tightening).
_MAX_PASSES = 12
#: Knots of the returned timing per grid interval, and the jump of s_ddot between two
#: intervals (relative to its largest) up to which it is made continuous (see _refine).
REFINE = 8
KINK = 0.1
#: Fewest grid intervals in each piece of a path (a line, a blend).
PER_PIECE = 24
#: How much lower than the fastest profile (in s_dot^2, relative) a smoother one may be.
SMOOTHING = 0.01
#: Relative slack of the dense check (round-off of the constant-acceleration timing).
_SLACK = 1e-9


class TimingReport(NamedTuple):
    """How a time-optimal path was found.

    Attributes:
        passes: Retiming passes made (toppra calls).
        limit_scale: Factor [-] applied to the torque limits to absorb the overshoot
            between grid points (1.0: none was needed).
        torque_ratio: Largest |tau| / limit over the dense check [-] (<= 1).
        speed_ratio: Largest |q_dot| / limit over the dense check [-] (<= 1).
        dynamics_time: Wall time spent in the robot's dynamics (path_dynamics) [s].
        total_time: Wall time of the whole planning [s].
    """

    passes: int
    limit_scale: float
    torque_ratio: float
    speed_ratio: float
    dynamics_time: float
    total_time: float


@dataclass(frozen=True)
class TimedPath:
    """A geometric path with a timing ``s(t)``: a reference controllers follow.

    ``s(t)`` has a constant acceleration on each grid interval. Before ``start_time`` the
    reference holds the path's start, after ``end_time`` its goal (at rest, or at the
    boundary speed asked for, then held as a position).

    Attributes:
        path: The geometric path.
        s: Grid of the path parameter [m] or [rad], shape (M + 1,).
        speed: Path speed s_dot at the grid points [m/s] or [rad/s], shape (M + 1,).
        times: Times at the grid points [s], shape (M + 1,) (from ``start_time``).
        report: How the timing was found (None for a path timed by hand).
    """

    path: Path
    s: np.ndarray
    speed: np.ndarray
    times: np.ndarray
    report: TimingReport | None = None
    _accel: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s, speed, times = (np.array(a, dtype=float) for a in (self.s, self.speed, self.times))
        if not (s.ndim == 1 and s.shape == speed.shape == times.shape and len(s) >= 2):
            raise InvalidInputError(
                f"s, speed and times must be 1-D of one length >= 2, got shapes "
                f"{s.shape}, {speed.shape}, {times.shape}")
        if not all(np.all(np.isfinite(a)) for a in (s, speed, times)) \
                or np.any(np.diff(s) < 0) or np.any(np.diff(times) < 0) or np.any(speed < 0):
            raise InvalidInputError(
                "s and times must be finite and increasing, speed finite and >= 0")
        ds = np.diff(s)
        with np.errstate(divide="ignore", invalid="ignore"):
            accel = np.where(ds > 0, (speed[1:] ** 2 - speed[:-1] ** 2) / (2.0 * ds), 0.0)
        for a in (s, speed, times, accel):
            a.setflags(write=False)
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "_accel", accel)

    # ----------------------------------------------------------------- the protocol
    @property
    def space(self) -> str:
        """``"task"`` (endpoint [m]) or ``"joint"`` (motor angles [rad])."""
        return self.path.space

    @property
    def start_time(self) -> float:
        """Time at which the motion starts [s]."""
        return float(self.times[0])

    @property
    def end_time(self) -> float:
        """Time at which the goal is reached [s]."""
        return float(self.times[-1])

    @property
    def duration(self) -> float:
        """Duration of the motion [s]."""
        return float(self.times[-1] - self.times[0])

    @property
    def dim(self) -> int:
        """Dimension n of the positions."""
        return self.path.dim

    def timing(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The path parameter, its speed and acceleration at time(s) ``t`` [s].

        Args:
            t: A scalar time or an array of times [s].

        Returns:
            (s, s_dot, s_ddot), each of the shape of ``t``.

        Raises:
            InvalidInputError: If a time is not a finite number.
        """
        try:
            times = np.asarray(t, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"sample times must be numbers [s], got {t!r}") from exc
        if not np.all(np.isfinite(times)):
            raise InvalidInputError(f"sample times must be finite, got {t!r}")
        knots = self.times
        i = np.clip(np.searchsorted(knots, times, side="right") - 1, 0, len(knots) - 2)
        tau = np.clip(times - knots[i], 0.0, None)
        u = self._accel[i]
        sd0 = self.speed[i]
        s = np.minimum(self.s[i] + sd0 * tau + 0.5 * u * tau**2, self.s[i + 1])
        sd = np.maximum(sd0 + u * tau, 0.0)
        sdd = u.copy()
        after = times >= knots[-1]
        before = times < knots[0]
        s = np.where(after, self.s[-1], np.where(before, self.s[0], s))
        sd = np.where(after | before, 0.0, sd)
        sdd = np.where(after | before, 0.0, sdd)
        return s, sd, sdd

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """Positions, velocities and accelerations at time(s) ``t`` [s].

        Args:
            t: A scalar time or an array of N times [s].

        Returns:
            A :class:`~pinfivebar.control.TrajectorySample` with arrays of shape (n,) or
            (N, n): ``x(s)``, ``x'(s) s_dot``, ``x'(s) s_ddot + x''(s) s_dot^2``.
        """
        scalar = np.ndim(t) == 0
        s, sd, sdd = (np.atleast_1d(a) for a in self.timing(t))
        geo = self.path.sample(np.clip(s, 0.0, self.path.length))
        first, second = np.atleast_2d(geo.first), np.atleast_2d(geo.second)
        pos = np.atleast_2d(geo.position)
        vel = first * sd[:, None]
        acc = first * sdd[:, None] + second * (sd**2)[:, None]
        if scalar:
            return TrajectorySample(pos[0], vel[0], acc[0])
        return TrajectorySample(pos, vel, acc)

    def shifted(self, start_time: float) -> TimedPath:
        """The same motion starting at ``start_time`` [s]."""
        start = as_finite_float(start_time, "start_time [s]")
        return TimedPath(self.path, self.s, self.speed, self.times - self.times[0] + start,
                         self.report)


# --------------------------------------------------------------------- the retiming
class _MotorPath(NamedTuple):
    """The motor angles along a grid of s and their derivatives, plus the endpoint's."""

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    dx: np.ndarray | None   # endpoint x'(s), (N, 2) (for acceleration limits)
    ddx: np.ndarray | None  # endpoint x''(s)


def _motor_path(robot: Robot, path: Path, s: np.ndarray, need_endpoint: bool) -> _MotorPath:
    """q(s), q'(s), q''(s) on a grid (task space: the IK and Jacobians of task_to_joint)."""
    geo = path.sample(s)
    if path.space == "task":
        joint = task_to_joint(robot, geo.position, geo.first, geo.second)
        return _MotorPath(s, joint.q, joint.v, joint.a, geo.first, geo.second)
    dx = ddx = None
    if need_endpoint:
        dx, ddx = np.empty((len(s), 2)), np.empty((len(s), 2))
        for i, (q, dq, ddq) in enumerate(zip(geo.position, geo.first, geo.second, strict=True)):
            dyn = robot.motor_dynamics(q, dq)
            assert dyn.jacobian is not None and dyn.jacobian_derivative is not None
            dx[i] = dyn.jacobian @ dq
            ddx[i] = dyn.jacobian @ ddq + dyn.jacobian_derivative @ dq
    return _MotorPath(s, geo.position, geo.first, geo.second, dx, ddx)


def _toppra_profile(grid: _MotorPath, dyn, torque_limit: np.ndarray, viscous: np.ndarray,
                    speed_limit: np.ndarray, acceleration_limit: np.ndarray | None,
                    start_speed: float, goal_speed: float) -> np.ndarray | None:
    """Path speeds at the grid points of the fastest profile, or None if none exists.

    ``viscous``: the viscous torque bound [N m] at each grid point, (N, n), taken off the
    torque limits.
    """
    import toppra
    import toppra.algorithm
    import toppra.constraint

    rows_a, rows_b, rows_c, bounds = [], [], [], []
    finite = np.isfinite(torque_limit)
    if np.any(finite):
        rows_a.append(dyn.a[:, finite])
        rows_b.append(dyn.b[:, finite])
        rows_c.append(dyn.c[:, finite])
        bounds.append(torque_limit[finite][None, :] - viscous[:, finite])
    if acceleration_limit is not None:
        assert grid.dx is not None and grid.ddx is not None
        rows_a.append(grid.dx)
        rows_b.append(grid.ddx)
        rows_c.append(np.zeros_like(grid.dx))
        bounds.append(np.broadcast_to(acceleration_limit, grid.dx.shape))
    constraints = []
    if rows_a:
        a, b, c = (np.hstack(r) for r in (rows_a, rows_b, rows_c))
        bound = np.hstack(bounds)
        if np.any(bound < np.abs(c)):  # the static torques alone exceed the limits
            return None
        m = a.shape[1]
        eye = np.eye(m)
        f = np.broadcast_to(np.vstack([eye, -eye]), (len(grid.s), 2 * m, m)).copy()
        g = np.hstack([bound, bound])
        constraints.append(_Terms(a, b, c, f, g))
    with np.errstate(divide="ignore"):
        per_motor = np.where(np.abs(grid.dq) > 0, speed_limit[None, :] / np.abs(grid.dq),
                             np.inf)
    x_max = np.min(per_motor, axis=1) ** 2
    x_max = np.minimum(x_max, 1e12)  # a bound for toppra's solver on a motionless row
    constraints.append(_Terms(None, None, None, None, None,
                              np.column_stack([np.zeros_like(x_max), x_max])))
    geometric = toppra.SplineInterpolator(grid.s, grid.q)
    algorithm = toppra.algorithm.TOPPRA(constraints, geometric, gridpoints=grid.s,
                                        solver_wrapper="seidel")
    _, sd, _, _ = algorithm.compute_parameterization(start_speed, goal_speed, return_data=True)
    if sd is None or not np.all(np.isfinite(sd)):
        return None
    x = np.maximum(np.asarray(sd, dtype=float) ** 2, 0.0)
    if rows_a:
        x = _smooth(grid.s, x, a, b, c, bound, x_max)
    return np.sqrt(x)


def _smooth(s: np.ndarray, x_star: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray,
            bound: np.ndarray, x_max: np.ndarray) -> np.ndarray:
    """The smoothest profile within SMOOTHING of the fastest one (x = s_dot^2).

    The fastest profile rides its limits by switching s_ddot between its extremes from
    one grid interval to the next where it follows the maximal-velocity curve (toppra's
    greedy steps): a torque that chatters at the grid's rate. A linear program finds the
    profile of least total variation of s_ddot with x >= (1 - SMOOTHING) x_star, under the
    same constraints at both ends of every interval (toppra's interpolation scheme); the
    boundary speeds are kept. The motion is then at most about SMOOTHING / 2 slower. If the
    program fails, the fastest profile is kept.
    """
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n_int = len(s) - 1
    if n_int < 3:
        return x_star
    ds = np.diff(s)
    m = a.shape[1]
    n_x, n_w = n_int + 1, n_int - 1
    k = 1.0 / (2.0 * ds)  # u_i = k_i (x_{i+1} - x_i)
    # Torque rows, one per (interval i, end p = i + e, row j, sign): a_p u_i + b_p x_p + c_p
    # within +-bound_p, i.e. two nonzeros, in columns i and i + 1.
    i = np.arange(n_int)[:, None, None, None]
    e = np.arange(2)[None, :, None, None]
    j = np.arange(m)[None, None, :, None]
    sign = np.array([1.0, -1.0])[None, None, None, :]
    shape = (n_int, 2, m, 2)
    p = np.broadcast_to(i + e, shape)
    jj = np.broadcast_to(j, shape)
    sg = np.broadcast_to(sign, shape)
    ki = np.broadcast_to(k[:, None, None, None], shape)
    a_p, b_p = a[p, jj], b[p, jj]
    at_end = np.broadcast_to(e, shape).astype(float)
    left = sg * (-a_p * ki + (1.0 - at_end) * b_p)
    right = sg * (a_p * ki + at_end * b_p)
    n_t = left.size
    rows_t = np.arange(n_t)
    col_i = np.broadcast_to(i, shape).ravel()
    rows = [rows_t, rows_t]
    cols = [col_i, col_i + 1]
    vals = [left.ravel(), right.ravel()]
    rhs = [(bound[p, jj] - sg * c[p, jj]).ravel()]
    # Total-variation rows: w_i >= +-(u_i - u_{i-1}), i = 1 .. n_int - 1.
    t = np.arange(1, n_int)
    for sgn, offset in ((1.0, n_t), (-1.0, n_t + n_w)):
        r_tv = offset + np.arange(n_w)
        rows += [r_tv] * 4
        cols += [t + 1, t, t - 1, n_x + t - 1]
        vals += [sgn * k[t], -sgn * (k[t] + k[t - 1]), sgn * k[t - 1], -np.ones(n_w)]
        rhs.append(np.zeros(n_w))
    r = n_t + 2 * n_w
    matrix = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(r, n_x + n_w)).tocsr()
    u_star = np.diff(x_star) / (2.0 * ds)
    u_scale = float(np.max(np.abs(u_star))) or 1.0
    x_scale = float(np.max(x_star)) or 1.0
    # Least total variation first; a small reward for speed breaks ties toward fast.
    cost = np.concatenate([-1e-3 * ds.mean() * np.ones(n_x) / x_scale / (s[-1] - s[0]),
                           np.ones(n_w) / u_scale / n_w])
    upper = np.minimum(x_star * (1.0 + 1e-9), np.maximum(x_max, x_star))
    bounds = [((1.0 - SMOOTHING) * x_star[i], upper[i]) for i in range(n_x)]
    bounds[0] = (x_star[0], x_star[0])
    bounds[-1] = (x_star[-1], x_star[-1])
    bounds += [(0.0, None)] * n_w
    result = linprog(cost, A_ub=matrix, b_ub=np.concatenate(rhs), bounds=bounds,
                     method="highs")
    if result.status != 0:
        return x_star
    return np.maximum(np.asarray(result.x[:n_x], dtype=float), 0.0)


def _terms_class():
    """A toppra LinearConstraint of precomputed arrays (made once: toppra is imported late)."""
    import toppra.constraint as tc

    class Terms(tc.LinearConstraint):
        def __init__(self, a, b, c, f, g, xbound=None):
            super().__init__()
            self._arrays = (a, b, c, f, g, xbound)
            self.discretization_type = tc.DiscretizationType.Interpolation
            self.identical = False

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            a, b, c, f, g, xbound = self._arrays
            if a is None:
                return None, None, None, None, None, None, xbound
            return tc.canlinear_colloc_to_interpolate(a, b, c, f, g, xbound, None, gridpoints)

    return Terms


_TERMS: list = []


def _Terms(*args):  # noqa: N802 - a class made on first use
    if not _TERMS:
        _TERMS.append(_terms_class())
    return _TERMS[0](*args)


def _dense_points(s: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Dense s values: >= 4 per grid interval and >= 1 kHz in time."""
    ds = np.diff(s)
    mean = 0.5 * (speed[:-1] + speed[1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(mean > 0, ds / mean, 0.0)
    counts = np.maximum(_DENSE_PER_INTERVAL, np.ceil(dt * _DENSE_RATE * 2.0)).astype(int)
    pieces = [s[i] + ds[i] * np.arange(counts[i]) / counts[i] for i in range(len(ds))]
    return np.concatenate(pieces + [s[-1:]])


def _refine(s: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The profile on REFINE times finer knots, s_ddot made continuous where it is smooth.

    A constant s_ddot per grid interval makes the torque jump at every grid point where
    the profile rides a limit (a saw-tooth at the grid's rate, which a controller's
    feedforward passes on). Here s_dot^2 is a cubic Hermite curve on each interval
    through the grid's values, whose slope 2 s_ddot at a grid point is the mean of the
    two intervals' where they differ by at most KINK of the largest |s_ddot| (a smooth
    stretch), and each interval's own at a switch (a bang-bang corner, kept). It is
    then sampled at REFINE knots per interval, with a constant s_ddot between them.
    """
    ds = np.diff(s)
    x = speed**2
    u = np.diff(x) / (2.0 * ds)
    scale = float(np.max(np.abs(u))) if len(u) else 0.0
    left, right = 2.0 * u, 2.0 * u  # slopes at each interval's start and end
    if len(u) > 1 and scale > 0:
        jump = np.abs(np.diff(u))
        smooth = (jump <= KINK * scale) & (u[:-1] * u[1:] >= 0)
        mean = u[:-1] + u[1:]  # 2 * the mean s_ddot
        right[:-1] = np.where(smooth, mean, right[:-1])
        left[1:] = np.where(smooth, mean, left[1:])
    w = np.arange(REFINE) / REFINE
    h00, h10 = 2 * w**3 - 3 * w**2 + 1, w**3 - 2 * w**2 + w
    h01, h11 = -2 * w**3 + 3 * w**2, w**3 - w**2
    fine_x = (h00[None, :] * x[:-1, None] + h10[None, :] * (ds * left)[:, None]
              + h01[None, :] * x[1:, None] + h11[None, :] * (ds * right)[:, None])
    # No overshoot: within each interval s_dot^2 stays between its end values.
    fine_x = np.clip(fine_x, np.minimum(x[:-1], x[1:])[:, None],
                     np.maximum(x[:-1], x[1:])[:, None])
    fine_s = s[:-1, None] + ds[:, None] * w[None, :]
    fine_s = np.concatenate([fine_s.ravel(), s[-1:]])
    fine_x = np.concatenate([np.maximum(fine_x.ravel(), 0.0), x[-1:]])
    return fine_s, np.sqrt(fine_x)


def _ratios(robot: Robot, path: Path, s: np.ndarray, speed: np.ndarray,
            torque_limit: np.ndarray, speed_limit: np.ndarray, dense: np.ndarray,
            clock: list[float]) -> tuple[float, float]:
    """Largest |tau|/limit and |q_dot|/limit of a profile at dense points."""
    x = np.interp(dense, s, speed**2)  # s_dot^2 is linear in s on each interval
    ds = np.diff(s)
    with np.errstate(divide="ignore", invalid="ignore"):
        u_grid = np.where(ds > 0, np.diff(speed**2) / (2.0 * ds), 0.0)
    interval = np.clip(np.searchsorted(s, dense, side="right") - 1, 0, len(ds) - 1)
    u = u_grid[interval]
    grid = _motor_path(robot, path, dense, False)
    start = _time.perf_counter()
    dyn = robot.path_dynamics(dense, grid.q, grid.dq, grid.ddq)
    clock[0] += _time.perf_counter() - start
    sd = np.sqrt(np.maximum(x, 0.0))
    tau = dyn.a * u[:, None] + dyn.b * x[:, None] + dyn.c + dyn.f * sd[:, None]
    torque = np.abs(tau) / torque_limit[None, :]
    speed_ratio = np.abs(grid.dq) * sd[:, None] / speed_limit[None, :]
    return float(np.max(torque)), float(np.max(speed_ratio))


def _grid(path: Path, s0: float, s1: float, n_grid: int) -> np.ndarray:
    """The grid of s on [s0, s1]: n_grid uniform intervals, and PER_PIECE in each piece.

    Each piece of the path (a line, a blend) gets at least PER_PIECE intervals: in a blend
    the dynamics change fast, and a uniform grid would take big steps of s_ddot there.
    """
    points = [np.linspace(s0, s1, n_grid + 1)]
    breaks = np.asarray(path.breakpoints, dtype=float)
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        lo, hi = max(a, s0), min(b, s1)
        if hi > lo:
            points.append(np.linspace(lo, hi, PER_PIECE + 1))
    grid = np.unique(np.concatenate(points))
    keep = np.concatenate(([True], np.diff(grid) > 1e-9 * (s1 - s0)))
    grid = grid[keep]
    grid[-1] = s1
    return grid


def _time_piece(robot: Robot, path: Path, s0: float, s1: float, n_grid: int,
                torque_limit: np.ndarray, speed_limit: np.ndarray,
                acceleration_limit: np.ndarray | None, start_speed: float,
                goal_speed: float, clock: list[float]) -> tuple[np.ndarray, np.ndarray,
                                                                TimingReport]:
    """The time-optimal profile of one piece [s0, s1] of a path (see the module docstring)."""
    s = _grid(path, s0, s1, n_grid)
    grid = _motor_path(robot, path, s, acceleration_limit is not None)
    start = _time.perf_counter()
    dyn = robot.path_dynamics(s, grid.q, grid.dq, grid.ddq)
    clock[0] += _time.perf_counter() - start
    viscous_coefficient = np.abs(dyn.f)
    has_viscous = bool(np.any(viscous_coefficient > 0))
    bound = np.zeros_like(dyn.a)  # viscous torque bound [N m]
    scale = speed_scale = 1.0
    best: tuple[np.ndarray, np.ndarray, float, float] | None = None
    passes = 0
    for passes in range(1, _MAX_PASSES + 1):  # noqa: B007 - reported
        speed = _toppra_profile(grid, dyn, scale * torque_limit, bound, speed_scale * speed_limit,
                                acceleration_limit, start_speed, goal_speed)
        if speed is None:
            break
        fine_s, fine_speed = _refine(s, speed)
        torque_ratio, speed_ratio = _ratios(robot, path, fine_s, fine_speed, torque_limit,
                                            speed_limit, _dense_points(s, speed), clock)
        feasible = torque_ratio <= 1.0 + _SLACK and speed_ratio <= 1.0 + _SLACK
        if feasible:
            best = (fine_s, fine_speed, torque_ratio, speed_ratio)
            break
        new_bound = viscous_coefficient * speed[:, None]
        if has_viscous and np.any(new_bound > bound * (1.0 + 1e-9) + 1e-15):
            bound = np.maximum(bound, new_bound)  # the next profile is slower: bound holds
            continue
        if torque_ratio > 1.0 + _SLACK:
            scale *= (1.0 - 1e-4) / torque_ratio
        if speed_ratio > 1.0 + _SLACK:
            speed_scale *= (1.0 - 1e-4) / speed_ratio
    if best is None:
        where = _infeasible_point(dyn, torque_limit)
        raise InfeasibleError(
            f"the path cannot be timed within the limits between s = {s0:.6g} and "
            f"{s1:.6g}{where} (torque limits {torque_limit.tolist()} N m, speed limits "
            f"{speed_limit.tolist()}, after {passes} passes)")
    s, speed, torque_ratio, speed_ratio = best
    report = TimingReport(passes, scale, torque_ratio, speed_ratio, 0.0, 0.0)
    return s, speed, report


def _infeasible_point(dyn, torque_limit: np.ndarray) -> str:
    """Where the static torques (gravity and Coulomb friction) alone exceed the limits."""
    excess = np.abs(dyn.c) / torque_limit[None, :]
    if np.max(excess) <= 1.0:
        return ""
    i, k = np.unravel_index(int(np.argmax(excess)), excess.shape)
    return (f": at s = {dyn.s[i]:.6g} motor {k} needs {abs(dyn.c[i, k]):.6g} N m against "
            f"gravity and friction alone, above its limit {torque_limit[k]:.6g} N m")


def time_optimal(robot: Robot, path: Path, *, torque_limit=None, speed_limit=None,
                 acceleration_limit=None, payload: float | None = None,
                 start_speed: float = 0.0, goal_speed: float = 0.0,
                 grid: int = DEFAULT_GRID, start_time: float = 0.0) -> TimedPath:
    """The fastest motion along a path within the motors' torque and speed limits.

    Rest to rest by default (or between given path speeds). A path with stops (corners
    without a blend, see :attr:`Path.stops`) comes to rest at each. See the module
    docstring for the method and how friction is included.

    Args:
        robot: The robot (a five-bar for a task-space path).
        path: The geometric path (:class:`~pinfivebar.planning.Path`).
        torque_limit: Per-motor torque limits [N m] (scalar or (n,)); default the
            robot's ``effort_limit``.
        speed_limit: Per-motor speed limits [rad/s]; default the robot's
            ``velocity_limit``.
        acceleration_limit: Endpoint acceleration limit per axis [m/s^2] (scalar or (2,));
            None: none.
        payload: Point mass at the endpoint [kg] (see :meth:`pinfivebar.Robot.with_payload`);
            None keeps the robot's.
        start_speed: Path speed at the start [m/s] (task) or [rad/s] (joint), >= 0.
        goal_speed: Path speed at the goal [m/s] or [rad/s], >= 0.
        grid: Grid intervals per rest-to-rest piece (>= 10).
        start_time: Time at which the motion starts [s].

    Returns:
        The :class:`TimedPath`; its ``report`` says how it was found.

    Raises:
        InvalidInputError: On bad arguments (the value and the valid range named).
        InfeasibleError: If no motion along the path fits the limits (e.g. gravity alone
            needs more torque than a motor gives somewhere).
        WorkspaceError: If the path leaves the workspace.
        SingularityError: If the path comes near a singularity.
    """
    started = _time.perf_counter()
    if not isinstance(path, Path):
        raise InvalidInputError(
            f"path must be a pinfivebar.planning.Path (Path.line, Path.through), got "
            f"{type(path).__name__}")
    if payload is not None:
        robot = robot.with_payload(payload)
    n = robot.n_motors
    if path.space == "task":
        if not robot.is_closed:
            raise InvalidInputError(
                "a task-space path needs a robot with a loop closure; use a joint-space "
                "path (space='joint') for a serial robot")
    elif path.dim != n:
        raise InvalidInputError(
            f"a joint-space path for this robot must have {n} coordinates, got {path.dim}")
    torques = as_limit(torque_limit, n, "torque_limit", "N m", robot.effort_limit)
    speeds = as_limit(speed_limit, n, "speed_limit", "rad/s", robot.velocity_limit)
    if not np.all(np.isfinite(torques)) and not np.all(np.isfinite(speeds)) \
            and acceleration_limit is None:
        raise InvalidInputError(
            "time_optimal needs a finite torque, speed or acceleration limit: this robot has "
            f"torque limits {torques.tolist()} N m and speed limits {speeds.tolist()} rad/s; "
            "pass torque_limit=... or speed_limit=...")
    accel = None if acceleration_limit is None else as_limit(
        acceleration_limit, 2, "acceleration_limit", "m/s^2", per="axis")
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer) or grid < 10:
        raise InvalidInputError(f"grid must be an integer >= 10 (intervals), got {grid!r}")
    boundary = []
    for name, value in (("start_speed", start_speed), ("goal_speed", goal_speed)):
        v = as_finite_float(value, f"{name} [m/s or rad/s]")
        if v < 0:
            raise InvalidInputError(f"{name} must be >= 0, got {value!r}")
        boundary.append(v)
    t0 = as_finite_float(start_time, "start_time [s]")
    cuts = np.concatenate(([0.0], np.asarray(path.stops, dtype=float), [path.length]))
    clock = [0.0]
    all_s, all_speed, reports = [], [], []
    for k in range(len(cuts) - 1):
        first, last = k == 0, k == len(cuts) - 2
        s, speed, report = _time_piece(
            robot, path, float(cuts[k]), float(cuts[k + 1]), int(grid), torques, speeds,
            accel, boundary[0] if first else 0.0, boundary[1] if last else 0.0, clock)
        all_s.append(s if first else s[1:])
        all_speed.append(speed if first else speed[1:])
        reports.append(report)
    s = np.concatenate(all_s)
    speed = np.concatenate(all_speed)
    ds = np.diff(s)
    mean = 0.5 * (speed[:-1] + speed[1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(ds > 0, ds / mean, 0.0)
    if not np.all(np.isfinite(dt)):
        raise InfeasibleError("the path's timing has an interval at rest (zero speed at both "
                              "ends): the limits leave no motion there")
    times = t0 + np.concatenate(([0.0], np.cumsum(dt)))
    report = TimingReport(sum(r.passes for r in reports),
                          min(r.limit_scale for r in reports),
                          max(r.torque_ratio for r in reports),
                          max(r.speed_ratio for r in reports), clock[0],
                          _time.perf_counter() - started)
    return TimedPath(path, s, speed, times, report)
