r"""Feasibility before running: does a reference fit the motors' torque and speed limits?

:func:`check_feasible` samples a reference densely, maps it to the motors (through the
inverse kinematics and Jacobians for a task-space reference,
:func:`~pinfivebar.control.controllers.reference_samples`), computes the torques the
motors need -- :meth:`Robot.motor_torque <pinfivebar.Robot.motor_torque>`, the inverse
dynamics plus the joints' viscous and Coulomb friction at a sliding state -- and
compares them and the motor speeds with the limits. The :class:`Feasibility` it returns
is falsy when the reference needs more than the limits allow somewhere, and says where,
by how much, and by what factor the duration must grow.

The factor is that of a uniform time scaling :math:`t \to k t` (:math:`k \ge 1`): the
path of the motors is unchanged, their speeds become :math:`v / k` and their
accelerations :math:`a / k^2`. The rigid-body torque :math:`H a + C(q, v) v` is linear
in :math:`a` and quadratic in :math:`v`, viscous friction is linear in :math:`v` and
Coulomb friction keeps its sign, so with :math:`u = 1 / k` each sample's torque is
exactly a quadratic in :math:`u`,

.. math::

    \tau(u) = A u^2 + B u + C,\qquad A = H a + C(q, v) v,\quad
    B = \text{viscous}(v),\quad C = g(q) + \text{Coulomb}(\operatorname{sign} v),

whose three terms are read off the robot's own inverse dynamics and friction. The
condition :math:`|\tau(u)| \le \tau_{max}` need not hold for every slower timing once it
holds for one (friction and gravity can help one part of a motion and hurt another), so
the factor returned is the smallest :math:`k` from which *every* slower timing fits: the
first :math:`u` at which some sample's quadratic leaves its bounds, found from their
roots, not by bisection. In the usual case, where the torque falls as the motion slows,
it is the smallest factor that fits. It is then checked by evaluating the robot's
torques at the retimed samples, with a margin of a part in a billion (:data:`NUDGE`)
against rounding. The static part :math:`C` does not shrink with :math:`k`: when it
alone exceeds a limit (gravity or Coulomb friction against a tiny torque limit), no
timing fits and the factor is ``inf``, as it is beyond :data:`MAX_DURATION_FACTOR`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_positive_float
from ..control.controllers import reference_samples
from ..control.reference import Reference, check_reference
from ..exceptions import InvalidInputError
from .limits import as_limit

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["Feasibility", "check_feasible"]

#: Fewest samples of a reference :func:`check_feasible` takes, whatever its rate.
MIN_SAMPLES = 200
#: Most samples it takes (a rate that asks for more is refused).
MAX_SAMPLES = 2_000_000
#: Largest duration factor reported as finite; beyond it the reference "never" fits.
MAX_DURATION_FACTOR = 1e6
#: Relative margin added to the duration factor found at the boundary [-].
NUDGE = 1e-9
#: The quantities a limit is set on.
QUANTITIES = ("torque", "speed")


@dataclass(frozen=True)
class Feasibility:
    """Whether a reference fits the motors' limits, where it does not and by how much.

    Truthy when it fits (``bool(result) == result.ok``); ``str(result)`` is its reason.

    Attributes:
        ok: True if the torque and the speed stay within their limits at every sample.
        torque_ratio: Largest |tau| / torque limit over the samples and motors [-] (0
            where a limit is infinite); above 1 the reference needs more torque than
            allowed.
        speed_ratio: Largest |v| / speed limit [-], likewise.
        worst_time: Time of the sample with the largest of the two ratios [s].
        worst_motor: Index of the motor there (motor-coordinate order).
        worst_quantity: ``"torque"`` or ``"speed"``: which ratio is the larger.
        duration_factor: By what factor [-] the whole duration must grow (uniform time
            scaling) for the reference to fit: 1.0 when it fits; ``inf`` when no slower
            timing does (the static torque alone exceeds a limit). See the module
            docstring for how it is found.
        times: Sample times [s], shape (N,).
        torque: Motor torques the reference needs [N m], shape (N, n) (friction included).
        speed: Motor speeds [rad/s], shape (N, n).
        torque_limit: The torque limit of each motor [N m], shape (n,) (inf: none).
        speed_limit: The speed limit of each motor [rad/s], shape (n,) (inf: none).
        reason: In words: where, by how much and the factor, or that it fits and with
            which margins.
    """

    ok: bool
    torque_ratio: float
    speed_ratio: float
    worst_time: float
    worst_motor: int
    worst_quantity: str
    duration_factor: float
    times: np.ndarray
    torque: np.ndarray
    speed: np.ndarray
    torque_limit: np.ndarray
    speed_limit: np.ndarray
    reason: str

    def __bool__(self) -> bool:
        """``ok``: True if the reference fits the limits."""
        return self.ok

    def __str__(self) -> str:
        """The reason, in words."""
        return self.reason


def check_feasible(robot: Robot, reference: Reference, *, torque_limit=None,
                   speed_limit=None, rate: float = 1000.0) -> Feasibility:
    """Check a reference against the motors' torque and speed limits before running it.

    The reference is sampled on ``[start_time, end_time]`` at ``rate`` (at least
    :data:`MIN_SAMPLES` samples, both ends included) and mapped to motor angles, speeds
    and accelerations; the torques the motors need are
    :meth:`Robot.motor_torque <pinfivebar.Robot.motor_torque>` at each sample (inverse
    dynamics plus friction). A limit is checked at the samples only: between them the
    torque of a smooth reference differs by a fraction of order (pi / (rate T))^2.

    Args:
        robot: The robot.
        reference: What to check (the reference protocol,
            :class:`~pinfivebar.control.Reference`: a
            :class:`~pinfivebar.MinimumJerkPath`, a planned timed path), in task space
            (a closed robot's endpoint [m]) or joint space (motor angles [rad]).
        torque_limit: Motor torque limit [N m], one for all motors or one per motor,
            > 0 (inf: none); default the robot's ``effort_limit`` (where it is 0: none,
            as in :func:`~pinfivebar.simulate`).
        speed_limit: Motor speed limit [rad/s], likewise; default the robot's
            ``velocity_limit``.
        rate: Sampling rate [Hz], > 0.

    Returns:
        The :class:`Feasibility`: falsy if a limit is exceeded somewhere.

    Raises:
        InvalidInputError: If the reference does not implement the protocol, a limit is
            not > 0 (or not one number or one per motor), or the rate is not > 0 or asks
            for more than :data:`MAX_SAMPLES` samples.
        WorkspaceError: If a task-space reference leaves the workspace.
        SingularityError: If it comes too close to a singularity.

    Example:
        >>> import pinfivebar as pf
        >>> from pinfivebar.planning.feasibility import check_feasible
        >>> robot = pf.load_robot()
        >>> reach = pf.minimum_jerk([0.273, 0.273], [0.073, 0.173], 0.5)
        >>> verdict = check_feasible(robot, reach, torque_limit=0.5)
        >>> bool(verdict), round(verdict.duration_factor, 3)  # 1.013 s would fit
        (False, 2.026)
    """
    check_reference(reference)
    n = robot.n_motors
    tau_max = as_limit(torque_limit, n, "torque_limit", "N m", robot.effort_limit)
    v_max = as_limit(speed_limit, n, "speed_limit", "rad/s", robot.velocity_limit)
    rate = as_positive_float(rate, "rate [Hz]")
    start, end = float(reference.start_time), float(reference.end_time)
    span = (end - start) * rate
    if not span <= MAX_SAMPLES:
        raise InvalidInputError(
            f"rate = {rate} Hz over the reference's {end - start} s asks for "
            f"{span:.3g} samples; at most {MAX_SAMPLES} (lower the rate)")
    count = max(MIN_SAMPLES, math.ceil(span - 1e-9) + 1)
    times = np.linspace(start, end, count)
    samples = reference_samples(robot, reference, times)
    q, v, a = (np.array(x, dtype=float) for x in (samples.q, samples.v, samples.a))
    quad, lin, static = _torque_terms(robot, times, q, v, a)
    tau = quad + lin + static
    torque_ratios = _ratio(tau, tau_max)
    speed_ratios = _ratio(v, v_max)
    torque_ratio, speed_ratio = float(torque_ratios.max()), float(speed_ratios.max())
    ok = torque_ratio <= 1.0 and speed_ratio <= 1.0
    quantity = "torque" if torque_ratio >= speed_ratio else "speed"
    ratios = torque_ratios if quantity == "torque" else speed_ratios
    sample, motor = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
    factor = 1.0
    if not ok:
        factor = _duration_factor(robot, q, v, a, quad, lin, static, tau_max, v_max,
                                  speed_ratio)
    result = dict(ok=ok, torque_ratio=torque_ratio, speed_ratio=speed_ratio,
                  worst_time=float(times[sample]), worst_motor=int(motor),
                  worst_quantity=quantity, duration_factor=float(factor), times=times,
                  torque=tau, speed=v, torque_limit=tau_max, speed_limit=v_max)
    for array in (times, tau, v, tau_max, v_max):
        array.setflags(write=False)
    reason = _reason(robot, result, int(sample), static)
    return Feasibility(**result, reason=reason)


def _ratio(values: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """|values| / limit per sample and motor, 0 where the limit is infinite."""
    finite = np.isfinite(limit)
    return np.where(finite, np.abs(values) / np.where(finite, limit, 1.0), 0.0)


def _torque_terms(robot: Robot, times: np.ndarray, q: np.ndarray, v: np.ndarray,
                  a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The terms A (inertial and velocity-product), B (viscous), C (gravity, Coulomb).

    tau = A + B + C is :meth:`Robot.motor_torque`; under t -> k t it is A/k^2 + B/k + C.
    They are :meth:`Robot.path_dynamics` along the samples with the path parameter the
    time itself (s_dot = 1, s_ddot = 0): A = b, B = f, C = c, in one backend call.
    """
    terms = robot.path_dynamics(times, q, v, a)
    return terms.b, terms.f, terms.c


