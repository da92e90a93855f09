"""Matplotlib figures of simulation results and gain sweeps.

Every function takes a matplotlib ``Axes``, draws on it and returns it; none calls
``plt.show()``. Angles are shown in degrees (the edge of the package), lengths in metres.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..simulation.loop import SimulationResult
    from ..simulation.sweep import SweepResult

__all__ = ["plot_endpoint_path", "plot_endpoint_xy", "plot_gain_sweep", "plot_joint_angles"]

_SIDES = ("left", "right")


def plot_joint_angles(ax: Axes, results: Mapping[str, SimulationResult]) -> Axes:
    """Motor angles [deg] against time: the desired ones and each result's.

    Args:
        ax: Axes to draw on.
        results: Label -> result; the first result's reference is drawn as "desired".
    """
    first = next(iter(results.values()))
    q_d_deg = np.degrees(first.q_desired)
    for j, side in enumerate(_SIDES[: q_d_deg.shape[1]]):
        ax.plot(first.t, q_d_deg[:, j], "k--", lw=1.5, label=f"desired q_{side[0].upper()}")
    styles = ("-", "-.", ":", (0, (5, 1)))
    for (label, res), style in zip(results.items(), styles, strict=False):
        q_deg = np.degrees(res.q)
        for j, side in enumerate(_SIDES[: q_deg.shape[1]]):
            ax.plot(res.t, q_deg[:, j], linestyle=style, lw=1.2,
                    label=f"{label} q_{side[0].upper()}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("motor angle [deg]")
    ax.set_title("Joint angles")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", ncol=2)
    return ax


def plot_endpoint_xy(ax: Axes, results: Mapping[str, SimulationResult]) -> Axes:
    """Endpoint x and y [m] against time: desired and each result's."""
    first = next(iter(results.values()))
    ax.plot(first.t, first.x_desired[:, 0], "k--", lw=1.5, label="desired x")
    ax.plot(first.t, first.x_desired[:, 1], "k:", lw=1.5, label="desired y")
    for label, res in results.items():
        ax.plot(res.t, res.x[:, 0], lw=1.2, label=f"{label} x")
        ax.plot(res.t, res.x[:, 1], lw=1.2, label=f"{label} y")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("endpoint position [m]")
    ax.set_title("Endpoint x and y")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", ncol=2)
    return ax


def plot_endpoint_path(ax: Axes, results: Mapping[str, SimulationResult]) -> Axes:
    """Endpoint path in the plane [m]: desired and each result's, equal axes."""
    first = next(iter(results.values()))
    ax.plot(first.x_desired[:, 0], first.x_desired[:, 1], "k--", lw=2.0, label="desired")
    for label, res in results.items():
        ax.plot(res.x[:, 0], res.x[:, 1], lw=1.2, label=label)
    ax.plot(*first.x_desired[0], "ko", ms=5)
    ax.annotate("start", first.x_desired[0], textcoords="offset points", xytext=(5, 5))
    ax.plot(*first.x_desired[-1], "ks", ms=5)
    ax.annotate("goal", first.x_desired[-1], textcoords="offset points", xytext=(5, -12))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Endpoint path")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_gain_sweep(ax: Axes, sweep: SweepResult, *, predicted_threshold: float | None = None,
                    simulated_threshold: float | None = None,
                    delayed_threshold: float | None = None) -> Axes:
    """Maximum endpoint error [m] against K for every controller and period.

    Diverged runs are marked with crosses; the sampled loop's stability threshold (as
    predicted from eigenvalues and as found by simulation) is drawn as vertical lines,
    with the unstable range shaded; ``delayed_threshold`` marks the threshold of the
    same loop with a one-sample control delay.
    """
    combos = sorted({(r.controller, r.control_period) for r in sweep.rows})
    for controller, period in combos:
        rows = sweep.select(controller, period)
        gains = np.array([r.gain for r in rows])
        errs = np.array([r.max_error for r in rows])
        label = f"{controller}, " + ("continuous" if period == 0.0
                                     else f"{1.0 / period:.0f} Hz sampled")
        line, = ax.semilogy(gains, errs, "o-" if period == 0.0 else "s--", ms=4, label=label)
        bad = np.array([r.status != "ok" for r in rows])
        if np.any(bad):
            ax.semilogy(gains[bad], errs[bad], "x", color=line.get_color(), ms=10, mew=2)
    if predicted_threshold is not None and math.isfinite(predicted_threshold):
        ax.axvline(predicted_threshold, color="crimson", lw=1.5,
                   label=f"100 Hz unstable above K = {predicted_threshold:.4f} (eigenvalues)")
        ax.axvspan(predicted_threshold, ax.get_xlim()[1], color="crimson", alpha=0.08)
    if simulated_threshold is not None and math.isfinite(simulated_threshold):
        ax.axvline(simulated_threshold, color="k", ls=":", lw=1.5,
                   label=f"simulated threshold K = {simulated_threshold:.4f}")
    if delayed_threshold is not None and math.isfinite(delayed_threshold):
        ax.axvline(delayed_threshold, color="purple", ls="--", lw=1.2,
                   label=f"with a one-sample delay: K = {delayed_threshold:.4f}")
    ax.set_xlabel(f"K [N m/rad]  (Kp = K, Kd = {sweep.k:g} K)")
    ax.set_ylabel("max endpoint error [m]")
    ax.set_title("Gain sweep")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return ax
