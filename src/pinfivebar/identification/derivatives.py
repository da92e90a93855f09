r"""Speeds and accelerations from sampled motor angles: filter, differentiate, decimate.

Identification needs the motor accelerations, which an encoder does not measure. They
are estimated from the sampled angles as in the classical inverse-dynamics
identification practice (Gautier and Khalil):

1. **Low-pass, zero phase**: a Butterworth filter of order ``order`` and cut-off
   ``cutoff`` [Hz] run forwards and backwards (:func:`scipy.signal.filtfilt`), so that
   the filtered angles have no lag. The cut-off should lie well above the excitation's
   bandwidth (its highest harmonic) and well below the sampling rate: the default,
   ten times the highest harmonic, leaves the excitation's amplitude untouched to
   ``(f / f_c)^(2 order)`` ~ 1e-8.
2. **Central differences** of the filtered angles (:func:`numpy.gradient`, second order
   inside and at the ends) give the speeds, and of those the accelerations.
3. **The same filter on the torques**, so that torques and accelerations have the same
   (zero) phase and the same attenuation; and on any regressor column that is not
   smooth (the Coulomb ``sign(v)``, evaluated at the full rate on the estimated speeds):
   *parallel filtering*, so that ``F(tau) = F(W) theta`` holds for those columns
   although a step in them is smeared by the filter.
4. **Trim** ``trim`` [s] at both ends, where the filter's start and end transients live
   (the signals are extended by odd reflection over that length before filtering).
5. **Decimate** by ``decimation``: keep every k-th sample, so that the residuals of the
   least-squares problem are close to independent (filtered noise is correlated over
   about ``1 / (2 f_c)``): the standard deviations that the estimate reports assume it.
   The default keeps one sample every ``1 / (2 f_c)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._validation import as_positive_float
from ..exceptions import InvalidInputError

__all__ = ["DerivativeEstimate", "DerivativeFilter"]


class DerivativeEstimate(NamedTuple):
    """Filtered, differentiated and decimated signals (M samples, n motors).

    Attributes:
        t: Times [s], shape (M,).
        q: Filtered motor angles [rad], shape (M, n).
        v: Their speeds [rad/s], shape (M, n).
        a: Their accelerations [rad/s^2], shape (M, n).
        tau: Filtered torques [N m], shape (M, n).
        columns: The extra columns asked for (in their own units, e.g. [rad/s] or [-]),
            filtered like the torques, shape (M, n, k), or None.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    columns: np.ndarray | None = None


@dataclass(frozen=True)
class DerivativeFilter:
    """How speeds and accelerations are estimated from angles (see the module).

    Attributes:
        cutoff: Cut-off frequency of the low-pass filter [Hz] (default 10 Hz, ten times
            the highest harmonic of a 1 Hz excitation).
        order: Order of the Butterworth filter (the forward-backward run doubles it).
        trim: Time dropped at each end [s]; default ``3 / cutoff``.
        decimation: Keep one sample in ``decimation``; default
            ``max(1, round(1 / (2 cutoff dt)))``.
    """

    cutoff: float = 10.0
    order: int = 4
    trim: float | None = None
    decimation: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "cutoff", as_positive_float(self.cutoff, "cutoff [Hz]"))
        if not isinstance(self.order, int | np.integer) or not 1 <= self.order <= 10:
            raise InvalidInputError(f"order must be an integer in 1..10, got {self.order!r}")
        if self.trim is not None:
            trim = float(self.trim)
            if not trim >= 0.0 or not np.isfinite(trim):
                raise InvalidInputError(f"trim [s] must be finite and >= 0, got {self.trim!r}")
            object.__setattr__(self, "trim", trim)
        if self.decimation is not None and (
                not isinstance(self.decimation, int | np.integer) or self.decimation < 1):
            raise InvalidInputError(
                f"decimation must be a positive integer, got {self.decimation!r}")

    def apply(self, t: np.ndarray, q: np.ndarray, tau: np.ndarray,
              columns: Callable[[np.ndarray], np.ndarray] | None = None) -> DerivativeEstimate:
        """Filter, differentiate, trim and decimate sampled angles and torques.

        Args:
            t: Uniformly spaced times [s], shape (N,).
            q: Measured motor angles [rad], shape (N, n).
            tau: Measured motor torques [N m], shape (N, n).
            columns: Optional regressor columns as a function of the estimated speeds
                [rad/s] (N, n) -> (N, n, k), evaluated at the full rate and filtered like
                the torques (parallel filtering).

        Returns:
            The :class:`DerivativeEstimate`.

        Raises:
            InvalidInputError: On non-uniform times, mismatched shapes, a cut-off at or
                above the Nyquist frequency, or too few samples left after trimming.
        """
        import scipy.signal  # slow to import (about 2 s): only where it is used

        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if t.ndim != 1 or q.ndim != 2 or q.shape[0] != len(t) or tau.shape != q.shape:
            raise InvalidInputError(
                f"t must have shape (N,), q and tau shape (N, n); got t {t.shape}, q "
                f"{q.shape}, tau {tau.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.isfinite(tau))):
            raise InvalidInputError("t, q and tau must be finite")
        if len(t) < 3:
            raise InvalidInputError(f"need at least 3 samples to differentiate, got {len(t)}")
        steps = np.diff(t)
        dt = float(np.mean(steps))
        if not dt > 0.0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
            raise InvalidInputError(
                f"times must be increasing and uniformly spaced; steps range from "
                f"{steps.min():.6g} to {steps.max():.6g} s")
        nyquist = 0.5 / dt
        if self.cutoff >= nyquist:
            raise InvalidInputError(
                f"cutoff {self.cutoff:g} Hz must be below the Nyquist frequency "
                f"{nyquist:g} Hz of samples {dt:g} s apart")
        b, a = scipy.signal.butter(self.order, self.cutoff / nyquist)
        trim = 3.0 / self.cutoff if self.trim is None else self.trim
        skip = int(np.ceil(trim / dt - 1e-9))
        step = (max(1, round(1.0 / (2.0 * self.cutoff * dt))) if self.decimation is None
                else int(self.decimation))
        if len(t) - 2 * skip < 1 or len(t) <= 3 * max(len(a), len(b)):
            raise InvalidInputError(
                f"{len(t)} samples ({t[-1] - t[0]:.6g} s) are too few to filter and trim "
                f"{trim:.6g} s at each end")
        # Odd extension over the trimmed length: the transients start from a continuous
        # value and slope and have decayed by the first kept sample.
        pad = min(len(t) - 1, max(skip, 3 * max(len(a), len(b))))

        def lowpass(x: np.ndarray) -> np.ndarray:
            return scipy.signal.filtfilt(b, a, x, axis=0, padtype="odd", padlen=pad)

        q_f = lowpass(q)
        tau_f = lowpass(tau)
        v = np.gradient(q_f, dt, axis=0, edge_order=2)
        acc = np.gradient(v, dt, axis=0, edge_order=2)
        keep = slice(skip, len(t) - skip, step)
        extra = None if columns is None else lowpass(columns(v))[keep]
        return DerivativeEstimate(t[keep], q_f[keep], v[keep], acc[keep], tau_f[keep], extra)
