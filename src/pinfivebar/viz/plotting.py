"""Matplotlib figures of simulation results, gain sweeps and motions against the limits.

Every function takes a matplotlib ``Axes``, draws on it and returns it; none calls
``plt.show()``. Angles are shown in degrees (the edge of the package), lengths in metres.

Colours name the runs, the same in every panel: the i-th label of ``results`` is drawn in
Matplotlib's colour ``C{i}`` by every function here, so panels and figures drawn from one
mapping agree; :func:`plot_gain_sweep` colours its controllers in alphabetical order
(feedback ``C0``, feedforward ``C1``), as the tutorial's mapping does. Desired values are
black when the runs share them; when their desired values differ, each run's are drawn
in its colour, and the legend says whose they are.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InvalidInputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..planning.feasibility import Feasibility
    from ..simulation.result import SimulationResult
    from ..simulation.sweep import SweepResult

__all__ = [
    "plot_endpoint_path",
    "plot_endpoint_xy",
    "plot_gain_sweep",
    "plot_joint_angles",
    "plot_limits",
]

#: Line styles of the desired motor angles, one per motor (q_L dashed, q_R dotted, ...).
DESIRED_STYLES = ("--", ":", "-.", (0, (6, 2, 1, 2, 1, 2)))
#: Desired values of two runs closer than this everywhere [rad or m] are the same curve.
_SAME_DESIRED = 1e-9
#: Markers of the further sweeps of :func:`plot_gain_sweep` (``others``), in turn.
_OTHER_STYLES = ("D:", "P:", "v:", "X:")
#: Decades shown below the smallest peak error in the error panels of
#: :func:`plot_joint_angles`, and the factor of headroom above the largest.
_ERROR_DECADES_BELOW = 2.0
_ERROR_HEADROOM = 10.0


def _colour(i: int) -> str:
    """The colour of the i-th run: Matplotlib's ``C{i}``."""
    return f"C{i % 10}"


def _motor_names(n: int) -> list[str]:
    """q_L, q_R for two motors, q_1 ... q_n otherwise."""
    return ["q_L", "q_R"] if n == 2 else [f"q_{j + 1}" for j in range(n)]


@dataclass
class _Desired:
    """Runs sharing one desired curve: their labels and indices, and the longest of them."""

    labels: list[str]
    indices: list[int]
    result: Any


def _same_desired(a: Any, b: Any, field: str) -> bool:
    """Whether two runs follow one desired curve: the same ``field`` at their common times.

    A run that stopped early (diverged) follows the curve of a full run it agrees with up
    to its end.
    """
    ta, tb = np.asarray(a.t), np.asarray(b.t)
    va, vb = np.asarray(getattr(a, field)), np.asarray(getattr(b, field))
    n = min(len(ta), len(tb))
    return (va.shape[1:] == vb.shape[1:] and n > 0
            and np.allclose(ta[:n], tb[:n], rtol=0.0, atol=_SAME_DESIRED)
            and np.allclose(va[:n], vb[:n], rtol=0.0, atol=_SAME_DESIRED, equal_nan=True))


def _desired_groups(results: Mapping[str, SimulationResult], field: str) -> list[_Desired]:
    """The runs grouped by their desired ``field`` (``q_desired``, ``x_desired``), in order.

    Two runs share a group when their desired values agree to :data:`_SAME_DESIRED` at
    every sample they share (:func:`_same_desired`); the group draws its longest run's.
    """
    groups: list[_Desired] = []
    for i, (label, res) in enumerate(results.items()):
        group = next((g for g in groups if _same_desired(g.result, res, field)), None)
        if group is None:
            groups.append(_Desired([label], [i], res))
            continue
        group.labels.append(label)
        group.indices.append(i)
        if len(res.t) > len(group.result.t):
            group.result = res
    return groups


def _desired_style(groups: list[_Desired], group: _Desired) -> tuple[str, str]:
    """Colour and legend suffix of a group's desired curve: black and "" if it is alone."""
    if len(groups) == 1:
        return "k", ""
    return _colour(group.indices[0]), f" ({', '.join(group.labels)})"


