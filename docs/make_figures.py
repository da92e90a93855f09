"""Draw the README's figures, ``docs/figures/*.png``, with pinfivebar's public API.

Usage::

    python docs/make_figures.py            # draw every figure into docs/figures/
    python docs/make_figures.py --check    # exit 1, naming them, if any figure is stale
    python docs/make_figures.py --out DIR  # draw (or --check) the figures in DIR instead

Each figure comes from one function below, on the tutorial robot and the tutorial's reach
(K = 0.02, k = 100): the joint angles and the endpoint path under both controllers, the
gain sweep as the worked solution ran it (motors without torque limits, so that the
unstable 100 Hz runs diverge instead of being held in a limit cycle by the clipping) --
at every step, at 100 Hz, at 100 Hz with a one-sample delay and the worked solution's
scheme replayed, with the thresholds of the 100 Hz loop and the tutorial's K ~ 0.06, as
``pinfivebar tutorial`` draws it (:func:`pinfivebar.tutorial.app.gain_sweep_figure`) --
the workspaces of the tutorial parallelogram (with the
reach) and of the DexTAR-style five-bar, the worked solution's replay over the accurate
runs and the feedforward errors against K (:mod:`pinfivebar.tutorial.worked_solution`), and the
MeshCat scene of both runs (a screenshot in headless Chromium, which drawing it needs;
checking does not).

How a stale figure is found. Every PNG written here carries, in a PNG text chunk named
``pinfivebar-figure``, a description of what it shows, read back from the figure's
artists: for each panel its titles, labels, scales and limits, every line (its label,
colour, style, width, markers and 48 of its points, in the panel's own coordinates
scaled to [0, 1]), image (colour map, scale, a 16 x 16 summary of its values, its clip
path), curve collection, annotation and legend entry; for the scene, every MeshCat
command of the page (MeshCat's random ids left out, long arrays sampled), its legend and
its framing. ``--check`` builds the figures again in memory -- running the same
simulations, sweep and workspaces -- and compares each description with the one stored in
the committed PNG: strings exactly, except numbers in them (relative tolerance 5e-3),
numbers to 1e-3 relative or 1e-6 absolute. The description depends on the data and the
drawing code, not on fonts, text layout or the PNG encoder, so a fresh machine with the
same pinned dependencies (any matplotlib 3.x) reproduces it, while a change of the
numbers behind a figure, or of how it is drawn (a colour, a line style, a label), makes
the check fail. ``tests/test_docs_figures.py`` runs the check.
"""

from __future__ import annotations

import argparse
import base64
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

import pinfivebar as pf
from pinfivebar._io import atomic_write
from pinfivebar.simulation.sweep import gain_sweep
from pinfivebar.simulation.thresholds import simulated_critical_gain
from pinfivebar.tutorial import (
    InstabilityAccount,
    feedforward_errors,
    onset_table,
    tutorial_reference,
)
from pinfivebar.tutorial.app import SWEEP_GAINS, gain_sweep_figure
from pinfivebar.tutorial.reach import TUTORIAL_K, TUTORIAL_k
from pinfivebar.tutorial.replay_outputs import (
    ONSET_RTOL,
    feedforward_errors_figure,
    replay_figures,
    replay_gain_sweep,
    tutorial_replays,
)
from pinfivebar.planning import ADEPT_CYCLE, pick_and_place, singularity_crossing
from pinfivebar.planning.feasibility import check_feasible
from pinfivebar.viz.plotting import (
    plot_endpoint_path,
    plot_joint_angles,
    plot_limits,
)
from pinfivebar import haptics
from pinfivebar.viz.haptics_plot import plot_stiffness_map, plot_z_width
from pinfivebar.viz.scene import export_scene
from pinfivebar.viz.workspace_plot import plot_workspace

FIGURES_DIR = Path(__file__).resolve().parent / "figures"
#: The PNG text chunk holding a figure's description.
KEY = "pinfivebar-figure"
#: Points or items kept of a long list in a description.
SAMPLES = 48
#: Tolerances of the comparison: numbers, and numbers inside strings (relative).
RTOL, ATOL, TEXT_RTOL = 1e-3, 1e-6, 5e-3
DPI = 120
PERIOD = 0.01  # the tutorial's sampled controller [s]
SCENE_SIZE = (1024, 640)  # window of the scene screenshot [px]


