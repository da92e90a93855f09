"""The tutorial's worked solution, replayed beside the accurate runs: figures, table, summary.

:func:`write_replay_outputs` is the part of ``pinfivebar tutorial``
(:func:`pinfivebar.tutorial.app.run_tutorial`) that replays the worked solution at the
tutorial's gains, draws its three figures and its overlay with the accurate runs, and
writes the onset table (JSON and Markdown) and the feedforward errors against K, with
the explanations that the numbers support.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._io import atomic_write, atomic_write_json, atomic_write_text
from ..robot import Robot
from ..simulation.result import SimulationResult
from ..simulation.sweep import SweepResult, SweepRow
from .onset import (
    CRITERIA,
    FEEDBACK_QUIRKS,
    INGREDIENTS,
    FeedforwardErrors,
    OnsetRow,
    feedforward_errors,
    onset_table,
)
from .reach import SAMPLED_PERIOD, TUTORIAL_K, TUTORIAL_k
from .worked_solution import CONTROLLERS, FAITHFUL, replay

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FEEDFORWARD_GAINS", "ONSET_RTOL", "feedforward_errors_figure",
           "feedforward_explanation", "markdown_table", "onset_explanation", "onset_markdown",
           "replay_figures", "replay_gain_sweep", "tutorial_replays", "write_replay_outputs"]

#: Relative tolerance of the onset bisections that ``pinfivebar tutorial`` runs.
ONSET_RTOL = 2e-3
#: K values [N m/rad] at which the feedforward errors are measured.
FEEDFORWARD_GAINS = (0.01, 0.02, 0.04, 0.08)


def _row(rows: tuple[OnsetRow, ...], key: str) -> OnsetRow:
    return next(r for r in rows if r.key == key)


def onset_explanation(rows: tuple[OnsetRow, ...]) -> str:
    """Which ingredient moves the feedback loop's onset, in words, from the table's numbers.

    Args:
        rows: The rows of :func:`~pinfivebar.tutorial.onset.onset_table`.
    """
    base = _row(rows, "replay")
    moved = {name: _row(rows, f"replay_without_{name}").oscillation for name in FEEDBACK_QUIRKS}
    decisive = [n for n, g in moved.items() if abs(g / base.oscillation - 1.0) > 0.1]
    minor = [n for n in moved if n not in decisive]
    spread = max(abs(moved[n] / base.oscillation - 1.0) for n in minor) if minor else 0.0
    sim, sim_delay = _row(rows, "simulate"), _row(rows, "simulate_delay")
    eig, eig_delay = _row(rows, "eigenvalues"), _row(rows, "eigenvalues_delay")
    named = " or ".join(f"{INGREDIENTS[n][0]} ({n}: {moved[n]:.3g})" for n in decisive)
    others = ", ".join(INGREDIENTS[n][0] for n in minor)
    if not decisive:
        which = "No ingredient removed alone moves it by more than 10 %. "
    else:
        which = (f"Removing {'either ' if len(decisive) > 1 else ''}{named} brings it near the "
                 f"onset of simulate's 100 Hz loop ({sim.oscillation:.3g}; eigenvalues at the "
                 f"start pose: {eig.oscillation:.3g})"
                 + ("; the halving needs them together. " if len(decisive) > 1 else ". "))
    if minor:
        by = ("leaves it unchanged to the bisection's tolerance" if spread < 5e-4
              else f"moves it by {spread:.1%} at most")
        which += f"Removing any other ({others}) {by}. "
    return (
        f"The replayed feedback loop starts to oscillate at K = {base.oscillation:.3g} and "
        f"blows up from K = {base.divergence:.3g}: the tutorial's 'around 0.06' lies "
        f"{'between' if base.oscillation <= 0.06 <= base.divergence else 'outside them'}. "
        + which +
        "On the Euler plant the forward difference "
        "(e_{i+1} - e_i)/ts is exactly the speed error of sample i, and the lagged speed "
        "update applies the torque of sample i over the next step: a PD of the previous "
        "sample, i.e. a one-sample delay, as in simulate with control_delay=1 "
        f"({sim_delay.oscillation:.3g}) and the eigenvalues with that delay "
        f"({eig_delay.oscillation:.3g}). On an accurate plant the same lagged difference is "
        "a backward difference of the true motion, half a sample late, and the onset comes "
        "back up. simulate's onsets lie "
        f"{sim.oscillation / eig.oscillation - 1.0:.0%} and "
        f"{sim_delay.oscillation / eig_delay.oscillation - 1.0:.0%} above the start pose's "
        "eigenvalue thresholds: the arm moves to poses of larger lambda_min, and an "
        "oscillation needs time to grow.")


def feedforward_explanation(errors: FeedforwardErrors, ts: float,
                            inertias: tuple[float, float]) -> str:
    """Why the replay's feedforward error hardly changes with K, from its numbers.

    Args:
        errors: The errors of :func:`~pinfivebar.tutorial.onset.feedforward_errors`.
        ts: The replay's step [s].
        inertias: Smallest and largest eigenvalue of H on the reach [kg m^2].
    """
    lo, hi = errors.replay[0], errors.replay[-1]
    slow = (math.sqrt(inertias[0] / max(errors.gains)), math.sqrt(inertias[1] / min(errors.gains)))
    return (
        f"The replayed feedforward error goes from {1e3 * lo:.3g} mm to {1e3 * hi:.3g} mm as K "
        f"goes from {errors.gains[0]:g} to {errors.gains[-1]:g} N m/rad: about one Euler step "
        f"of the reach's peak speed, ts |xdot_d|max = {1e3 * errors.euler_lag:.3g} mm. The "
        "feedforward torque imposes the desired endpoint acceleration on the actual state, so "
        "what is left is what the scheme's explicit Euler updates lose: each takes its rate "
        "from the start of the step and lags half a step, the speed's and the position's. "
        f"On an RK4 plant {1e3 * errors.replay_rk4[0]:.3g} mm remain "
        f"({errors.replay_rk4[0] / lo:.0%}: the torque is still held over each step). The "
        "feedback part, K e alone, cannot pull the error back: without the derivative term "
        f"its time scale sqrt(lambda / K) is {slow[0]:.2g} to {slow[1]:.2g} s, as long as the "
        "reach (with the derivative term restored: "
        f"{1e3 * errors.replay_with_derivative[0]:.3g} mm, the position's half step). "
        "Accurate runs have errors that fall as 1 / K: "
        f"{1e3 * errors.simulate_sampled[1]:.3g} mm at K = {errors.gains[1]:g} with the "
        f"controller sampled every {ts:g} s, {1e6 * errors.simulate[1]:.3g} um with it at "
        "every 1 ms step.")


def markdown_table(rows: tuple[OnsetRow, ...]) -> str:
    """The onset table as a Markdown table: one row per run, both criteria [N m/rad]."""
    lines = ["| run | K, oscillation grows [N m/rad] | K, run blows up [N m/rad] |",
             "|---|---:|---:|"]
    for r in rows:
        blows = "—" if math.isnan(r.divergence) else f"{r.divergence:.4f}"
        lines.append(f"| {r.label} | {r.oscillation:.4f} | {blows} |")
    return "\n".join(lines)


def onset_markdown(rows: tuple[OnsetRow, ...], explanation: str) -> str:
    """The onset table as a Markdown page, with its criteria and explanation."""
    return "\n".join(
        ["# The feedback loop's onset of instability, ingredient by ingredient", "",
         markdown_table(rows), "",
         f"Oscillation: {CRITERIA['oscillation']}.", "",
         f"Blow-up: {CRITERIA['divergence']}.", "",
         "Eigenvalue rows: the threshold of the linearised sampled loop at the start pose "
         "(critical_gain), no bisection.", "",
         explanation, ""])


def _inertia_range(robot: Robot, runs: dict[str, SimulationResult]) -> tuple[float, float]:
    """Smallest and largest eigenvalue of H [kg m^2] over the desired angles of the runs."""
    eig = np.array([np.linalg.eigvalsh(robot.mass_matrix(q)) for res in runs.values()
                    for q in res.q_desired[::50]])
    return float(eig.min()), float(eig.max())


def tutorial_replays(robot: Robot) -> dict[str, SimulationResult]:
    """The worked solution replayed at the tutorial's gains, both runs, by controller name."""
    return {name: replay(TUTORIAL_K, TUTORIAL_k, name, robot=robot, ts=SAMPLED_PERIOD)
            for name in CONTROLLERS}