def _split(ax: Axes, nrows: int, ncols: int, height_ratios: list[float]) -> np.ndarray:
    """Divide the grid cell of ``ax`` into panels; ``ax`` becomes the top-left one.

    The other panels share its x axis, so limits set on ``ax`` apply to all.

    Raises:
        InvalidInputError: If ``ax`` does not sit in a grid (made by ``fig.add_axes``).
    """
    spec = ax.get_subplotspec()
    if spec is None:
        raise InvalidInputError(
            "this figure splits its Axes into panels and needs one made on a grid "
            "(fig.add_subplot() or plt.subplots()), not by fig.add_axes()")
    grid = spec.subgridspec(nrows, ncols, height_ratios=height_ratios)
    ax.set_subplotspec(grid[0, 0])
    panels = np.empty((nrows, ncols), dtype=object)
    for r in range(nrows):
        for c in range(ncols):
            panels[r, c] = ax if r == c == 0 else ax.figure.add_subplot(grid[r, c], sharex=ax)
    return panels


def plot_joint_angles(ax: Axes, results: Mapping[str, SimulationResult]) -> Axes:
    """Motor angles [deg] against time, one column per motor, with the error under each.

    The area of ``ax`` is divided into one column per motor. On top, the desired angle
    (black, in a line style of its own per motor: q_L dashed, q_R dotted) and each
    result's angle in its colour; under it the tracking error |q - q_desired| [deg] of
    each result against its own desired angle, on a log scale, so that an error of
    micrometres at the endpoint (thousandths of a degree) shows beside one of
    millimetres; each error curve is marked with its maximum. Results whose desired
    angles differ each have theirs drawn, in the colour of the first result that has
    them, labelled with the results it belongs to ("desired q_L (feedback)").

    Args:
        ax: Axes to divide and draw on; it becomes the top-left panel (the left motor's
            angle) and the other panels share its time axis, so ``ax.set_xlim`` applies
            to all of them.
        results: Label -> result.

    Returns:
        ``ax``.

    Raises:
        InvalidInputError: If ``results`` is empty or ``ax`` is not on a grid.
    """
    if not results:
        raise InvalidInputError("plot_joint_angles needs at least one result")
    first = next(iter(results.values()))
    n = np.asarray(first.q_desired).shape[1]
    names = _motor_names(n)
    panels = _split(ax, 2, n, [2.0, 1.0])
    groups = _desired_groups(results, "q_desired")
    peaks = []
    for j, name in enumerate(names):
        top, bottom = panels[0, j], panels[1, j]
        for i, (label, res) in enumerate(results.items()):
            top.plot(res.t, np.degrees(res.q[:, j]), color=_colour(i), lw=1.4, label=label)
            error = np.abs(np.degrees(np.asarray(res.q[:, j]) - np.asarray(res.q_desired[:, j])))
            peak = float(np.nanmax(error)) if np.isfinite(error).any() else math.nan
            peaks.append(peak)
            bottom.plot(res.t, error, color=_colour(i), lw=1.2, label=label)
            if math.isfinite(peak) and peak > 0.0:
                at = int(np.nanargmax(error))
                bottom.annotate(f"max {peak:.2g}", (res.t[at], peak), textcoords="offset points",
                                xytext=(0, 2), ha="center", va="bottom", fontsize="x-small",
                                color=_colour(i))
        # The desired angles on top of the results, so that a result lying on one still
        # shows between the dashes.
        for group in groups:
            colour, whose = _desired_style(groups, group)
            top.plot(group.result.t, np.degrees(group.result.q_desired[:, j]), color=colour,
                     ls=DESIRED_STYLES[j % len(DESIRED_STYLES)], lw=1.3, zorder=3,
                     label=f"desired {name}{whose}")
        top.set_title(f"motor {name}", fontsize="medium")
        top.set_ylabel(f"{name} [deg]")
        top.tick_params(labelbottom=False)
        bottom.set_ylabel(f"|{name} error| [deg]")
        bottom.set_xlabel("time [s]")
        for panel in (top, bottom):
            panel.grid(True, which="major", alpha=0.3)
        top.legend(fontsize="x-small", loc="best")
    positive = [p for p in peaks if math.isfinite(p) and p > 0.0]
    if positive:
        low = min(positive) / 10.0**_ERROR_DECADES_BELOW
        for bottom in panels[1]:
            bottom.set_yscale("log", nonpositive="mask")
            bottom.set_ylim(low, max(positive) * _ERROR_HEADROOM)
    return ax