def _first_exceeding(a: np.ndarray, b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """First u > 0 at which a u^2 + b u + d > 0, given d <= 0 (inf if it never is).

    Elementwise. A double root (the quadratic touching 0) counts as exceeding: the
    answer is then conservative by nothing more than a point.
    """
    out = np.full(np.shape(d), np.inf)
    at_zero = d == 0.0
    # d == 0: q(u) = u (a u + b) > 0 just after 0 if b > 0, or b == 0 and a > 0;
    # with b < 0 it becomes positive at -b / a if a > 0.
    out[at_zero & ((b > 0.0) | ((b == 0.0) & (a > 0.0)))] = 0.0
    later = at_zero & (b < 0.0) & (a > 0.0)
    out[later] = -b[later] / a[later]
    neg = ~at_zero
    linear = neg & (a == 0.0)
    rising = linear & (b > 0.0)
    out[rising] = -d[rising] / b[rising]
    quadratic = neg & (a != 0.0)
    disc = b * b - 4.0 * a * d
    real = quadratic & (disc >= 0.0)
    aa, bb, dd = a[real], b[real], d[real]
    half = -0.5 * (bb + np.where(bb >= 0.0, 1.0, -1.0) * np.sqrt(disc[real]))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.stack([half / aa, np.where(half != 0.0, dd / half, np.nan)])
    roots = np.where(roots > 0.0, roots, np.inf)
    out[real] = np.min(roots, axis=0)
    return out


def _duration_factor(robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                     quad: np.ndarray, lin: np.ndarray, static: np.ndarray,
                     tau_max: np.ndarray, v_max: np.ndarray, speed_ratio: float) -> float:
    """Smallest k >= 1 from which every slower uniform timing t -> k t fits (see module)."""
    finite = np.isfinite(tau_max)
    limit = np.broadcast_to(np.where(finite, tau_max, 1.0), static.shape)
    mask = np.broadcast_to(finite, static.shape)
    if np.any(np.abs(static[mask]) > limit[mask]):
        return math.inf  # the static torque alone exceeds a limit: no k helps
    qa, qb, qc, lim = quad[mask], lin[mask], static[mask], limit[mask]
    first = np.minimum(_first_exceeding(qa, qb, qc - lim),      # tau(u) > +limit
                       _first_exceeding(-qa, -qb, -qc - lim))   # tau(u) < -limit
    u_star = float(first.min(initial=math.inf))
    factor = max(1.0, speed_ratio, 1.0 / u_star if u_star > 0.0 else math.inf)
    if factor > MAX_DURATION_FACTOR:
        return math.inf
    # A part in a billion more keeps a reference retimed by the factor (whose samples
    # are rounded differently) inside; then check with the robot's torques at the
    # retimed samples, nudging further if rounding still left it a hair over.
    factor *= 1.0 + NUDGE
    step = 1e-8
    while _retimed_ratio(robot, q, v, a, factor, tau_max, v_max) > 1.0:
        if step > 1e-3:  # cannot happen for this model; double until it fits
            while factor <= MAX_DURATION_FACTOR and \
                    _retimed_ratio(robot, q, v, a, factor, tau_max, v_max) > 1.0:
                factor *= 2.0
            return factor if factor <= MAX_DURATION_FACTOR else math.inf
        factor *= 1.0 + step
        step *= 10.0
    return factor


def _retimed_ratio(robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, k: float,
                   tau_max: np.ndarray, v_max: np.ndarray) -> float:
    """Largest torque or speed ratio of the samples retimed by t -> k t."""
    vk, ak = v / k, a / (k * k)
    tau = np.array([robot.motor_torque(q[i], vk[i], ak[i]) for i in range(len(q))])
    return float(max(_ratio(tau, tau_max).max(), _ratio(vk, v_max).max()))


def _reason(robot: Robot, result: dict, sample: int, static: np.ndarray) -> str:
    """The verdict in words: margins when it fits; where, how much and the factor if not."""
    torque_pct, speed_pct = 100.0 * result["torque_ratio"], 100.0 * result["speed_ratio"]
    if result["ok"]:
        return (f"within the limits: {torque_pct:.1f} % of torque, {speed_pct:.1f} % of "
                f"speed (at most; motor {result['worst_motor']}, t = "
                f"{result['worst_time']:.4g} s, {result['worst_quantity']})")
    motor, time = result["worst_motor"], result["worst_time"]
    name = robot.motor_joints[motor] if motor < len(robot.motor_joints) else str(motor)
    if result["worst_quantity"] == "torque":
        value = result["torque"][sample, motor]
        limit = result["torque_limit"][motor]
        where = (f"needs {100.0 * abs(value) / limit:.1f} % of the torque limit: motor "
                 f"{motor} ({name}) at t = {time:.4g} s, {value:.4g} N m for a limit of "
                 f"+-{limit:.4g} N m")
    else:
        value = result["speed"][sample, motor]
        limit = result["speed_limit"][motor]
        where = (f"needs {100.0 * abs(value) / limit:.1f} % of the speed limit: motor "
                 f"{motor} ({name}) at t = {time:.4g} s, {value:.4g} rad/s for a limit of "
                 f"+-{limit:.4g} rad/s")
    others = f"(peaks: {torque_pct:.1f} % of torque, {speed_pct:.1f} % of speed)"
    factor = result["duration_factor"]
    if math.isfinite(factor):
        return (f"{where} {others}; the duration must grow by a factor "
                f"{factor:.4g} (uniform time scaling) to fit")
    static_ratios = _ratio(static, result["torque_limit"])
    i, j = np.unravel_index(int(np.argmax(static_ratios)), static_ratios.shape)
    if static_ratios[i, j] > 1.0:
        why = (f"the static torque (gravity and Coulomb friction) alone needs "
               f"{static[i, j]:.4g} N m for a limit of +-{result['torque_limit'][j]:.4g} N m "
               f"at motor {j}, t = {result['times'][i]:.4g} s")
    else:
        why = f"it would need a factor above {MAX_DURATION_FACTOR:g}"
    return f"{where} {others}; no slower timing fits: {why} (duration factor inf)"