def replay_gain_sweep(robot: Robot, gains: tuple[float, ...], *, k: float = TUTORIAL_k,
                      ts: float = SAMPLED_PERIOD) -> SweepResult:
    """The worked solution's feedback run replayed at each gain, as the rows of a sweep.

    Args:
        robot: The robot.
        gains: K values [N m/rad].
        k: Derivative time constant [s].
        ts: The replay's step [s] (the rows' control period).

    Returns:
        One :class:`~pinfivebar.simulation.sweep.SweepRow` per gain, controller
        ``"feedback"``, with the replay's status and endpoint errors (no torque limit).
    """
    rows = []
    for gain in gains:
        run = replay(gain, k, "feedback", robot=robot, ts=ts)
        err = run.tracking_error()
        rows.append(SweepRow("feedback", float(gain), ts, run.status, err.rms, err.max,
                             run.diverged_at, 0.0))
    return SweepResult(tuple(rows), k)


def replay_figures(replays: dict[str, SimulationResult],
                   accurate: dict[str, SimulationResult]) -> dict[str, Figure]:
    """The replay's figures: its three tutorial figures and its overlay with the accurate runs.

    Args:
        replays: Controller name -> replayed run (:func:`tutorial_replays`).
        accurate: Controller name -> accurate run at the same gains.

    Returns:
        ``replay_joint_angles``, ``replay_endpoint_xy``, ``replay_endpoint_path`` and
        ``replay_vs_accurate``, each a Matplotlib figure.
    """
    from matplotlib.figure import Figure

    from ..viz.plotting import plot_endpoint_path, plot_endpoint_xy, plot_joint_angles
    from .replay_plots import plot_replay_against_accurate

    labelled = {f"{name}, worked-solution replay": res for name, res in replays.items()}
    figures = {}
    for name, plot in (("joint_angles", plot_joint_angles), ("endpoint_xy", plot_endpoint_xy),
                       ("endpoint_path", plot_endpoint_path)):
        figures[f"replay_{name}"] = fig = Figure(figsize=(7, 4.5), layout="constrained")
        plot(fig.add_subplot(), labelled)
    figures["replay_vs_accurate"] = fig = Figure(figsize=(12, 5), layout="constrained")
    path_ax, error_ax = fig.subplots(1, 2)
    plot_replay_against_accurate(path_ax, error_ax, replays, accurate,
                                 replay_name="worked-solution replay",
                                 accurate_name="accurate (simulate, 1 kHz)")
    return figures


