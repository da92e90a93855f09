"""The result of a simulation: its arrays, status and summary (``SimulationResult``)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._io import atomic_write
from ..exceptions import RobotFileError

__all__ = ["SimulationResult", "TrackingError"]


class TrackingError(NamedTuple):
    """Endpoint tracking error of a run.

    Attributes:
        rms: Root mean square of |x - x_desired| over the run [m].
        max: Maximum of |x - x_desired| [m].
    """

    rms: float
    max: float


@dataclass(frozen=True)
class SimulationResult:
    """Arrays of a simulated run, sampled every ``dt`` (N samples).

    Attributes:
        t: Times [s], shape (N,).
        q: Motor angles [rad], shape (N, n).
        v: Motor speeds [rad/s], shape (N, n).
        tau: Applied (held, saturated) motor torques [N m], shape (N, n); ``tau[i]`` acts
            on [t_i, t_{i+1}).
        tau_commanded: Controller torques in effect before saturation [N m] (delayed by
            ``control_delay`` periods when there is one).
        saturated: True where the effort limit clipped the torque, shape (N, n).
        x: Endpoint [m], shape (N, 2) (NaN for a serial robot).
        q_desired: Reference motor angles [rad], shape (N, n).
        v_desired: Reference motor speeds [rad/s], shape (N, n).
        x_desired: Reference endpoint [m], shape (N, 2).
        q_full: Tree configurations [rad], shape (N, nq).
        closure_residual: Distance between the closure frames [m], shape (N,).
        status: ``"ok"`` or ``"diverged"``.
        diverged_at: Time the run diverged [s] (NaN if it did not).
        reason: Why it diverged ("" if it did not).
        controller: Name of the controller.
        dt: Integration step [s].
        control_period: Controller period [s].
        robot_source: File the robot was loaded from ("" if none).
        robot_record: The robot itself as JSON: the text of its URDF (or MJCF) and
            sidecar, its gravity and modes (:class:`pinfivebar.io.record.RobotRecord`;
            "" if it has no readable file, and in results saved before it existed).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_commanded: np.ndarray
    saturated: np.ndarray
    x: np.ndarray
    q_desired: np.ndarray
    v_desired: np.ndarray
    x_desired: np.ndarray
    q_full: np.ndarray
    closure_residual: np.ndarray
    status: str
    diverged_at: float
    reason: str
    controller: str
    dt: float
    control_period: float
    robot_source: str
    robot_record: str = ""

    @property
    def ok(self) -> bool:
        """True if the run did not diverge."""
        return self.status == "ok"

    def tracking_error(self) -> TrackingError:
        """RMS and maximum endpoint tracking error [m] (joint error for serial robots)."""
        if np.all(np.isnan(self.x_desired)):
            err = np.linalg.norm(self.q - self.q_desired, axis=1)
        else:
            err = np.linalg.norm(self.x - self.x_desired, axis=1)
        return TrackingError(float(np.sqrt(np.mean(err**2))), float(np.max(err)))

    def summary(self) -> dict:
        """Plain-number summary: status, errors [m], closure residual [m], saturation."""
        err = self.tracking_error()
        return {
            "controller": self.controller,
            "status": self.status,
            "diverged_at_s": None if math.isnan(self.diverged_at) else self.diverged_at,
            "reason": self.reason,
            "rms_endpoint_error_m": err.rms,
            "max_endpoint_error_m": err.max,
            "max_closure_residual_m": float(np.max(self.closure_residual)),
            "saturated_fraction": float(np.mean(np.any(self.saturated, axis=1))),
            "duration_s": float(self.t[-1] - self.t[0]),
            "dt_s": self.dt,
            "control_period_s": self.control_period,
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Save to a compressed ``.npz`` file, written atomically.

        Args:
            path: Destination, used as given (no ``.npz`` is appended).
        """
        arrays = {f.name: getattr(self, f.name) for f in fields(self)}

        def _write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)

        return atomic_write(path, _write)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Load a result saved by :meth:`save`.

        Raises:
            RobotFileError: If the file is missing or not a saved result.
        """
        path = Path(path)
        if not path.is_file():
            raise RobotFileError(f"result file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as npz:
                values = {}
                for f in fields(cls):
                    value = npz[f.name]
                    if f.type in ("str",):
                        value = str(value)
                    elif f.type in ("float",):
                        value = float(value)
                    values[f.name] = value
        except (KeyError, ValueError, OSError) as exc:
            raise RobotFileError(
                f"{path} is not a saved pinfivebar SimulationResult: {exc}") from exc
        return cls(**values)
