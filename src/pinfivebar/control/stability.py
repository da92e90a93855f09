r"""Stability of a PD loop run as a sampled (digital) controller with zero-order hold.

In continuous time a PD controller on a passive mechanism cannot go unstable. Sampled
at period T with the torque held in between, it can: the plant linearised at a rest
pose ``q*`` (equilibrium torque ``g(q*)``),

.. math::

    \dot x = A x + B u,\quad x = (\delta q, \delta v),\quad
    A = \begin{bmatrix} 0 & I \\ \partial a/\partial q & \partial a/\partial v
    \end{bmatrix},\quad B = \begin{bmatrix} 0 \\ H^{-1} \end{bmatrix},

is discretised exactly, ``Phi = e^{A T}``, ``Gamma = int_0^T e^{A s} ds B``, and closed
with ``u_k = -K_p dq_k - K_d dv_k`` (measured speed) or with the backward difference
``(dq_k - dq_{k-1}) / T``. The loop is stable while every eigenvalue of the closed-loop
matrix lies inside the unit circle; with the tutorial's gains ``K_p = K``,
``K_d = k K`` the smallest K that breaks this is the predicted threshold.

The same threshold found by simulating the nonlinear loop is in
:mod:`pinfivebar.simulation.thresholds`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.linalg import expm

from .._validation import as_positive_float, as_vector
from ..exceptions import InvalidInputError

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "SampledLoopStability",
    "critical_gain",
    "sampled_loop_stability",
]

_ESTIMATES = ("measured", "backward_difference")


class SampledLoopStability(NamedTuple):
    """Eigenvalues of a linearised sampled PD loop.

    Attributes:
        eigenvalues: Closed-loop eigenvalues (complex), shape (m,).
        spectral_radius: Largest eigenvalue modulus; > 1 means unstable.
        mass_matrix_eigenvalues: Eigenvalues of H at the pose [kg m^2].
    """

    eigenvalues: np.ndarray
    spectral_radius: float
    mass_matrix_eigenvalues: np.ndarray


def _linearise(robot: Robot, q: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of the motor dynamics at rest at q, by central differences."""
    n = robot.n_motors
    tau0 = robot.gravity_forces(q)
    zero = np.zeros(n)
    a_q = np.empty((n, n))
    a_v = np.empty((n, n))
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = eps
        a_q[:, j] = (robot.forward_dynamics(q + dq, zero, tau0)
                     - robot.forward_dynamics(q - dq, zero, tau0)) / (2 * eps)
        a_v[:, j] = (robot.forward_dynamics(q, dq, tau0)
                     - robot.forward_dynamics(q, -dq, tau0)) / (2 * eps)
    h = robot.mass_matrix(q)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [a_q, a_v]])
    b = np.vstack([np.zeros((n, n)), np.linalg.inv(h)])
    return a, b


def _check_delay(delay: int) -> int:
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise InvalidInputError(f"delay must be a whole number of periods >= 0, got {delay!r}")
    return int(delay)


