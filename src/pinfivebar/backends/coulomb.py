r"""Coulomb friction over one step by maximal dissipation (the Python backend's copy).

The speeds after a step with Coulomb friction on joints ``j`` (torques ``c_j`` [N m],
joint speeds ``s_j^T v``) are the minimiser of the strictly convex

.. math::

    F(v) = \tfrac12 (v - v_{free})^T H (v - v_{free}) + h \sum_j c_j |s_j^T v|,

see :mod:`pinfivebar.model.motors`. Its minimiser lies on one *face*: each joint slides
forward (``s_j^T v > 0``), backward or sticks (``s_j^T v = 0``). On a face the
objective is a quadratic on a subspace, minimised by one linear solve; the global
minimiser is the face candidate that lies on its own face with the lowest objective (a
candidate off its face is skipped; the true minimiser is the candidate of its face). The
``3^k`` faces are visited in a fixed order, the same as the compiled engine's, and the
first lowest objective wins. ``k``, the joints with Coulomb friction, is at most the
tree's joints (4 for a five-bar, 81 faces).
"""

from __future__ import annotations

import numpy as np

__all__ = ["coulomb_speeds"]

#: Relative size of a singular value of the stuck joints' rows counted as zero.
RANK_TOLERANCE = 1e-12


def coulomb_speeds(mass: np.ndarray, v_free: np.ndarray, rows: np.ndarray,
                   friction: np.ndarray, h: float) -> np.ndarray:
    """The motor speeds after a step with Coulomb friction.

    Args:
        mass: Mass matrix in motor coordinates H, shape (n, n) [kg m^2].
        v_free: Motor speeds one step ahead without Coulomb friction, shape (n,) [rad/s].
        rows: Speeds of the frictional joints per motor speed (rows of S), shape (k, n) [-].
        friction: Their Coulomb torques, shape (k,) [N m].
        h: Step [s].

    Returns:
        The speeds v+ minimising F, shape (n,) [rad/s].
    """
    k, n = rows.shape
    hc = h * friction
    rhs_free = mass @ v_free
    best, best_value = np.zeros(n), np.inf
    signs = np.zeros(k)
    for face in range(3 ** k):
        code = face
        for j in range(k):
            signs[j] = (0.0, 1.0, -1.0)[code % 3]
            code //= 3
        stuck = signs == 0.0
        g = (hc * signs) @ rows
        if stuck.any():
            a = rows[stuck]
            _, sv, vt = np.linalg.svd(a)
            rank = int(np.sum(sv > RANK_TOLERANCE * max(1.0, sv[0])))
            basis = vt[rank:].T
        else:
            basis = np.eye(n)
        if basis.shape[1] == 0:
            v = np.zeros(n)
        else:
            z = np.linalg.solve(basis.T @ mass @ basis, basis.T @ (rhs_free - g))
            v = basis @ z
        speeds = rows @ v
        if np.any(signs[~stuck] * speeds[~stuck] <= 0.0):
            continue
        dv = v - v_free
        value = 0.5 * dv @ mass @ dv + hc @ np.abs(speeds)
        if value < best_value:
            best, best_value = v, value
    return best
