r"""Encoders: what a digital controller reads of the motor angles and speeds.

An :class:`EncoderModel` turns the true motor angle ``q`` [rad] at a control tick into
the reading

.. math::

    q_m = \Delta \, \mathrm{round}\big((q + n) / \Delta\big), \qquad
    \Delta = 2 \pi / \mathrm{counts\_per\_revolution},
    \quad n \sim \mathcal{N}(0, \mathrm{noise\_std}^2)

(an incremental encoder on the joint, its count rounded to the nearest line, with
Gaussian jitter ahead of the count), and estimates the speed from the readings by the
backward difference ``(q_m[k] - q_m[k-1]) / T`` over the control period ``T``, 0 at the
first tick, optionally through a first-order low-pass filter of cutoff ``f_c``
(``v[k] = v[k-1] + alpha (d[k] - v[k-1])``, ``alpha = 1 - exp(-2 pi f_c T)``, from 0).
A run's noise comes from ``numpy.random.default_rng(seed)``: a seed repeats it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidInputError

__all__ = ["EncoderModel", "EncoderReader"]


@dataclass(frozen=True)
class EncoderModel:
    """Incremental encoders on the motor joints (one model for every motor).

    Attributes:
        counts_per_revolution: Counts per joint revolution [-] (lines x 4 for a
            quadrature encoder, times the gear ratio for one on the motor shaft).
        noise_std: Standard deviation of the angle jitter ahead of the count [rad].
        seed: Seed of the noise (None: a fresh one each run).
        velocity_cutoff: Cutoff frequency of the low-pass filter of the speed estimate
            [Hz]; None: the plain backward difference.
    """

    counts_per_revolution: int
    noise_std: float = 0.0
    seed: int | None = None
    velocity_cutoff: float | None = None

    def __post_init__(self) -> None:
        counts = self.counts_per_revolution
        if isinstance(counts, bool) or not isinstance(counts, (int, np.integer)) or counts < 1:
            raise InvalidInputError(
                f"EncoderModel counts_per_revolution must be an integer >= 1 [-], got {counts!r}")
        object.__setattr__(self, "counts_per_revolution", int(counts))
        try:
            noise = float(self.noise_std)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"EncoderModel noise_std must be a number [rad], got {self.noise_std!r}") from exc
        if not (math.isfinite(noise) and noise >= 0.0):
            raise InvalidInputError(
                f"EncoderModel noise_std must be finite and >= 0 [rad], got {self.noise_std!r}")
        object.__setattr__(self, "noise_std", noise)
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, (int, np.integer))
                                      or self.seed < 0):
            raise InvalidInputError(
                f"EncoderModel seed must be None or an integer >= 0, got {self.seed!r}")
        if self.velocity_cutoff is not None:
            try:
                cutoff = float(self.velocity_cutoff)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"EncoderModel velocity_cutoff must be None or a "
                                        f"number [Hz], got {self.velocity_cutoff!r}") from exc
            if not (math.isfinite(cutoff) and cutoff > 0.0):
                raise InvalidInputError(f"EncoderModel velocity_cutoff must be None or finite "
                                        f"and > 0 [Hz], got {self.velocity_cutoff!r}")
            object.__setattr__(self, "velocity_cutoff", cutoff)

    @property
    def resolution(self) -> float:
        """Angle of one count, ``2 pi / counts_per_revolution`` [rad]."""
        return 2.0 * math.pi / self.counts_per_revolution

    def command_noise(self, kp: np.ndarray, kd: np.ndarray, period: float) -> np.ndarray:
        """How much the readings' noise alone shakes a PD command at the control rate [N m].

        Three times the RMS of the command's tick-to-tick second difference when the
        readings err by white noise of the rounding's and the jitter's spread,
        ``s = sqrt(resolution^2 / 12 + noise_std^2)``, through ``tau = -kp e_k - kd (e_k -
        e_{k-1}) / T`` (no low-pass filter: an upper bound with one). The simulator's
        oscillation test (:mod:`pinfivebar.simulation.oscillation`) calls a run unstable
        only above it (and above the torque limit: a command chattering between the
        limits is not explained by noise), so that a stable loop chattering on a coarse
        encoder is not.

        Args:
            kp: Proportional gains [N m/rad], shape (n,).
            kd: Derivative gains [N m s/rad], shape (n,).
            period: Control period T [s].
        """
        s = math.sqrt(self.resolution ** 2 / 12.0 + self.noise_std ** 2)
        b = np.asarray(kd, dtype=float) / period
        a = np.asarray(kp, dtype=float) + b
        return 3.0 * s * np.sqrt(a ** 2 + (b + 2.0 * a) ** 2 + (2.0 * b + a) ** 2 + b ** 2)

    def reader(self, n: int, period: float) -> EncoderReader:
        """A fresh reader of ``n`` motors sampled every ``period`` [s] (one run's state)."""
        return EncoderReader(self, n, period)


class EncoderReader:
    """The state of the encoders during one run: the noise stream and the last readings.

    Args:
        model: The encoder model.
        n: Number of motors.
        period: Control period [s] (the backward difference's step).
    """

    def __init__(self, model: EncoderModel, n: int, period: float) -> None:
        self.model = model
        self._rng = np.random.default_rng(model.seed)
        self._period = float(period)
        self._previous: np.ndarray | None = None
        self._speed = np.zeros(n)
        self._alpha = (None if model.velocity_cutoff is None
                       else 1.0 - math.exp(-2.0 * math.pi * model.velocity_cutoff * period))

    def read(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The angle reading [rad] and speed estimate [rad/s] at a tick, true angles ``q``."""
        res = self.model.resolution
        jitter = (self._rng.normal(0.0, self.model.noise_std, q.shape)
                  if self.model.noise_std > 0.0 else 0.0)
        reading = res * np.round((q + jitter) / res)
        if self._previous is None:
            raw = np.zeros_like(reading)
        else:
            raw = (reading - self._previous) / self._period
        self._previous = reading
        if self._alpha is None:
            self._speed = raw
        else:
            self._speed = self._speed + self._alpha * (raw - self._speed)
        return reading, self._speed.copy()
