"""The Coulomb step (:mod:`pinfivebar.backends.coulomb` and the engine's twin) on its own.

References, none from pinfivebar's code:

- SciPy's bounded-variable least squares (``scipy.optimize.lsq_linear``, ``bvls``) on the
  dual of the step, ``min |E mu - d|^2`` over ``|mu_j| <= h c_j`` with ``H = L L^T``,
  ``E = L^-1 R^T``, ``d = L^T v_free``, whose residual gives the speeds
  ``L^T v = d - E mu`` (unique even where ``mu`` is not, ``k > n``);
- a brute force over the ``3^k`` faces written here (``k <= 6``);
- the optimality conditions of ``F(v) = 1/2 |v - v_free|_H^2 + h sum_j c_j |r_j v|``
  checked on the result: ``H (v - v_free) + R^T mu = 0``, ``|mu_j| <= h c_j`` and
  ``mu_j = h c_j sign(r_j v)`` where a joint slides.

Random problems are seeded (``np.random.default_rng(42)``): ``n = 2..3`` motors,
``k = 1..10`` joints, all stuck, all sliding, mixed, and with dependent rows.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from pinfivebar.backends.compiled import built
from pinfivebar.backends.coulomb import coulomb_speeds, coulomb_step

needs_engine = pytest.mark.skipif(not built(), reason="the compiled backend was not built")
H_STEP = 1e-3
KINDS = ("stuck", "sliding", "mixed", "dependent")


def problem(rng: np.random.Generator, n: int, k: int, kind: str):
    """(H, v_free, R, c): a random step of the given kind.

    stuck: friction far above what the free motion needs, the joints stop; sliding: far
    below it; mixed: in between; dependent: mixed with rows repeated and combined (and
    k > n rows always dependent).
    """
    a = rng.normal(size=(n, n))
    mass = a @ a.T + 0.2 * np.eye(n)
    rows = rng.normal(size=(k, n))
    if kind == "dependent" and k >= 2:  # rank m < n, and a row twice over
        m = max(1, min(k // 2, n - 1))
        rows[m:] = rng.normal(size=(k - m, m)) @ rows[:m]
        rows[-1] = -2.0 * rows[0]
    v_free = rng.normal(size=n)
    need = np.abs(rows @ v_free) * np.linalg.norm(mass) / H_STEP / (k * n)
    scale = {"stuck": 100.0, "sliding": 1e-3, "mixed": 1.0, "dependent": 1.0}[kind]
    friction = scale * need * rng.uniform(0.5, 1.5, size=k) + 1e-3
    return mass, v_free, rows, friction


def cases():
    """(n, k, kind, problem) for n = 2, 3, k = 1..10, every kind, three of each."""
    rng = np.random.default_rng(42)
    out = []
    for n in (2, 3):
        for k in range(1, 11):
            for kind in KINDS:
                for _ in range(3):
                    out.append((n, k, kind, problem(rng, n, k, kind)))
    return out


CASES = cases()


def scipy_speeds(mass, v_free, rows, friction, h):
    """The speeds from SciPy's BVLS on the dual (the module docstring's reference)."""
    lower = np.linalg.cholesky(mass)
    e = np.linalg.solve(lower, rows.T)
    d = lower.T @ v_free
    hc = h * friction
    mu = lsq_linear(e, d, bounds=(-hc, hc), method="bvls", tol=1e-15, lsmr_tol=None).x
    return np.linalg.solve(lower.T, d - e @ mu)


def objective(v, mass, v_free, rows, hc):
    """F(v) [J]."""
    dv = v - v_free
    return 0.5 * dv @ mass @ dv + hc @ np.abs(rows @ v)


def brute_force(mass, v_free, rows, friction, h):
    """The lowest objective among the 3^k faces' candidates that lie on their faces."""
    k, n = rows.shape
    hc = h * friction
    best, best_value = None, np.inf
    for signs in itertools.product((0.0, 1.0, -1.0), repeat=k):
        s = np.array(signs)
        stuck = s == 0.0
        basis = np.eye(n)
        if stuck.any():
            _, sv, vt = np.linalg.svd(rows[stuck])
            basis = vt[int(np.sum(sv > 1e-12 * max(1.0, sv[0]))):].T
        v = np.zeros(n)
        if basis.shape[1]:
            v = basis @ np.linalg.solve(basis.T @ mass @ basis,
                                        basis.T @ (mass @ v_free - (hc * s) @ rows))
        if np.all(s[~stuck] * (rows @ v)[~stuck] > 0.0):
            value = objective(v, mass, v_free, rows, hc)
            if value < best_value:
                best, best_value = v, value
    return best


def check_optimality(mass, v_free, rows, friction, h, v, mu):
    """The optimality conditions of F at v with the friction impulses mu."""
    hc = h * friction
    size = np.linalg.norm(mass) * np.linalg.norm(v_free) + np.abs(rows).sum(axis=1) @ hc
    np.testing.assert_allclose(mass @ (v - v_free) + rows.T @ mu, 0.0, rtol=0,
                               atol=1e-12 * size)
    assert np.all(np.abs(mu) <= hc * (1.0 + 1e-12))
    speeds = rows @ v
    sliding = np.abs(speeds) > 1e-9 * np.linalg.norm(v_free) * np.abs(rows).sum(axis=1)
    np.testing.assert_allclose(mu[sliding], hc[sliding] * np.sign(speeds[sliding]),
                               rtol=1e-12, atol=0)