class Data:
    """What the figures show, computed once: the runs, the sweeps, the account."""

    def __init__(self) -> None:
        self.robot = pf.load_robot()
        self.reference = tutorial_reference()
        self.runs = {
            "feedback": pf.simulate(self.robot, pf.PDController.from_tutorial_gains(
                self.reference, TUTORIAL_K, TUTORIAL_k)),
            "feedforward": pf.simulate(self.robot, pf.FeedforwardPDController.from_tutorial_gains(
                self.reference, TUTORIAL_K, TUTORIAL_k)),
        }
        q0 = self.robot.inverse_kinematics(self.reference.start)
        self.sweep = gain_sweep(self.robot, self.reference, SWEEP_GAINS, k=TUTORIAL_k,
                                control_periods=(None, PERIOD), saturate=False)
        self.delayed = gain_sweep(self.robot, self.reference, SWEEP_GAINS, k=TUTORIAL_k,
                                  control_periods=(PERIOD,), control_delay=1, saturate=False)
        self.replayed = replay_gain_sweep(self.robot, SWEEP_GAINS)
        self.account = InstabilityAccount.from_rows(
            onset_table(self.robot, k=TUTORIAL_k, ts=PERIOD, rtol=ONSET_RTOL),
            simulated_threshold=simulated_critical_gain(self.robot, q0, PERIOD, TUTORIAL_k,
                                                        low=0.005, high=0.5),
            delayed_simulated_threshold=simulated_critical_gain(
                self.robot, q0, PERIOD, TUTORIAL_k, low=0.005, high=0.5, delay=1))
        # The fastest cycle (docs/how-to/fastest-cycle.md): the lab's DexTAR-like robot.
        self.folder = tempfile.TemporaryDirectory()
        self.lab = pf.load_robot(lab_geometry().write_urdf(Path(self.folder.name) / "lab.urdf")
                                 ).with_motors(LAB_MOTOR)
        self.cycle = pick_and_place(self.lab, PICK, PLACE, ADEPT_CYCLE[0])
        self.cycle_limits = check_feasible(self.lab, self.cycle)
        # The haptic device (docs/how-to/haptics.md): a Haply-2DIY-like pantograph.
        self.device = pf.load_robot(pf.FiveBarGeometry.pantograph().write_urdf(
            Path(self.folder.name) / "pantograph.urdf")).with_motors(DEVICE_MOTOR)
        self.limit = haptics.max_stable_stiffness(self.device, WALL_POINT, WALL_NORMAL,
                                                  damping=WALL_DAMPING)
        press = lambda t, x, xdot: np.array([0.0, -1.0])  # noqa: E731 - the hand's 1 N
        self.walls = {factor: pf.simulate(self.device, haptics.VirtualWall(
            WALL_POINT, WALL_NORMAL, factor * self.limit, WALL_DAMPING, duration=2.0),
            endpoint_force=press) for factor in (0.8, 1.25)}
        self.z_widths = [haptics.z_width(self.device, WALL_POINT, WALL_NORMAL,
                                         velocity_estimate=estimate, delay=delay)
                         for estimate, delay in (("measured", 0), ("backward_difference", 0),
                                                 ("backward_difference", 1))]
        self.stiffness_map = haptics.stiffness_map(self.device, WALL_NORMAL,
                                                   damping=WALL_DAMPING, resolution=21)
        reach = pf.minimum_jerk([0.15, 0.2], [0.25, 0.2], duration=0.6)
        arm = haptics.EquilibriumPoint(reach, stiffness=400.0, damping=15.0)
        self.curl_runs = {c: pf.simulate(self.robot, haptics.CurlField(
            c, start=[0.15, 0.2], duration=0.8, velocity_estimate="measured"),
            endpoint_force=arm) for c in (0.0, 13.0)}
        self.curl_reach = reach
        # Through the singularity (docs/how-to/crossing.md): Bordalba's five-bar, out to
        # the other assembly mode and back, under the LQR and under computed torque.
        self.bordalba = pf.load_robot(pf.FiveBarGeometry.bordalba().write_urdf(
            Path(self.folder.name) / "bordalba.urdf"))
        start = self.bordalba.with_modes(assembly_mode="+").full_configuration(CROSSING_MOTORS)
        goal = self.bordalba.with_modes(assembly_mode="-").full_configuration(CROSSING_MOTORS)
        out = singularity_crossing(self.bordalba, start, goal, CROSSING_DURATION)
        back = singularity_crossing(self.bordalba, goal, start, CROSSING_DURATION,
                                    start_time=CROSSING_DURATION)
        self.crossing = out.then(back)
        self.crossing_runs = {
            "LQR": pf.simulate(self.bordalba, pf.LQRController(self.crossing)),
            "computed torque": pf.simulate(self.bordalba, pf.ComputedTorqueController(
                self.crossing, *CROSSING_CT_GAINS))}