def plot_endpoint_xy(ax: Axes, results: Mapping[str, SimulationResult]) -> Axes:
    """Endpoint x and y [m] against time: desired (black) and each result's (its colour).

    The desired x is dashed and the desired y dotted, each named at its end; a result's
    two curves are solid in the result's colour and follow the desired ones. Results
    whose desired paths differ each have theirs drawn, in the colour of the first result
    that has it, labelled with the results it belongs to.
    """
    for i, (label, res) in enumerate(results.items()):
        ax.plot(res.t, res.x[:, 0], color=_colour(i), lw=1.4, label=label)
        ax.plot(res.t, res.x[:, 1], color=_colour(i), lw=1.4)
    groups = _desired_groups(results, "x_desired")
    for group in groups:
        colour, whose = _desired_style(groups, group)
        desired = group.result
        for axis, (name, style) in enumerate((("x", "--"), ("y", ":"))):
            ax.plot(desired.t, desired.x_desired[:, axis], color=colour, ls=style, lw=1.3,
                    zorder=3, label=f"desired {name}{whose}")
            ax.annotate(name, (desired.t[-1], desired.x_desired[-1, axis]),
                        textcoords="offset points", xytext=(4, 0), va="center")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("endpoint position [m]")
    ax.set_title("Endpoint x and y")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_endpoint_path(ax: Axes, results: Mapping[str, SimulationResult]) -> Axes:
    """Endpoint path in the plane [m]: desired (black dashed) and each result's, equal axes.

    Results whose desired paths differ each have theirs drawn, in the colour of the first
    result that has it, labelled with the results it belongs to.
    """
    for i, (label, res) in enumerate(results.items()):
        ax.plot(res.x[:, 0], res.x[:, 1], color=_colour(i), lw=1.4, label=label)
    groups = _desired_groups(results, "x_desired")
    for group in groups:
        colour, whose = _desired_style(groups, group)
        desired = np.asarray(group.result.x_desired)
        ax.plot(desired[:, 0], desired[:, 1], color=colour, ls="--", lw=1.3, zorder=3,
                label=f"desired{whose}")
        ax.plot(*desired[0], "o", color=colour, ms=5)
        ax.annotate("start", desired[0], textcoords="offset points", xytext=(-6, 4),
                    ha="right")
        ax.plot(*desired[-1], "s", color=colour, ms=5)
        ax.annotate("goal", desired[-1], textcoords="offset points", xytext=(5, -12))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Endpoint path")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def _rate_name(period: float) -> str:
    """A controller rate in words: 0.001 s -> "1 kHz", 0.01 s -> "100 Hz"."""
    rate = 1.0 / period
    if rate >= 1000.0:
        return f"{rate / 1000.0:.3g} kHz"
    return f"{rate:.3g} Hz"


