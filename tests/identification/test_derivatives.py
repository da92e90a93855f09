"""Speeds and accelerations from sampled angles, against the analytic derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinfivebar.identification import DerivativeFilter


def test_sinusoid_derivatives():
    f, dt = 0.75, 1e-3  # [Hz], [s]
    w = 2.0 * math.pi * f
    t = np.arange(0.0, 8.0, dt)
    q = np.stack([np.sin(w * t), 0.3 * np.cos(2 * w * t)], axis=1)
    tau = np.ones_like(q) * [1.5, -2.0]
    est = DerivativeFilter(cutoff=10 * f).apply(t, q, tau)
    exact_v = np.stack([w * np.cos(w * est.t), -0.6 * w * np.sin(2 * w * est.t)], axis=1)
    exact_a = np.stack([-w**2 * np.sin(w * est.t), -1.2 * w**2 * np.cos(2 * w * est.t)], axis=1)
    # Central differences err by about (l w dt)^2 / 6 on harmonic l (1.5e-5 here); the
    # filter's passband error is far below that; the ends keep a small transient.
    assert np.abs(est.v - exact_v).max() < 1e-4 * w
    assert np.abs(est.a - exact_a).max() < 1e-3 * w**2
    middle = slice(len(est.t) // 4, -len(est.t) // 4)
    assert np.abs(est.v - exact_v)[middle].max() < 2e-5 * w
    np.testing.assert_allclose(est.tau, np.broadcast_to([1.5, -2.0], est.tau.shape), atol=1e-12)
    step = round(1.0 / (2.0 * 10 * f * dt))  # default decimation: one sample per 1/(2 f_c)
    assert np.diff(est.t) == pytest.approx(np.full(len(est.t) - 1, step * dt))
    assert est.t[0] >= 3.0 / (10 * f) - dt and est.t[-1] <= t[-1] - 3.0 / (10 * f) + dt


def test_extra_columns_are_filtered_like_the_torques():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 4.0, 1e-3)
    q = np.stack([np.sin(t), np.cos(t)], axis=1)
    tau = np.sign(np.sin(3 * t))[:, None] * [1.0, 2.0] + rng.normal(0, 0.1, q.shape)
    est = DerivativeFilter(cutoff=5.0, decimation=7).apply(t, q, tau,
                                                            lambda v: tau[:, :, None])
    np.testing.assert_allclose(est.columns[:, :, 0], est.tau, atol=1e-12)
    assert est.columns.shape == (len(est.t), 2, 1)