@pytest.mark.parametrize(("n", "k", "kind", "args"), CASES,
                         ids=[f"n{n}-k{k}-{kind}" for n, k, kind, _ in CASES])
def test_step_is_the_minimiser(n, k, kind, args):
    """The speeds are SciPy's to 1e-9 relative and satisfy the optimality conditions."""
    mass, v_free, rows, friction = args
    step = coulomb_step(mass, v_free, rows, friction, H_STEP)
    reference = scipy_speeds(mass, v_free, rows, friction, H_STEP)
    scale = np.linalg.norm(v_free)
    np.testing.assert_allclose(step.speeds, reference, rtol=0, atol=1e-9 * scale)
    check_optimality(mass, v_free, rows, friction, H_STEP, step.speeds, step.multipliers)
    np.testing.assert_array_equal(step.stuck, np.abs(step.multipliers) < H_STEP * friction)
    if k <= 6:
        np.testing.assert_allclose(step.speeds, brute_force(mass, v_free, rows, friction,
                                                            H_STEP), rtol=0, atol=1e-9 * scale)
    np.testing.assert_array_equal(coulomb_speeds(mass, v_free, rows, friction, H_STEP),
                                  step.speeds)


def test_kinds_cover_stuck_sliding_and_mixed():
    """The generated problems are of the kinds they are named after."""
    found: dict[str, set[str]] = {kind: set() for kind in KINDS}
    for _, _, kind, (mass, v_free, rows, friction) in CASES:
        stuck = coulomb_step(mass, v_free, rows, friction, H_STEP).stuck
        found[kind].add("all stuck" if stuck.all() else "none stuck" if not stuck.any()
                        else "mixed")
    assert found["stuck"] >= {"all stuck"}
    assert found["sliding"] == {"none stuck"}
    assert found["mixed"] >= {"mixed"}
    assert found["dependent"] >= {"mixed"}


def test_at_rest_the_speeds_are_exactly_zero():
    """More joints stuck than motors, nothing moving: v+ = 0 exactly (no creep)."""
    rng = np.random.default_rng(42)
    for n, k in ((2, 4), (3, 10), (2, 10)):
        mass, _, rows, friction = problem(rng, n, k, "mixed")
        for v_free in (np.zeros(n), 1e-9 * rng.normal(size=n)):
            step = coulomb_step(mass, v_free, rows, friction + 1.0, H_STEP)
            assert step.stuck.sum() == n
            np.testing.assert_array_equal(step.speeds, np.zeros(n))


def test_ten_joints_take_few_solves():
    """Ten joints: a few dozen least-squares solves at most, against 3^10 = 59 049."""
    solves = [coulomb_step(*args, H_STEP).solves for n, k, _, args in CASES if k == 10]
    assert max(solves) <= 4 * 10
    free_motion = [coulomb_step(*args, H_STEP).solves for n, k, kind, args in CASES
                   if k == 10 and kind == "sliding"]
    assert max(free_motion) == 0  # the face the free motion predicts: no solve at all


@needs_engine
@pytest.mark.parametrize(("n", "k", "kind", "args"), CASES,
                         ids=[f"n{n}-k{k}-{kind}" for n, k, kind, _ in CASES])
def test_engine_step_is_pythons(n, k, kind, args):
    """The engine's coulomb_step: the same speeds to round-off, the same active set and solves."""
    from pinfivebar import _engine

    mass, v_free, rows, friction = args
    step = coulomb_step(mass, v_free, rows, friction, H_STEP)
    speeds, multipliers, stuck, solves = _engine.coulomb_step(mass, v_free, rows, friction,
                                                              H_STEP)
    scale = np.linalg.norm(v_free)
    np.testing.assert_allclose(speeds, step.speeds, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(multipliers, step.multipliers, rtol=0,
                               atol=1e-10 * H_STEP * friction.max())
    np.testing.assert_array_equal(stuck, step.stuck)
    assert solves == step.solves


@needs_engine
def test_engine_step_refuses_bad_arguments():
    """Shapes, signs and a mass matrix that is not positive definite, with their messages."""
    from pinfivebar import _engine

    mass, v_free, rows, friction = np.eye(2), np.zeros(2), np.ones((3, 2)), np.ones(3)
    with pytest.raises(ValueError, match=r"mass \(n, n\), v_free \(n,\), rows \(k, n\) and "
                                         r"friction \(k,\) must agree"):
        _engine.coulomb_step(mass, v_free, rows, np.ones(2), H_STEP)
    with pytest.raises(ValueError, match="friction >= 0 and h > 0"):
        _engine.coulomb_step(mass, v_free, rows, -friction, H_STEP)
    with pytest.raises(ValueError, match="mass must be positive definite"):
        _engine.coulomb_step(-mass, v_free, rows, friction, H_STEP)