def sampled_loop_stability(robot: Robot, q: np.ndarray, kp: float | np.ndarray,
                           kd: float | np.ndarray, period: float,
                           velocity_estimate: str = "measured",
                           delay: int = 0) -> SampledLoopStability:
    """Eigenvalues of the PD loop sampled every ``period``, linearised at rest at q.

    Args:
        robot: The robot.
        q: Rest pose, motor angles [rad].
        kp: Proportional gain(s) [N m/rad].
        kd: Derivative gain(s) [N m s/rad].
        period: Controller period T [s].
        velocity_estimate: ``"measured"`` or ``"backward_difference"``.
        delay: Periods between sampling and applying a command (as ``simulate``'s
            ``control_delay``).
    """
    if velocity_estimate not in _ESTIMATES:
        raise InvalidInputError(
            f"unknown velocity_estimate {velocity_estimate!r}; valid: {list(_ESTIMATES)}")
    delay = _check_delay(delay)
    n = robot.n_motors
    q = as_vector(q, n, "q")
    period = as_positive_float(period, "period [s]")
    kp_m = np.diag(np.broadcast_to(np.asarray(kp, dtype=float), (n,)))
    kd_m = np.diag(np.broadcast_to(np.asarray(kd, dtype=float), (n,)))
    a, b = _linearise(robot, q)
    m = np.zeros((3 * n, 3 * n))
    m[: 2 * n, : 2 * n] = a
    m[: 2 * n, 2 * n:] = b
    e = expm(m * period)
    phi, gamma = e[: 2 * n, : 2 * n], e[: 2 * n, 2 * n:]
    # Plant with the controller's memory: z_{k+1} = A z_k + B u_k, command c_k = -F z_k.
    if velocity_estimate == "measured":
        a_z, b_z = phi, gamma
        f = np.hstack([kp_m, kd_m])
    else:
        # z_k = (dq_k, dv_k, dq_{k-1}); c_k = -Kp dq_k - Kd (dq_k - dq_{k-1}) / T
        a_z = np.zeros((3 * n, 3 * n))
        a_z[: 2 * n, : 2 * n] = phi
        a_z[2 * n:, :n] = np.eye(n)
        b_z = np.vstack([gamma, np.zeros((n, n))])
        f = np.hstack([kp_m + kd_m / period, np.zeros((n, n)), -kd_m / period])
    nz = a_z.shape[0]
    if delay == 0:
        closed = a_z - b_z @ f
    else:
        # w_k = (z_k, c_{k-1}, ..., c_{k-d}); the plant receives u_k = c_{k-d}.
        closed = np.zeros((nz + delay * n, nz + delay * n))
        closed[:nz, :nz] = a_z
        closed[:nz, nz + (delay - 1) * n:] = b_z
        closed[nz:nz + n, :nz] = -f
        for j in range(1, delay):
            closed[nz + j * n: nz + (j + 1) * n, nz + (j - 1) * n: nz + j * n] = np.eye(n)
    eig = np.linalg.eigvals(closed)
    h_eig = np.linalg.eigvalsh(robot.mass_matrix(q))
    return SampledLoopStability(eig, float(np.max(np.abs(eig))), h_eig)


def critical_gain(robot: Robot, q: np.ndarray, period: float, k: float = 100.0,
                  velocity_estimate: str = "measured", gain_max: float = 10.0,
                  rtol: float = 1e-6, delay: int = 0) -> float:
    """Smallest K (with Kp = K, Kd = k K) at which the stable sampled loop turns unstable.

    The gains are scanned upwards from ``gain_max * 1e-4``; the threshold is the first
    instability after the first stable gain (a pose that is unstable without feedback,
    e.g. under gravity, needs some gain before it is stable at all).

    Args:
        robot: The robot.
        q: Rest pose, motor angles [rad].
        period: Controller period T [s].
        k: Ratio Kd / Kp [s] (the tutorial's k = 100).
        velocity_estimate: ``"measured"`` or ``"backward_difference"``.
        gain_max: Upper end of the search [N m/rad].
        rtol: Relative tolerance of the bisection.
        delay: Periods between sampling and applying a command.

    Returns:
        The threshold K [N m/rad], or ``inf`` if the loop is stable up to ``gain_max``.

    Raises:
        InvalidInputError: If no gain in the search range makes the loop stable.
    """
    def radius(gain: float) -> float:
        return sampled_loop_stability(robot, q, gain, k * gain, period, velocity_estimate,
                                      delay).spectral_radius

    grid = np.geomspace(gain_max * 1e-4, gain_max, 60)
    stable_seen = None
    for gain in grid:
        unstable = radius(gain) > 1.0
        if stable_seen is None:
            if not unstable:
                stable_seen = gain
            continue
        if unstable:
            lo, hi = stable_seen, gain
            while hi - lo > rtol * hi:
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if radius(mid) > 1.0 else (mid, hi)
            return float(hi)
        stable_seen = gain
    if stable_seen is None:
        raise InvalidInputError(
            f"the sampled loop is unstable for every K in [{grid[0]:.3g}, {gain_max:.3g}] "
            f"N m/rad (k = {k:g} s, T = {period:g} s) at q = {np.asarray(q).tolist()} rad: "
            "no threshold to report")
    return float("inf")