def plot_gain_sweep(ax: Axes, sweep: SweepResult, *, predicted_threshold: float | None = None,
                    simulated_threshold: float | None = None,
                    delayed: SweepResult | None = None,
                    delayed_threshold: float | None = None,
                    others: Mapping[str, SweepResult] | None = None,
                    marks: Mapping[str, float] | None = None, dt: float = 1e-3) -> Axes:
    """Maximum endpoint error [m] against K for every controller and controller rate.

    Each controller has one colour (alphabetical: feedback ``C0``, feedforward ``C1``)
    and each rate its line style: solid circles for the controller run at every
    integration step (at 1/dt: with ``dt`` = 1 ms, "1 kHz"; a sampled loop too, with a
    threshold of its own ten times higher), dashed hollow squares for a slower sampled
    loop (the circles show through them where the two coincide), dash-dotted hollow
    triangles for that loop with a one-sample delay (``delayed``), dotted hollow diamonds
    (then pluses, ...) for each further sweep of ``others``.
    A run whose status is not "ok" (diverged, or unstable: ended in a sustained
    oscillation) is crossed out, and a run whose torque was clipped at its limit in some
    samples is ringed; each kind has a legend entry when it occurs. The thresholds of
    the slower sampled loop at the start pose are vertical lines that stay visible where
    they coincide: the eigenvalue prediction a wide pale band, the simulated one a thin
    dashed black line on it, the prediction with a one-sample delay dash-dotted purple
    (drawn only beside the delayed runs it belongs to); each of ``marks`` is a grey
    dotted line.

    Args:
        ax: Axes to draw on.
        sweep: The sweep.
        predicted_threshold: K above which the sampled loop is unstable at the start
            pose, from the eigenvalues [N m/rad]; None or non-finite: not drawn.
        simulated_threshold: The same threshold found by simulation [N m/rad].
        delayed: The sampled runs of the same sweep with a one-sample control delay
            (``gain_sweep(..., control_periods=(T,), control_delay=1)``), or None.
        delayed_threshold: The predicted threshold with a one-sample control delay
            [N m/rad]; needs ``delayed``.
        others: Further sweeps of the same reach by name (another scheme, say), each
            labelled "<controller>, <name>".
        marks: Further gains to mark [N m/rad], by label.
        dt: Integration step of the sweep [s] (``gain_sweep``'s ``dt``): the rate of the
            runs with control period 0.

    Returns:
        ``ax``.

    Raises:
        InvalidInputError: If a finite ``delayed_threshold`` comes without ``delayed``,
            or ``delayed`` holds runs at a period the sweep does not sample at.
    """
    from matplotlib.lines import Line2D

    others = dict(others or {})
    if delayed_threshold is not None and math.isfinite(delayed_threshold) and delayed is None:
        raise InvalidInputError(
            "a one-sample-delay threshold needs the delayed runs it belongs to: pass "
            "delayed=gain_sweep(..., control_delay=1), or no delayed_threshold")
    periods = sorted({r.control_period for r in sweep.rows})
    sampled = [p for p in periods if p > 0.0]
    if delayed is not None:
        strays = sorted({r.control_period for r in delayed.rows} - set(sampled))
        if strays:
            raise InvalidInputError(
                f"the delayed runs have control periods {strays} s that the sweep does not "
                f"sample at (its sampled periods: {sampled} s)")
    sweeps = [sweep, *([delayed] if delayed is not None else []), *others.values()]
    colour = {name: _colour(c) for c, name in
              enumerate(sorted({r.controller for s in sweeps for r in s.rows}))}
    # (runs, their label after the controller's name given a period, marker and line)
    series: list[tuple[SweepResult, Any, str]] = [
        (sweep, lambda p: _rate_name(dt if p == 0.0 else p), "")]
    if delayed is not None:
        series.append((delayed, lambda p: f"{_rate_name(p)}, one-sample delay", "^-."))
    for k, (name, other) in enumerate(others.items()):
        series.append((other, lambda p, name=name: name, _OTHER_STYLES[k % len(_OTHER_STYLES)]))
    crossed = ringed = False
    for controller in sorted(colour):
        for runs, suffix, style in series:
            for period in sorted({r.control_period for r in runs.rows}):
                rows = runs.select(controller, period)
                if not rows:
                    continue
                fmt, ms, filled = style, 6.0, False
                if not style:  # the sweep itself: circles at every step, squares sampled
                    fmt, ms, filled = ("o-", 4.0, True) if period == 0.0 else ("s--", 6.0, False)
                gains = np.array([r.gain for r in rows])
                errs = np.array([r.max_error for r in rows])
                ax.semilogy(gains, errs, fmt, color=colour[controller], ms=ms,
                            mfc=colour[controller] if filled else "white", lw=1.3,
                            label=f"{controller}, {suffix(period)}")
                bad = np.array([r.status != "ok" for r in rows])
                clipped = np.array([r.saturated_fraction > 0.0 for r in rows])
                if bad.any():
                    ax.semilogy(gains[bad], errs[bad], "x", color=colour[controller], ms=11,
                                mew=2.2, zorder=4)
                    crossed = True
                if clipped.any():
                    ax.semilogy(gains[clipped], errs[clipped], "o", mfc="none",
                                mec=colour[controller], ms=11, mew=1.3, zorder=4)
                    ringed = True
    handles, _ = ax.get_legend_handles_labels()
    if crossed:
        handles.append(Line2D([], [], color="0.3", marker="x", ls="", ms=9, mew=2.2,
                              label="run diverged or unstable"))
    if ringed:
        handles.append(Line2D([], [], color="0.3", marker="o", mfc="none", ls="", ms=9,
                              label="torque clipped at its limit"))
    loop = f"{_rate_name(sampled[0])} loop" if len(sampled) == 1 else "sampled loop"
    lines: list[tuple[float | None, dict[str, Any], str]] = [
        (predicted_threshold, dict(color="crimson", lw=7.0, alpha=0.3, solid_capstyle="butt"),
         f"{loop} unstable above K = {{:.4f}} at the start pose (eigenvalues)"),
        (simulated_threshold, dict(color="k", ls=(0, (4, 3)), lw=1.2),
         f"{loop} threshold by simulation: K = {{:.4f}}"),
        (delayed_threshold, dict(color="purple", ls="-.", lw=1.4),
         f"{loop} with a one-sample delay: K = {{:.4f}} (eigenvalues)"),
    ]
    lines += [(value, dict(color="0.45", ls=":", lw=1.6), label.replace("{", "{{")
               .replace("}", "}}")) for label, value in (marks or {}).items()]
    for value, line_style, text in lines:
        if value is not None and math.isfinite(value):
            handles.append(ax.axvline(value, label=text.format(value), **line_style))
    ax.set_xlabel(f"K [N m/rad]  (Kp = K, Kd = {sweep.k:g} K)")
    ax.set_ylabel("max endpoint error [m]")
    ax.set_title("Gain sweep: maximum endpoint error of the reach")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(handles=handles, fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return ax


def plot_limits(ax: Axes, feasibility: Feasibility, *, title: str | None = None) -> Axes:
    """Motor torques [N m] and speeds [rad/s] a reference needs, with the limits.

    The area of ``ax`` is split into two panels sharing the time axis: the torque of each
    motor on top, its speed below, each in the motor's colour (``C0``, ``C1``, ...) with
    its limits, +/-, dashed in the same colour. The title gives the verdict (within the
    limits, or where and by how much not).

    Args:
        ax: Axes on a grid (``plt.subplots()``); it becomes the torque panel.
        feasibility: The result of :func:`pinfivebar.planning.check_feasible`.
        title: Title of the top panel; default the verdict.

    Returns:
        ``ax``.

    Raises:
        InvalidInputError: If ``feasibility`` is not a Feasibility or ``ax`` is not on
            a grid.
    """
    torque = getattr(feasibility, "torque", None)
    if torque is None or not hasattr(feasibility, "torque_limit"):
        raise InvalidInputError(
            f"plot_limits needs a planning.Feasibility (check_feasible), got "
            f"{type(feasibility).__name__}")
    top, bottom = _split(ax, 2, 1, [1.0, 1.0])[:, 0]
    t = np.asarray(feasibility.times)
    names = _motor_names(np.asarray(torque).shape[1])
    panels = ((top, np.asarray(torque), np.asarray(feasibility.torque_limit), "torque [N m]"),
              (bottom, np.asarray(feasibility.speed), np.asarray(feasibility.speed_limit),
               "speed [rad/s]"))
    for panel, values, limits, unit in panels:
        for j, name in enumerate(names):
            panel.plot(t, values[:, j], color=_colour(j), lw=1.4, label=f"motor {name}")
            if np.isfinite(limits[j]):
                for sign in (1.0, -1.0):
                    panel.axhline(sign * limits[j], color=_colour(j), ls="--", lw=1.0,
                                  label=f"limit {name}" if sign > 0 else None)
        panel.set_ylabel(unit)
        panel.grid(True, alpha=0.3)
        panel.legend(fontsize="x-small", loc="best", ncol=2)
    top.tick_params(labelbottom=False)
    bottom.set_xlabel("time [s]")
    verdict = (f"within the limits: {100 * feasibility.torque_ratio:.1f} % of torque, "
               f"{100 * feasibility.speed_ratio:.1f} % of speed" if feasibility.ok
               else f"exceeds the limits: {feasibility.worst_quantity} x "
                    f"{max(feasibility.torque_ratio, feasibility.speed_ratio):.3g}")
    top.set_title(verdict if title is None else title, fontsize="medium")
    return ax