def feedforward_errors_figure(errors: FeedforwardErrors) -> Figure:
    """The feedforward errors against K, replayed and accurate, as a Matplotlib figure."""
    from matplotlib.figure import Figure

    from .replay_plots import plot_feedforward_errors

    fig = Figure(figsize=(8, 4.8), layout="constrained")
    plot_feedforward_errors(fig.add_subplot(), errors)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))


def write_replay_outputs(out: Path, robot: Robot, accurate: dict[str, SimulationResult]
                         ) -> tuple[dict, dict[str, Path]]:
    """Replay the worked solution, draw and write its figures, table and numbers.

    Args:
        out: Folder to write into (checked by the caller).
        robot: The robot.
        accurate: Controller name (``"feedback"``, ``"feedforward"``) -> the accurate run
            at the tutorial's gains.

    Returns:
        The ``"worked_solution"`` section of ``summary.json`` and the files written
        (name -> path).
    """
    replays = tutorial_replays(robot)
    files = {name: _save(fig, out / f"{name}.png")
             for name, fig in replay_figures(replays, accurate).items()}
    rows = onset_table(robot, k=TUTORIAL_k, ts=SAMPLED_PERIOD, rtol=ONSET_RTOL)
    explanation = onset_explanation(rows)
    errors = feedforward_errors(FEEDFORWARD_GAINS, k=TUTORIAL_k, robot=robot, ts=SAMPLED_PERIOD)
    files["feedforward_errors"] = _save(feedforward_errors_figure(errors),
                                        out / "feedforward_errors.png")
    table = {"criteria": CRITERIA, "bisection_rtol": ONSET_RTOL,
             "rows": [{"key": r.key, "label": r.label, "method": r.method,
                       "oscillation_K": r.oscillation,
                       "divergence_K": None if math.isnan(r.divergence) else r.divergence}
                      for r in rows],
             "explanation": explanation}
    files["onset_table"] = atomic_write_json(out / "onset_table.json", table)
    files["onset_table_md"] = atomic_write_text(out / "onset_table.md",
                                                onset_markdown(rows, explanation))
    section = {
        "gains": {"K": TUTORIAL_K, "k": TUTORIAL_k, "ts_s": SAMPLED_PERIOD},
        "quirks": asdict(FAITHFUL),
        "replay": {name: res.summary() for name, res in replays.items()},
        "onset_table": table,
        "feedforward_errors": {**errors._asdict(), "explanation": feedforward_explanation(
            errors, SAMPLED_PERIOD, _inertia_range(robot, accurate))},
    }
    return section, files