#: The lab robot of docs/how-to/fastest-cycle.md: motors 0.118 m apart, 0.22 m proximal
#: links (0.4 kg), 0.28 m distal links (0.6 kg), vertical, 10:1 geared motors, 6 N m.
LAB_MOTOR = pf.MotorModel(rotor_inertia=3e-5, gear_ratio=10.0, viscous_friction=0.02,
                          coulomb_friction=0.05, torque_limit=6.0)
#: Its pick and place positions [m]: the benchmark cycle's 305 mm apart.
PICK, PLACE = (-ADEPT_CYCLE[1] / 2, 0.325), (ADEPT_CYCLE[1] / 2, 0.325)


#: The haptic device's motors (docs/how-to/haptics.md): direct drives, a little viscous
#: friction [N m s/rad]; its wall at (0, 0.1) m facing +y, with 0.5 N s/m of damping.
DEVICE_MOTOR = pf.MotorModel(viscous_friction=2e-4)
WALL_POINT, WALL_NORMAL, WALL_DAMPING = np.array([0.0, 0.1]), np.array([0.0, 1.0]), 0.5


#: The crossing of docs/how-to/crossing.md: both ends at these motor angles [rad], in
#: assembly modes "+" and "-", 0.6 s each way; computed torque's kp [1/s^2], kd [1/s].
CROSSING_MOTORS = np.array([1.9, 1.1])
CROSSING_DURATION = 0.6
CROSSING_CT_GAINS = (400.0, 40.0)


def lab_geometry() -> pf.FiveBarGeometry:
    """The lab robot's geometry."""
    proximal, distal = pf.Link.uniform_bar(0.22, 0.4), pf.Link.uniform_bar(0.28, 0.6)
    return pf.FiveBarGeometry(0.118, proximal, distal, proximal, distal,
                              gravity=(0.0, -9.81, 0.0), motor_effort_limit=6.0,
                              name="lab_fivebar")


# ----------------------------------------------------------------------------- figures
def _figure(size: tuple[float, float]):
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def joint_angles(data: Data):
    """Motor angles of both runs, with the error under each."""
    fig = _figure((8.0, 5.0))
    plot_joint_angles(fig.add_subplot(), data.runs)
    return fig


def endpoint_path(data: Data):
    """Endpoint path of both runs over the desired one."""
    fig = _figure((7.0, 4.5))
    plot_endpoint_path(fig.add_subplot(), data.runs)
    return fig


def gain_sweep_plot(data: Data):
    """The gain sweep, delayed and replayed runs, the thresholds: the tutorial's figure."""
    fig = gain_sweep_figure(data.sweep, data.delayed, data.replayed, data.account)
    fig.axes[0].set_title("Gain sweep of the reach, motors without torque limits (as in the "
                          "worked solution)")
    return fig


def _workspace(geometry: pf.FiveBarGeometry, title: str, path: np.ndarray | None):
    fig = _figure((7.0, 6.0))
    plot_workspace(fig.add_subplot(), pf.compute_workspace(geometry, resolution=401),
                   path=path, title=title)
    return fig


def workspace_tutorial(data: Data):
    """The tutorial parallelogram's workspace and its reach."""
    reach = data.reference.sample(np.linspace(0.0, data.reference.duration, 200)).position
    return _workspace(pf.FiveBarGeometry.tutorial(),
                      "tutorial parallelogram (l = 0.2 m) and its reach", reach)


