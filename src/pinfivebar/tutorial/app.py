"""The tutorial's Question 2, reproduced: the reach, both controllers, figures, summary.

:func:`run_tutorial` simulates the minimum-jerk reach from (0.273, 0.273) m by
(-0.2, -0.1) m in 2 s with the feedback (PD) and the feedforward controllers at the
tutorial's gains (K = 0.02, k = 100), sweeps K (at every 1 ms step, at 100 Hz, at 100 Hz
with a one-sample delay, and the worked solution's scheme replayed), finds where the
100 Hz sampled loop goes unstable (by simulation and from the eigenvalues of the
linearised sampled loop at the start pose) and writes the figures, ``summary.json``, the
results and the scene; beside them the worked solution's replay
(:mod:`pinfivebar.tutorial.replay_outputs`): its three figures, its overlay with the
accurate runs, the onset table and the feedforward errors against K. The console lines,
the summary's explanation and the gain-sweep figure tell one account of the instability
(:mod:`pinfivebar.tutorial.account`).
"""

from __future__ import annotations

import os
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._io import atomic_write, atomic_write_json, check_destination
from ..control.controllers import FeedforwardPDController, PDController
from ..control.stability import critical_gain, sampled_loop_stability
from ..io.loading import load_robot
from ..io.provenance import LOOP_DEFAULTS, LoadedRobot, robot_description, versions
from ..robot import Robot
from ..simulation.loop import simulate
from ..simulation.result import SimulationResult
from ..simulation.sweep import SweepResult, first_unstable_gain, gain_sweep
from ..simulation.thresholds import simulated_critical_gain
from .account import InstabilityAccount, console_lines
from .analytic import TutorialModel
from .reach import (
    SAMPLED_PERIOD,
    TUTORIAL_K,
    TUTORIAL_START,
    TUTORIAL_k,
    tutorial_reference,
)
from .replay_outputs import replay_gain_sweep, write_replay_outputs

if TYPE_CHECKING:
    import matplotlib.figure

__all__ = ["SWEEP_GAINS", "TUTORIAL_FORMAT", "TutorialResult", "gain_sweep_figure",
           "run_tutorial", "tutorial_outputs"]

#: Format tag of the inputs the tutorial records in its ``summary.json``.
TUTORIAL_FORMAT = "pinfivebar.tutorial/1"

#: K values of the gain sweep [N m/rad]: the tutorial's 0.01..0.08 and on to 0.12, past
#: the 100 Hz loop's threshold.
SWEEP_GAINS = tuple(np.round(np.arange(0.01, 0.1201, 0.005), 4).tolist())


def tutorial_outputs(scene: bool = True) -> tuple[str, ...]:
    """Names of the files :func:`run_tutorial` writes (with or without the scene)."""
    names = ("joint_angles.png", "endpoint_xy.png", "endpoint_path.png", "gain_sweep.png",
             "feedback.npz", "feedforward.npz", "replay_joint_angles.png",
             "replay_endpoint_xy.png", "replay_endpoint_path.png", "replay_vs_accurate.png",
             "feedforward_errors.png", "onset_table.json", "onset_table.md", "summary.json")
    return (*names, "scene.html") if scene else names


@dataclass(frozen=True)
class TutorialResult:
    """What :func:`run_tutorial` computed and wrote.

    Attributes:
        feedback: The reach under the PD controller.
        feedforward: The reach under the feedforward controller.
        sweep: The gain sweep (at every step and at 100 Hz).
        summary: The numbers written to ``summary.json``.
        files: Name -> path of every file written.
        delayed: The 100 Hz gain sweep with a one-sample control delay.
        replayed: The worked solution's feedback run replayed at the swept gains.
    """

    feedback: SimulationResult
    feedforward: SimulationResult
    sweep: SweepResult
    summary: dict
    files: dict[str, Path]
    delayed: SweepResult
    replayed: SweepResult

    def console_lines(self) -> tuple[str, ...]:
        """What ``pinfivebar tutorial`` prints (:func:`~.account.console_lines`)."""
        return console_lines(self.summary)


def _save_figure(fig, path: Path) -> Path:
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))


