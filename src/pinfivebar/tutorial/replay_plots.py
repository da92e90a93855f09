"""Figures of the worked solution's replay set beside accurate runs.

Every function takes matplotlib ``Axes``, draws on them and returns them; none calls
``plt.show()``. Lengths in metres (errors in millimetres, at the edge), gains in N m/rad.
Colours follow :mod:`pinfivebar.viz.plotting`: the i-th controller in ``C{i}``, desired
values in black; the replay is drawn solid, the accurate run dashed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InvalidInputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..simulation.result import SimulationResult
    from ..simulation.sweep import SweepResult
    from .account import InstabilityAccount
    from .onset import FeedforwardErrors

__all__ = ["plot_feedforward_errors", "plot_replay_against_accurate", "plot_tutorial_gain_sweep"]


def _endpoint_error_mm(res: SimulationResult) -> np.ndarray:
    return 1e3 * np.linalg.norm(np.asarray(res.x) - np.asarray(res.x_desired), axis=1)


def plot_replay_against_accurate(path_ax: Axes, error_ax: Axes,
                                 replays: Mapping[str, SimulationResult],
                                 accurate: Mapping[str, SimulationResult], *,
                                 replay_name: str = "replay",
                                 accurate_name: str = "accurate") -> tuple[Axes, Axes]:
    """The endpoint path and the endpoint error of replayed and accurate runs, overlaid.

    Args:
        path_ax: Axes of the endpoint path in the plane [m] (equal axes).
        error_ax: Axes of the endpoint error |x - x_desired| [mm] against time, log scale.
        replays: Controller name -> its replayed run.
        accurate: Controller name -> its accurate run (same names as ``replays``).
        replay_name: How the legends call the replayed runs.
        accurate_name: How the legends call the accurate runs.

    Raises:
        InvalidInputError: If ``replays`` is empty or the two mappings name different
            controllers.
    """
    if not replays or set(replays) != set(accurate):
        raise InvalidInputError(
            f"replays and accurate runs must name the same controllers, got {list(replays)} "
            f"and {list(accurate)}")
    from ..viz.plotting import plot_endpoint_path

    labels = {name: {kind: f"{name}, {kind} (max {_endpoint_error_mm(run).max():.3g} mm)"
                     for kind, run in ((replay_name, replays[name]),
                                       (accurate_name, accurate[name]))}
              for name in replays}
    # The replays in plotting's colours C0, C1, ... (solid), the accurate runs dashed on top.
    plot_endpoint_path(path_ax, {labels[name][replay_name]: replays[name] for name in replays})
    peaks = []
    for i, name in enumerate(replays):
        colour = f"C{i % 10}"
        path_ax.plot(accurate[name].x[:, 0], accurate[name].x[:, 1], ls="--", color=colour,
                     lw=1.3, label=labels[name][accurate_name])
        for res, style, kind in ((replays[name], "-", replay_name),
                                 (accurate[name], "--", accurate_name)):
            err = _endpoint_error_mm(res)
            peaks.append(float(np.max(err)))
            error_ax.semilogy(res.t, np.where(err > 0.0, err, np.nan), ls=style, color=colour,
                              lw=1.3, label=labels[name][kind])
    path_ax.legend(fontsize="x-small", loc="upper left")
    positive = [p for p in peaks if p > 0.0]
    if positive:  # the errors start from zero: show two decades below the smallest peak
        error_ax.set_ylim(min(positive) / 100.0, max(positive) * 3.0)
    error_ax.set_xlabel("time [s]")
    error_ax.set_ylabel("endpoint error |x - x_desired| [mm]")
    error_ax.set_title("Endpoint tracking error")
    error_ax.grid(True, which="major", alpha=0.3)
    error_ax.legend(fontsize="x-small", loc="lower right")
    return path_ax, error_ax


def plot_feedforward_errors(ax: Axes, errors: FeedforwardErrors) -> Axes:
    """The feedforward run's maximum endpoint error [mm] against K, replayed and accurate.

    Args:
        ax: Axes to draw on (log-log).
        errors: The errors (:func:`pinfivebar.tutorial.onset.feedforward_errors`).
    """
    gains = np.asarray(errors.gains)
    series = (
        ("replay", "worked solution replayed", "o-", "C1"),
        ("replay_rk4", "replay on an RK4 plant", "s-", "C4"),
        ("replay_with_derivative", "replay with the derivative term", "^-", "C2"),
        ("simulate_sampled", "accurate, controller at 100 Hz", "v--", "C3"),
        ("simulate", "accurate, controller at 1 kHz", "D--", "C0"),
    )
    for field, label, style, colour in series:
        ax.loglog(gains, 1e3 * np.asarray(getattr(errors, field)), style, color=colour, ms=5,
                  label=label)
    ax.axhline(1e3 * errors.euler_lag, color="k", ls=":", lw=1.2,
               label=f"one Euler step at peak speed, ts |xdot_d|max = "
                     f"{1e3 * errors.euler_lag:.2f} mm")
    ax.set_xticks(gains, labels=[f"{g:g}" for g in gains])
    ax.xaxis.set_minor_formatter("")
    ax.set_xlabel("K [N m/rad]  (Kp = K, Kd = k K)")
    ax.set_ylabel("max endpoint error [mm]")
    ax.set_title("Feedforward controller: maximum endpoint error against K")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    return ax


def plot_tutorial_gain_sweep(ax: Axes, sweep: SweepResult, delayed: SweepResult,
                             replayed: SweepResult, account: InstabilityAccount) -> Axes:
    """The tutorial's gain sweep, telling the account of its instability.

    :func:`~pinfivebar.viz.plotting.plot_gain_sweep` of the accurate runs (at every 1 ms
    step and at 100 Hz), of the 100 Hz runs with a one-sample delay and of the worked
    solution's scheme replayed, with the thresholds of the 100 Hz loop at the start pose
    (eigenvalues and simulation, and with the delay) and the tutorial's K ~ 0.06, every
    number from ``account``.

    Args:
        ax: Axes to draw on.
        sweep: The accurate runs (:func:`~pinfivebar.simulation.sweep.gain_sweep`).
        delayed: The 100 Hz runs with a one-sample control delay.
        replayed: The worked solution's replay at the swept gains
            (:func:`~pinfivebar.tutorial.replay_outputs.replay_gain_sweep`).
        account: The account (:class:`~pinfivebar.tutorial.account.InstabilityAccount`).
    """
    from ..viz.plotting import plot_gain_sweep

    name = (f"worked solution's scheme, replayed\n(oscillates from "
            f"K = {account.replay_oscillation:.4f}, blows up from "
            f"K = {account.replay_divergence:.4f})")
    plot_gain_sweep(ax, sweep, predicted_threshold=account.threshold,
                    simulated_threshold=account.simulated_threshold, delayed=delayed,
                    delayed_threshold=account.delayed_threshold, others={name: replayed},
                    marks={f"the tutorial: unstable 'around K = {account.observed:g}'":
                           account.observed})
    return ax