def workspace_dextar(data: Data):
    """The DexTAR-style five-bar's workspace."""
    return _workspace(pf.FiveBarGeometry.dextar(),
                      "DexTAR-style five-bar (motors 0.118 m apart, 0.2 m links)", None)


def replay_vs_accurate(data: Data):
    """The worked solution replayed at the tutorial's gains, over the accurate runs."""
    return replay_figures(tutorial_replays(data.robot), data.runs)["replay_vs_accurate"]


def feedforward_errors_plot(data: Data):
    """The feedforward run's error against K, replayed and accurate."""
    return feedforward_errors_figure(feedforward_errors(robot=data.robot))


def fastest_cycle_limits(data: Data):
    """Torques and speeds of the fastest pick-and-place cycle, with the limits."""
    fig = _figure((8.0, 5.5))
    plot_limits(fig.add_subplot(), data.cycle_limits,
                title=f"fastest 25/305/25 mm cycle: {data.cycle.cycle_time:.3f} s "
                      f"(blend {1000 * data.cycle.blend:.1f} mm)")
    return fig


def fastest_cycle_blend(data: Data):
    """Cycle time against the blend radius, as the search tried them; the path chosen."""
    fig = _figure((10.0, 4.0))
    left, right = fig.subplots(1, 2)
    tried = data.cycle.searched
    left.plot(1000 * tried[:, 0], tried[:, 1], "o-", color="C0", ms=4, label="radii tried")
    left.plot([1000 * data.cycle.blend], [data.cycle.cycle_time], "*", color="C3", ms=12,
              label="chosen, timed on the full grid")
    left.set_title("the search of the blend radius (each timed on a grid half as fine)",
                   fontsize="medium")
    left.set_xlabel("blend radius [mm]")
    left.set_ylabel("cycle time [s]")
    left.grid(True, alpha=0.3)
    left.legend(fontsize="small")
    t = np.linspace(data.cycle.start_time, data.cycle.outbound.end_time, 400)
    x = data.cycle.sample(t).position
    right.plot(1000 * x[:, 0], 1000 * x[:, 1], color="C0", label="outbound path")
    right.plot(1000 * np.array([PICK[0], PICK[0], PLACE[0], PLACE[0]]),
               1000 * np.array([PICK[1], PICK[1] + ADEPT_CYCLE[0], PLACE[1] + ADEPT_CYCLE[0],
                                PLACE[1]]), "k--", lw=1.0, label="corners (no blend)")
    right.set_xlabel("x [mm]")
    right.set_ylabel("y [mm] (scale stretched)")
    right.set_ylim(1000 * PICK[1] - 15.0, 1000 * (PICK[1] + ADEPT_CYCLE[0]) + 15.0)
    right.set_title(f"outbound path, blend {1000 * data.cycle.blend:.1f} mm", fontsize="medium")
    right.grid(True, alpha=0.3)
    right.legend(fontsize="small", loc="lower center")
    return fig


