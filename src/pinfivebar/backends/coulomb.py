r"""Coulomb friction over one step by maximal dissipation (the Python backend's copy).

The speeds after a step with Coulomb friction on joints ``j`` (torques ``c_j`` [N m],
joint speeds ``r_j v``, ``r_j`` the joint's row of the map from motor to tree speeds) are
the minimiser of the strictly convex

.. math::

    F(v) = \tfrac12 (v - v_{free})^T H (v - v_{free}) + h \sum_j c_j |r_j v|,

see :mod:`pinfivebar.model.motors`. There are ``k`` such joints and ``n`` motors; ``k``
may exceed ``n`` (a loop's passive joints), and then the rows are dependent.

**The dual.** With ``|x| = max_{|m| <= 1} m x``, ``F`` is a saddle function of ``v`` and
the friction impulses ``mu`` [N m s], ``|mu_j| <= h c_j``; eliminating ``v = v_free -
H^{-1} R^T mu`` leaves, with ``H = L L^T``, ``E = L^{-1} R^T`` (n x k) and ``d = L^T
v_free``, a bounded-variable least squares (BVLS)

.. math::

    \min_{|\mu_j| \le h c_j} \tfrac12 \| E \mu - d \|^2, \qquad
    L^T v = d - E \mu, \qquad E^T (d - E \mu) = R v.

Its optimality conditions are those of ``F``: a multiplier at ``+h c_j`` needs the joint
sliding forward (``r_j v >= 0``), at ``-h c_j`` backward, and one strictly inside its box
the joint stuck (``r_j v = 0``). It is solved by the active-set method of Lawson and
Hanson's NNLS, for two bounds as in Stark and Parker's BVLS:

1. start at the *face the free motion predicts*: every joint sliding with the sign of
   ``r_j v_free`` (``mu_j = +-h c_j``), which is optimal as it is when no joint stops;
2. free the bound multiplier whose joint speed most violates its sign (largest violation
   over ``|E_j|``, the first of those within :data:`TIE_TOLERANCE` of it), beyond
   :data:`KKT_TOLERANCE` of the speeds' round-off; solve the least squares over the free
   multipliers (modified Gram-Schmidt QR); if a free value leaves its box, step towards
   it up to the first bound, put the multipliers there back on their bounds and solve
   again. A freed column dependent on the free ones (QR pivot below
   :data:`RANK_TOLERANCE`), a free set already ``n`` wide, or a solve that would push
   the freed multiplier further out (round-off), puts it back, blocked until the
   multipliers next change;
3. stop when no bound multiplier violates its sign: the conditions hold to round-off.

The free columns stay independent (a violating column is never in the span of the free
ones, whose residual it would otherwise be orthogonal to), so at most ``n`` multipliers are
free and each solve is an ``n x (<= n)`` QR: dependent rows, e.g. all ``k > n`` joints stuck
at rest (the common case), cost nothing special. Then the speeds are the candidate of the
face found, as before: the stuck joints' rows (the free multipliers) span a null space of
rank from their SVD (:data:`RANK_TOLERANCE`), and ``v`` minimises the face's quadratic
there (exactly ``0`` when the stuck rows have rank ``n``: a robot at rest stays at rest).

**Cost.** Each outer iteration lowers the dual objective strictly, so no active set
repeats and the method is finite, like the simplex method: the worst case is bounded by
the number of active sets with independent free columns, ``sum_{i <= n} C(k, i)
2^(k - i)`` (for ``n = 3, k = 10``: 33 024, against ``3^10 = 59 049`` face solves before),
but in practice it takes about one outer iteration per joint that changes state: no
least-squares solve at all when no joint stops (then only the face's solve), a few at
rest, at most 15 in the tests' random problems with ``k = 10`` (5.4 on average).
:data:`MAX_ITERATIONS_BASE` ``+`` :data:`MAX_ITERATIONS_PER_JOINT` ``k`` outer iterations
bound a pathological round-off cycle (never reached in the tests); the result is then the
last face's candidate. The small Cholesky factorisation and Gram-Schmidt QR are written
out, the same loops as the engine's.

``_engine.cpp``'s ``coulomb_step`` is the same algorithm, in the same order, with the same
tolerances: the two backends agree to round-off.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["CoulombStep", "coulomb_speeds", "coulomb_step"]

#: Relative size of a singular value of the stuck joints' rows (and of a QR pivot of the
#: free multipliers' columns) counted as zero.
RANK_TOLERANCE = 1e-12
#: A joint speed ``r_j v`` [rad/s] of the wrong sign for its bound multiplier counts as a
#: violation beyond ``KKT_TOLERANCE |E_j| (|d| + sum_i |E_i| h c_i)``, a bound of the
#: speed's round-off of this relative size.
KKT_TOLERANCE = 1e-12
#: Scores of candidates to free within this relative distance of the largest are a tie,
#: broken by the lowest index (parallel rows tie up to round-off: the backends agree).
TIE_TOLERANCE = 1e-9
#: Outer iterations of the active set method, per joint with Coulomb friction, plus
#: :data:`MAX_ITERATIONS_BASE`.
MAX_ITERATIONS_PER_JOINT = 10
#: See :data:`MAX_ITERATIONS_PER_JOINT`.
MAX_ITERATIONS_BASE = 20


class CoulombStep(NamedTuple):
    """The speeds after a step with Coulomb friction and how they were found.

    Attributes:
        speeds: Motor speeds v+ minimising F, shape (n,) [rad/s].
        multipliers: Friction impulses mu with ``H (v+ - v_free) + R^T mu = 0`` and
            ``|mu_j| <= h c_j``, shape (k,) [N m s].
        stuck: True where a joint sticks (its multiplier inside its box), shape (k,).
        solves: Least-squares solves made (QR factorisations) [-].
    """

    speeds: np.ndarray
    multipliers: np.ndarray
    stuck: np.ndarray
    solves: int


def coulomb_speeds(mass: np.ndarray, v_free: np.ndarray, rows: np.ndarray,
                   friction: np.ndarray, h: float) -> np.ndarray:
    """The motor speeds after a step with Coulomb friction (:func:`coulomb_step`'s).

    Args:
        mass: Mass matrix in motor coordinates H, shape (n, n) [kg m^2].
        v_free: Motor speeds one step ahead without Coulomb friction, shape (n,) [rad/s].
        rows: Speeds of the frictional joints per motor speed (rows of S), shape (k, n) [-].
        friction: Their Coulomb torques, shape (k,) [N m].
        h: Step [s].

    Returns:
        The speeds v+ minimising F, shape (n,) [rad/s].
    """
    return coulomb_step(mass, v_free, rows, friction, h).speeds


def coulomb_step(mass: np.ndarray, v_free: np.ndarray, rows: np.ndarray,
                 friction: np.ndarray, h: float) -> CoulombStep:
    """Minimise F by the dual's bounded-variable least squares (module docstring).

    Args:
        mass: Mass matrix in motor coordinates H (symmetric positive definite), shape
            (n, n) [kg m^2].
        v_free: Motor speeds one step ahead without Coulomb friction, shape (n,) [rad/s].
        rows: Speeds of the frictional joints per motor speed (rows of S), shape (k, n) [-].
        friction: Their Coulomb torques (>= 0), shape (k,) [N m].
        h: Step [s].

    Returns:
        The speeds, the friction impulses, the stuck joints and the number of solves.
    """
    mass, v_free, rows = (np.asarray(x, dtype=float) for x in (mass, v_free, rows))
    k, n = rows.shape
    hc = h * np.asarray(friction, dtype=float)
    lower = _cholesky(mass)
    e = _forward_solve(lower, rows.T)
    d = lower.T @ v_free
    norms = np.sqrt(np.sum(e * e, axis=0))
    tol = KKT_TOLERANCE * (np.linalg.norm(d) + norms @ hc) * norms
    # state: +1 at the upper bound (sliding forward), -1 at the lower, 0 free (stuck).
    state = np.where(rows @ v_free >= 0.0, 1.0, -1.0)
    mu = state * hc
    blocked = np.zeros(k, dtype=bool)
    solves = 0
    for _ in range(MAX_ITERATIONS_BASE + MAX_ITERATIONS_PER_JOINT * k):
        w = e.T @ (d - e @ mu)
        violation = -state * w
        candidates = (state != 0.0) & ~blocked & (violation > tol) & (hc > 0.0)
        if not candidates.any() or np.count_nonzero(state == 0.0) >= n:
            break
        score = np.where(candidates, violation / np.where(norms > 0.0, norms, 1.0), -np.inf)
        t = int(np.argmax(score >= (1.0 - TIE_TOLERANCE) * score.max()))
        side = state[t]
        state[t] = 0.0
        first = True
        while True:
            free = np.flatnonzero(state == 0.0)
            bound = np.flatnonzero(state != 0.0)
            solves += 1
            z = _least_squares(e[:, free], d - e[:, bound] @ mu[bound])
            if z is None:  # dependent on the free columns (only t can be)
                if first:
                    state[t], blocked[t] = side, True
                break
            zt = z[int(np.searchsorted(free, t))] if first else 0.0
            if first and side * (zt - mu[t]) >= 0.0:
                state[t], blocked[t] = side, True  # pushed further out: round-off
                break
            first = False
            lo, hi = -hc[free], hc[free]
            outside = (z <= lo) | (z >= hi)
            if not outside.any():
                mu[free] = z
                blocked[:] = False
                break
            mf = mu[free]
            limit = np.where(z >= hi, hi, lo)
            with np.errstate(divide="ignore", invalid="ignore"):
                alphas = np.where(outside, (limit - mf) / (z - mf), np.inf)
            alpha = float(alphas.min())
            mf = mf + alpha * (z - mf)
            hit_hi = (outside & (alphas == alpha) & (z >= hi)) | (mf >= hi)
            hit_lo = (outside & (alphas == alpha) & (z <= lo) & ~hit_hi) | ((mf <= lo) & ~hit_hi)
            mf = np.where(hit_hi, hi, np.where(hit_lo, lo, mf))
            mu[free] = mf
            state[free[hit_hi]] = 1.0
            state[free[hit_lo]] = -1.0
            blocked[:] = False
    stuck = state == 0.0
    return CoulombStep(_face_speeds(mass, v_free, rows, hc, state), mu, stuck, solves)


def _face_speeds(mass: np.ndarray, v_free: np.ndarray, rows: np.ndarray, hc: np.ndarray,
                 state: np.ndarray) -> np.ndarray:
    """The minimiser [rad/s] of F's quadratic on the face ``state`` (0: stuck, +-1: slides).

    ``v = B (B^T H B)^{-1} B^T (H v_free - sum_j h c_j s_j r_j^T)`` with ``B`` a basis of
    the stuck rows' null space (their SVD); ``0`` if they have rank ``n``.
    """
    n = rows.shape[1]
    stuck = state == 0.0
    g = (hc * state) @ rows
    if stuck.any():
        _, sv, vt = np.linalg.svd(rows[stuck])
        rank = int(np.sum(sv > RANK_TOLERANCE * max(1.0, sv[0])))
        basis = vt[rank:].T
    else:
        basis = np.eye(n)
    if basis.shape[1] == 0:
        return np.zeros(n)
    z = np.linalg.solve(basis.T @ mass @ basis, basis.T @ (mass @ v_free - g))
    return basis @ z


def _cholesky(a: np.ndarray) -> np.ndarray:
    """The lower Cholesky factor of a symmetric positive definite matrix, written out.

    The engine's ``cholesky_lower``, the same loops (small ``n``).
    """
    n = a.shape[0]
    lower = np.zeros((n, n))
    for j in range(n):
        lower[j, j] = np.sqrt(a[j, j] - lower[j, :j] @ lower[j, :j])
        for i in range(j + 1, n):
            lower[i, j] = (a[i, j] - lower[i, :j] @ lower[j, :j]) / lower[j, j]
    return lower


def _forward_solve(lower: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``L^-1 b`` by forward substitution (the engine's ``forward_solve``)."""
    x = np.array(b, dtype=float)
    for i in range(lower.shape[0]):
        x[i] = (x[i] - lower[i, :i] @ x[:i]) / lower[i, i]
    return x


def _least_squares(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """``z`` minimising ``|a z - b|`` by modified Gram-Schmidt (the engine's ``least_squares``).

    Returns None if a pivot ``|R_jj|`` is at most :data:`RANK_TOLERANCE` times the largest
    column norm of ``a`` (dependent columns).
    """
    m = a.shape[1]
    q = np.array(a, dtype=float)
    r = np.zeros((m, m))
    largest = float(np.sqrt(np.sum(a * a, axis=0)).max()) if m else 0.0
    for j in range(m):
        for i in range(j):
            r[i, j] = q[:, i] @ q[:, j]
            q[:, j] -= r[i, j] * q[:, i]
        r[j, j] = np.linalg.norm(q[:, j])
        if not r[j, j] > RANK_TOLERANCE * largest:
            return None
        q[:, j] /= r[j, j]
    z = q.T @ b
    for i in range(m - 1, -1, -1):
        z[i] = (z[i] - r[i, i + 1:] @ z[i + 1:]) / r[i, i]
    return z