def _validation_numbers(robot: Robot) -> dict:
    """Max |H_pinocchio - H_analytic| and |V_pinocchio - V_analytic| at random poses."""
    model = TutorialModel()
    rng = np.random.default_rng(42)
    dh = dv = 0.0
    for _ in range(50):
        q_l = rng.uniform(-np.pi, np.pi)
        q = np.array([q_l, q_l - rng.uniform(0.2, np.pi - 0.2)])
        v = rng.uniform(-2.0, 2.0, 2)
        dh = max(dh, float(np.max(np.abs(robot.mass_matrix(q) - model.mass_matrix(q)))))
        dv = max(dv, float(np.max(np.abs(robot.coriolis_forces(q, v)
                                         - model.coriolis_forces(q, v)))))
    return {"configurations": 50, "max_abs_H_difference_kg_m2": dh,
            "max_abs_coriolis_difference_N_m": dv}


def run_tutorial(
    out_dir: str | os.PathLike,
    *,
    robot: Robot | str | os.PathLike | None = None,
    gains: tuple[float, ...] = SWEEP_GAINS,
    executor: Executor | None = None,
    progress: bool = False,
    scene: bool = True,
    robot_info: dict | None = None,
) -> TutorialResult:
    """Run the tutorial's reach and write its figures, summary, results and scene.

    Args:
        out_dir: Folder to write into (created if missing).
        robot: The robot or its URDF; default the embedded tutorial robot.
        gains: K values of the sweep [N m/rad].
        executor: Executor of the sweep (default a local process pool).
        progress: Show progress bars.
        scene: Also export the MeshCat scene of both reaches (feedback animated, the
            feedforward run as a faint second robot).
        robot_info: The robot as ``summary.json`` records it under ``inputs``; default
            :func:`~pinfivebar.io.provenance.robot_description` of the robot, named by its
            file.

    Returns:
        The :class:`TutorialResult`.

    Raises:
        OutputPathError: If ``out_dir`` is a file, a device or lies under one.
    """
    import matplotlib.figure

    from ..viz.plotting import plot_endpoint_path, plot_endpoint_xy, plot_joint_angles

    out = Path(out_dir)
    check_destination(out / "summary.json")  # a folder (or none yet), before the work
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    ref = tutorial_reference()
    feedback = simulate(robot, PDController.from_tutorial_gains(ref, TUTORIAL_K, TUTORIAL_k))
    feedforward = simulate(robot, FeedforwardPDController.from_tutorial_gains(
        ref, TUTORIAL_K, TUTORIAL_k))
    # The tutorial's motors have no torque limit (nor had the worked solution's): an
    # unstable gain shows as growth, not as a cycle held by a 5 N m clip.
    sweep = gain_sweep(robot, ref, gains, k=TUTORIAL_k, control_periods=(None, SAMPLED_PERIOD),
                       executor=executor, progress=progress, saturate=False)
    delayed = gain_sweep(robot, ref, gains, k=TUTORIAL_k, control_periods=(SAMPLED_PERIOD,),
                         control_delay=1, executor=executor, progress=progress,
                         saturate=False)
    replayed = replay_gain_sweep(robot, tuple(gains))
    q0 = feedback.q[0]
    stab: dict[str, dict] = {}
    for delay in (0, 1):
        for estimate in ("measured", "backward_difference"):
            predicted = critical_gain(robot, q0, SAMPLED_PERIOD, TUTORIAL_k, estimate,
                                      delay=delay)
            simulated = simulated_critical_gain(robot, q0, SAMPLED_PERIOD, TUTORIAL_k,
                                                estimate, low=0.005, high=0.5, delay=delay)
            name = estimate if delay == 0 else f"{estimate}_one_sample_delay"
            stab[name] = {"predicted_threshold_K": predicted,
                          "simulated_threshold_K": simulated, "control_delay": delay}
    lam = sampled_loop_stability(robot, q0, TUTORIAL_K, TUTORIAL_K * TUTORIAL_k,
                                 SAMPLED_PERIOD).mass_matrix_eigenvalues
    sampled_rows = sweep.select("feedback", SAMPLED_PERIOD)
    results = {"feedback": feedback, "feedforward": feedforward}
    if robot_info is None:
        robot_info = robot_description(LoadedRobot(robot, str(robot.source), None, None))
    law = {"K": TUTORIAL_K, "k": TUTORIAL_k, "kp": TUTORIAL_K, "kd": TUTORIAL_K * TUTORIAL_k,
           "units": {"kp": "N m/rad", "kd": "N m s/rad"}}
    dt = LOOP_DEFAULTS["dt"]
    summary = {
        "inputs": {
            "format": TUTORIAL_FORMAT,
            "robot": robot_info,
            "reach": {"start_m": ref.points[0].tolist(), "goal_m": ref.points[-1].tolist(),
                      "duration_s": float(np.sum(ref.durations))},
            "controllers": {"feedback": law, "feedforward": law},
            "simulation": {**LOOP_DEFAULTS, "control_period": dt},
            "sweep": {"gains": [float(g) for g in gains], "k": TUTORIAL_k,
                      "control_periods_s": [0.0, SAMPLED_PERIOD], "saturate": False,
                      "dt": dt, "delayed": {"control_period_s": SAMPLED_PERIOD,
                                            "control_delay": 1}},
            "versions": versions(),
        },
        "robot": str(robot.source),
        "start_endpoint_m": list(TUTORIAL_START),
        "start_angles_deg": np.degrees(q0).tolist(),
        "gains": {"K": TUTORIAL_K, "k": TUTORIAL_k, "kp_N_m_per_rad": TUTORIAL_K,
                  "kd_N_m_s_per_rad": TUTORIAL_K * TUTORIAL_k},
        "controllers": {name: res.summary() for name, res in results.items()},
        "feedforward_improvement_factor": (feedback.tracking_error().max
                                           / feedforward.tracking_error().max),
        "sampled_loop": {
            "control_period_s": SAMPLED_PERIOD,
            "mass_matrix_eigenvalues_at_start_kg_m2": lam.tolist(),
            "smallest_diverging_K_in_reach_sweep": first_unstable_gain(sampled_rows),
            "smallest_diverging_K_with_one_sample_delay": first_unstable_gain(
                delayed.select("feedback", SAMPLED_PERIOD)),
            "thresholds": stab,
        },
        "validation": _validation_numbers(robot),
    }
    files: dict[str, Path] = {}
    summary["worked_solution"], replay_files = write_replay_outputs(out, robot, results)
    files.update(replay_files)
    account = InstabilityAccount.from_summary(summary)
    summary["sampled_loop"]["explanation"] = (
        "With zero-order hold the fast mode of inertia lambda_min is unstable when "
        "Kd T / lambda_min > 2, i.e. K > 2 lambda_min / (k T) at the start pose "
        "(lambda_min / (k T) with a one-sample delay between sampling and applying the "
        "torque). "
        + account.text())
    summary["instability"] = account.as_dict()
    figures = {
        "joint_angles": (plot_joint_angles, results),
        "endpoint_xy": (plot_endpoint_xy, results),
        "endpoint_path": (plot_endpoint_path, results),
    }
    for name, (plot, data) in figures.items():
        fig = matplotlib.figure.Figure(figsize=(7, 4.5), layout="constrained")
        plot(fig.add_subplot(), data)
        files[name] = _save_figure(fig, out / f"{name}.png")
    files["gain_sweep"] = _save_figure(
        gain_sweep_figure(sweep, delayed, replayed, account), out / "gain_sweep.png")
    for name, res in results.items():
        files[f"{name}_result"] = res.save(out / f"{name}.npz")
    if scene:
        from ..viz.scene import export_scene

        files["scene"] = export_scene(robot, out / "scene.html", results=[feedback, feedforward],
                                      labels=["feedback", "feedforward"])
    summary["files"] = {k: v.name for k, v in files.items()}
    files["summary"] = atomic_write_json(out / "summary.json", summary)
    return TutorialResult(feedback, feedforward, sweep, summary, files, delayed, replayed)


def gain_sweep_figure(sweep: SweepResult, delayed: SweepResult, replayed: SweepResult,
                      account: InstabilityAccount) -> matplotlib.figure.Figure:
    """The tutorial's ``gain_sweep.png`` as a Matplotlib figure.

    Args:
        sweep: The accurate runs, at every step and at 100 Hz.
        delayed: The 100 Hz runs with a one-sample delay.
        replayed: The worked solution's replay at the swept gains.
        account: The account whose numbers the figure shows.
    """
    import matplotlib.figure

    from .replay_plots import plot_tutorial_gain_sweep

    fig = matplotlib.figure.Figure(figsize=(12, 5.5), layout="constrained")
    plot_tutorial_gain_sweep(fig.add_subplot(), sweep, delayed, replayed, account)
    return fig