def haptic_walls(data: Data):
    """The depth of a pressed wall below and above its predicted stable stiffness."""
    fig = _figure((8.0, 4.0))
    ax = fig.add_subplot()
    for (factor, run), colour in zip(data.walls.items(), ("C0", "C3"), strict=True):
        ax.plot(run.t, 1e3 * (WALL_POINT[1] - run.x[:, 1]), color=colour, lw=1.0,
                label=f"K = {factor} K_max = {factor * data.limit:.0f} N/m: {run.status}")
    ax.axhline(0.0, color="k", lw=0.8, label="the wall's surface")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("depth into the wall [mm]")
    ax.set_title(f"a 1 N press on the pantograph's wall at 1 kHz, B = {WALL_DAMPING} N s/m "
                 f"(predicted K_max = {data.limit:.0f} N/m)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="lower left")
    return fig


def haptic_z_width(data: Data):
    """The pantograph's Z-width: K_max against B, per speed estimate and delay."""
    return plot_z_width(*data.z_widths)


def haptic_stiffness_map(data: Data):
    """K_max over the pantograph's workspace, for the wall facing +y."""
    return plot_stiffness_map(data.stiffness_map, log=False)


def curl_field_reach(data: Data):
    """A reach of the arm's equilibrium point on the manipulandum, curl field off and on."""
    fig = _figure((7.0, 4.0))
    ax = fig.add_subplot()
    x = data.curl_reach.sample(np.linspace(0.0, 0.6, 100)).position
    ax.plot(100 * x[:, 0], 100 * x[:, 1], "k--", lw=1.0, label="equilibrium point")
    for (c, run), colour in zip(data.curl_runs.items(), ("C0", "C3"), strict=True):
        ax.plot(100 * run.x[:, 0], 100 * run.x[:, 1], color=colour,
                label=f"endpoint, c = {c:g} N s/m")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("a reach in a curl field F = [[0, c], [-c, 0]] xdot", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def crossing_workspace(data: Data):
    """Bordalba's five-bar: its workspace and the endpoint path out and back."""
    fig = _figure((7.0, 6.0))
    ax = fig.add_subplot()
    geometry = pf.FiveBarGeometry.bordalba()
    plot_workspace(ax, pf.compute_workspace(geometry, resolution=401),
                   path=data.crossing_runs["LQR"].x,
                   title="Bordalba's five-bar: out to assembly mode - and back (LQR)")
    ends = data.crossing.sample(np.array([0.0, CROSSING_DURATION]))
    x = pf.robot.closure.endpoints(data.bordalba.model, data.bordalba.data,
                                   data.bordalba.topology, ends.position)
    legend = ax.get_legend()  # plot_workspace's entries, and the two ends added to them
    handles, labels = list(legend.legend_handles), [t.get_text() for t in legend.get_texts()]
    for point, marker, label in ((x[0], "o", "start and end (mode +)"),
                                 (x[1], "s", "turn (mode -)")):
        (line,) = ax.plot(*point, marker, color="w", mec="k", ms=7, zorder=5, label=label)
        handles.append(line)
        labels.append(label)
    ax.legend(handles, labels, fontsize="small", loc="lower left")
    return fig


def crossing_torques(data: Data):
    """Motor torques of the crossing under the LQR and under computed torque."""
    fig = _figure((8.0, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    limit = float(data.bordalba.effort_limit[0])
    for ax, (label, run) in zip(axes, data.crossing_runs.items(), strict=True):
        for k, colour in enumerate(("C0", "C1")):
            ax.plot(run.t, run.tau[:, k], color=colour, lw=1.0,
                    label=f"{data.bordalba.motor_joints[k]} (applied)")
        for sign in (1.0, -1.0):
            ax.axhline(sign * limit, color="k", ls=":", lw=0.8,
                       label="torque limit" if sign > 0 else None)
        for i, crossing in enumerate(run.crossings):
            ax.axvline(crossing.time, color="C4", ls="--", lw=0.8,
                       label="type 2 crossing" if i == 0 else None)
        error = np.abs(run.x - run.x_desired).max()
        ax.set_title(f"{label}: {run.status}, endpoint error <= {error * 1e3:.3f} mm, "
                     f"commanded up to {np.abs(run.tau_commanded).max():.3g} N m",
                     fontsize="medium")
        ax.set_ylabel("torque [N m]")
        ax.set_ylim(-1.6 * limit, 1.6 * limit)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper right", ncol=2)
    axes[-1].set_xlabel("t [s]")
    return fig


def scene_page(data: Data, folder: Path) -> Path:
    """The scene of both runs, as ``pinfivebar tutorial`` writes it."""
    return export_scene(data.robot, folder / "scene.html", results=list(data.runs.values()),
                        labels=list(data.runs))


#: Figure name -> function drawing it (a Matplotlib figure; "scene" is a page).
FIGURES: dict[str, Callable] = {
    "joint_angles": joint_angles,
    "endpoint_path": endpoint_path,
    "gain_sweep": gain_sweep_plot,
    "workspace_tutorial": workspace_tutorial,
    "workspace_dextar": workspace_dextar,
    "replay_vs_accurate": replay_vs_accurate,
    "feedforward_errors": feedforward_errors_plot,
    "fastest_cycle_limits": fastest_cycle_limits,
    "fastest_cycle_blend": fastest_cycle_blend,
    "haptic_walls": haptic_walls,
    "haptic_z_width": haptic_z_width,
    "haptic_stiffness_map": haptic_stiffness_map,
    "curl_field_reach": curl_field_reach,
    "crossing_workspace": crossing_workspace,
    "crossing_torques": crossing_torques,
    "scene": scene_page,
}


# ------------------------------------------------------------------------ descriptions
def _number(value: float) -> float | None:
    return float(f"{value:.6g}") if math.isfinite(value) else None


def _plain(value):
    """JSON-able ``value``: numbers to 6 digits, long lists sampled, random ids dropped."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))
                if k != "uuid" and not _is_uuid(v)}
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        if len(value) > SAMPLES:
            keep = np.unique(np.linspace(0, len(value) - 1, SAMPLES).round().astype(int))
            return {"length": len(value), "sampled": [_plain(value[i]) for i in keep]}
        return [_plain(v) for v in value]
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return _number(float(value))
    return str(value)


def _is_uuid(value) -> bool:
    return isinstance(value, str) and re.fullmatch(r"[0-9a-f]{8}(-[0-9a-f]{4}){3}-[0-9a-f]{12}",
                                                   value) is not None


def _hex(colour) -> str:
    from matplotlib.colors import to_hex

    return to_hex(colour, keep_alpha=True)


def _scaler(ax) -> Callable[[np.ndarray], np.ndarray]:
    """Data (x, y) -> the panel's coordinates scaled to [0, 1] (log axes in decades).

    The span is the panel's limits, or its data's where an equal aspect moves the limits
    with the layout.
    """
    datalim = ax.get_aspect() != "auto" and ax.get_adjustable() == "datalim"
    box = ax.dataLim
    spans = []
    for axis, (lo, hi) in ((ax.xaxis, (box.x0, box.x1) if datalim else ax.get_xlim()),
                           (ax.yaxis, (box.y0, box.y1) if datalim else ax.get_ylim())):
        log = axis.get_scale() == "log"
        lo, hi = (np.log10([lo, hi]) if log else (lo, hi))
        spans.append((log, lo, (hi - lo) or 1.0))

    def scale(xy: np.ndarray) -> np.ndarray:
        xy = np.array(xy, dtype=float).reshape(-1, 2)
        for k, (log, lo, span) in enumerate(spans):
            column = xy[:, k]
            if log:
                with np.errstate(divide="ignore", invalid="ignore"):
                    column = np.where(column > 0.0, np.log10(column), np.nan)
            xy[:, k] = (column - lo) / span
        return xy

    return scale


def _describe_axes(ax) -> dict:
    from matplotlib.collections import LineCollection

    scale = _scaler(ax)
    datalim = ax.get_aspect() != "auto" and ax.get_adjustable() == "datalim"
    out = {"title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
           "scales": [ax.get_xscale(), ax.get_yscale()],
           "limits": None if datalim else [list(ax.get_xlim()), list(ax.get_ylim())],
           "lines": [], "images": [], "curves": [], "texts": [], "legend": None}
    for line in ax.lines:
        xy = np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float)
        if line.get_transform() == ax.transData:
            xy = scale(xy)
        out["lines"].append({
            "label": line.get_label() if not line.get_label().startswith("_") else "",
            "color": _hex(line.get_color()), "linestyle": line.get_linestyle(),
            "linewidth": line.get_linewidth(), "marker": str(line.get_marker()),
            "markersize": line.get_markersize(), "markerfacecolor": _hex(line.get_mfc()),
            "alpha": line.get_alpha(), "zorder": line.get_zorder(), "xy": xy})
    for image in ax.images:
        values = np.asarray(image.get_array(), dtype=float)
        blocks = [[block for block in np.array_split(row, 16, axis=1)]
                  for row in np.array_split(values, 16, axis=0)]
        clip = image.get_clip_path()
        outline = (None if clip is None else scale(ax.transData.inverted().transform(
            clip.get_fully_transformed_path().vertices)))
        out["images"].append({
            "cmap": image.get_cmap().name, "clim": list(image.get_clim()),
            "shape": list(values.shape), "extent": list(image.get_extent()),
            "mean": [[np.nanmean(b) if np.isfinite(b).any() else None for b in row]
                     for row in blocks],
            "finite": [[float(np.isfinite(b).mean()) for b in row] for row in blocks],
            "clip": outline})
    for collection in ax.collections:
        if isinstance(collection, LineCollection):
            segments = collection.get_segments()
            points = np.concatenate(segments) if segments else np.zeros((0, 2))
            out["curves"].append({
                "colors": [_hex(c) for c in collection.get_colors()],
                "linewidths": list(collection.get_linewidths()),
                "segments": len(segments), "points": scale(points)})
    for text in ax.texts:
        out["texts"].append({"text": text.get_text(), "xy": scale(getattr(text, "xy", (0, 0)))})
    legend = ax.get_legend()
    if legend is not None:
        handles = getattr(legend, "legend_handles", None) or legend.legendHandles
        out["legend"] = [{"text": text.get_text(), "handle": type(handle).__name__,
                          "color": _hex(handle.get_facecolor() if hasattr(handle, "get_hatch")
                                        else handle.get_color()),
                          "marker": str(getattr(handle, "get_marker", lambda: "")()),
                          "linestyle": str(handle.get_linestyle())}
                         for text, handle in zip(legend.get_texts(), handles, strict=True)]
    return out


def describe_figure(fig, dpi: int = DPI) -> dict:
    """The description of a Matplotlib figure (see the module's docstring)."""
    return _plain({"size_inches": list(fig.get_size_inches()), "dpi": dpi,
                   "axes": [_describe_axes(ax) for ax in fig.axes]})


def describe_scene(html: str) -> dict:
    """The description of an exported scene page: its commands, legend and framing."""
    import umsgpack

    def plain(value):
        if isinstance(value, umsgpack.Ext):  # MeshCat's typed arrays
            return np.frombuffer(value.data, dtype=np.float32 if value.type == 0x17
                                 else np.uint32).tolist()
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list):
            return [plain(v) for v in value]
        return value

    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", html).group(1))
    commands = [plain(umsgpack.unpackb(base64.b64decode(c))) for c in encoded]
    legend = re.search(r'<div id="legend">(.*?)</div>', html, re.S).group(1)
    framing = json.loads(re.search(r"var framing = (\{.*?\});", html).group(1))
    return _plain({"commands": commands, "legend": legend, "framing": framing,
                   "window": list(SCENE_SIZE)})


def _differences(stored, fresh, where: str = "") -> list[str]:
    """Where two descriptions differ beyond the tolerances (empty: they agree)."""
    if isinstance(stored, dict) and isinstance(fresh, dict):
        if stored.keys() != fresh.keys():
            return [f"{where}: keys {sorted(stored)} != {sorted(fresh)}"]
        return [d for k in fresh for d in _differences(stored[k], fresh[k], f"{where}.{k}")]
    if isinstance(stored, list) and isinstance(fresh, list):
        if len(stored) != len(fresh):
            return [f"{where}: {len(stored)} items != {len(fresh)}"]
        return [d for k, (a, b) in enumerate(zip(stored, fresh, strict=True))
                for d in _differences(a, b, f"{where}[{k}]")]
    numbers = (int, float)
    if isinstance(stored, numbers) and isinstance(fresh, numbers) \
            and not isinstance(stored, bool) and not isinstance(fresh, bool):
        same = abs(stored - fresh) <= ATOL + RTOL * abs(fresh)
    elif isinstance(stored, str) and isinstance(fresh, str):
        same = _same_text(stored, fresh)
    else:
        same = stored == fresh
    return [] if same else [f"{where}: {stored!r} != {fresh!r}"]


def _same_text(a: str, b: str) -> bool:
    """Equal texts, but for numbers in them that agree to :data:`TEXT_RTOL`."""
    number = r"-?\d+(?:\.\d+)?(?:e-?\d+)?"
    if re.split(number, a) != re.split(number, b):
        return False
    pairs = zip(re.findall(number, a), re.findall(number, b), strict=True)
    return all(abs(float(x) - float(y)) <= TEXT_RTOL * max(abs(float(x)), abs(float(y)))
               for x, y in pairs)


def stored_description(png: Path) -> dict | None:
    """The description in a PNG's text chunk, or None if it has none."""
    from PIL import Image

    with Image.open(png) as image:
        text = image.text.get(KEY)
    return None if text is None else json.loads(text)


# ----------------------------------------------------------------------------- drawing
def _screenshot(page: Path, png: Path) -> None:
    """A screenshot of ``page`` by headless Chromium (mid-reach in the animation)."""
    chromium = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                     if shutil.which(n)), None)
    if chromium is None:
        sys.exit("make_figures: drawing the scene needs Chromium (apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="make-figures-chromium-") as profile:
        proc = subprocess.Popen(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu",
             "--disable-background-networking", f"--user-data-dir={profile}",
             f"--window-size={SCENE_SIZE[0]},{SCENE_SIZE[1]}", "--virtual-time-budget=1800",
             f"--screenshot={png}", page.resolve().as_uri()],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            proc.wait(timeout=120)
        finally:
            try:  # Chromium and its helper processes, by their group id
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def draw(out: Path, data: Data) -> list[Path]:
    """Draw every figure into ``out``, each PNG with its description, atomically."""
    from PIL import Image, PngImagePlugin

    written = []
    with tempfile.TemporaryDirectory(prefix="make-figures-") as folder:
        for name, build in FIGURES.items():
            path = out / f"{name}.png"
            if name == "scene":
                page = build(data, Path(folder))
                description = describe_scene(page.read_text(encoding="utf-8"))
                shot = Path(folder) / "scene.png"
                _screenshot(page, shot)
                info = PngImagePlugin.PngInfo()
                info.add_text(KEY, json.dumps(description, separators=(",", ":")))

                def write(tmp: str, shot: Path = shot, info=info) -> None:
                    with Image.open(shot) as image:
                        image.save(tmp, format="png", pnginfo=info)
            else:
                fig = build(data)
                description = describe_figure(fig)
                metadata = {"Software": None, KEY: json.dumps(description, separators=(",", ":"))}

                def write(tmp: str, fig=fig, metadata=metadata) -> None:
                    fig.savefig(tmp, format="png", dpi=DPI, metadata=metadata)
            written.append(atomic_write(path, write))
            print(f"wrote {path}")
    return written


def check(out: Path, data: Data) -> list[str]:
    """Why the figures in ``out`` are stale (empty: all are up to date)."""
    problems = []
    expected = {f"{name}.png" for name in FIGURES}
    present = {p.name for p in out.glob("*.png")}
    problems += [f"{out / name}: not drawn by docs/make_figures.py (remove it or add it to "
                 "FIGURES)" for name in sorted(present - expected)]
    with tempfile.TemporaryDirectory(prefix="make-figures-") as folder:
        for name, build in FIGURES.items():
            png = out / f"{name}.png"
            fresh = (describe_scene(build(data, Path(folder)).read_text(encoding="utf-8"))
                     if name == "scene" else describe_figure(build(data)))
            if not png.is_file():
                problems.append(f"{png}: missing")
                continue
            stored = stored_description(png)
            if stored is None:
                problems.append(f"{png}: has no {KEY!r} description (not drawn by this script)")
                continue
            differences = _differences(stored, json.loads(json.dumps(fresh)))
            if differences:
                more = f" (and {len(differences) - 3} more)" if len(differences) > 3 else ""
                problems.append(f"{png} is stale: {'; '.join(differences[:3])}{more}")
    return problems


def main(argv: list[str] | None = None) -> int:
    """Draw the figures, or with ``--check`` report the stale ones (exit status 1)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare the figures with what the code draws now; exit 1 if stale")
    parser.add_argument("--out", type=Path, default=FIGURES_DIR, help="figures folder")
    args = parser.parse_args(argv)
    data = Data()
    if not args.check:
        draw(args.out, data)
        return 0
    problems = check(args.out, data)
    for problem in problems:
        print(problem, file=sys.stderr)
    if problems:
        print("run `python docs/make_figures.py` and commit docs/figures/", file=sys.stderr)
        return 1
    print(f"{len(FIGURES)} figures in {args.out} are up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
