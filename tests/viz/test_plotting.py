"""Figures of runs and sweeps, read back from their artists and from rendered pixels.

The runs and sweeps here are built by the tests with known angles, errors and statuses,
so each check compares what the figure draws with numbers the test chose: the data of
every line, which runs are crossed out or ringed, the legend's entries, the colours of a
run in every panel, and -- in a real Agg render -- the pixels of threshold lines that
coincide.
"""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib.colors as mcolors
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pinfivebar.exceptions import InvalidInputError
from pinfivebar.simulation.sweep import SweepResult, SweepRow
from pinfivebar.viz.plotting import (
    plot_endpoint_path,
    plot_endpoint_xy,
    plot_gain_sweep,
    plot_joint_angles,
)

#: The runs' angle errors [rad]: about a degree and about a thousandth of one.
BIG, SMALL = 0.025, 2.5e-5


def fake_run(error: float, t: np.ndarray) -> SimpleNamespace:
    """A run whose motor angles are the desired ones plus ``error`` sin(pi t / T) [rad]."""
    q_desired = np.column_stack([np.radians(60.0) + t, np.radians(30.0) - 0.5 * t])
    bump = np.sin(np.pi * t / t[-1])[:, None] * np.array([error, -0.5 * error])
    x_desired = np.column_stack([0.273 - 0.1 * t, 0.273 - 0.05 * t])
    return SimpleNamespace(t=t, q=q_desired + bump, q_desired=q_desired,
                           x=x_desired + 0.2 * bump, x_desired=x_desired)


@pytest.fixture
def runs() -> dict[str, SimpleNamespace]:
    t = np.linspace(0.0, 2.0, 401)
    return {"feedback": fake_run(BIG, t), "feedforward": fake_run(SMALL, t)}


def labelled(ax) -> dict[str, object]:
    return {line.get_label(): line for line in ax.lines if not line.get_label().startswith("_")}


def test_joint_angles_panels(runs):
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = plot_joint_angles(fig.add_subplot(), runs)
    assert len(fig.axes) == 4
    top_l, top_r, err_l, err_r = fig.axes  # the angle panels, then the error panels
    assert ax is top_l
    # Every panel shares the returned axes' time axis.
    ax.set_xlim(0.5, 1.0)
    assert all(panel.get_xlim() == (0.5, 1.0) for panel in fig.axes)
    # The desired angles, in degrees, in a line style of their own per motor.
    desired = [labelled(top_l)["desired q_L"], labelled(top_r)["desired q_R"]]
    for j, line in enumerate(desired):
        np.testing.assert_allclose(line.get_ydata(), np.degrees(runs["feedback"].q_desired[:, j]))
        assert mcolors.to_hex(line.get_color()) == "#000000"
    assert desired[0].get_linestyle() != desired[1].get_linestyle()
    # Under each angle its error |q - q_d| [deg] on a log scale, in the run's colour.
    for j, (top, bottom) in enumerate(((top_l, err_l), (top_r, err_r))):
        assert bottom.get_yscale() == "log"
        for name, run in runs.items():
            want = np.degrees(np.abs(run.q[:, j] - run.q_desired[:, j]))
            line = labelled(bottom)[name]
            np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-12, atol=1e-15)
            assert line.get_color() == labelled(top)[name].get_color()


def test_joint_angle_error_of_micrometres_is_visible(runs):
    """The small run's peak error stands well above the bottom of its error panel."""
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    plot_joint_angles(fig.add_subplot(), runs)
    FigureCanvasAgg(fig).draw()
    for panel, j in ((fig.axes[2], 0), (fig.axes[3], 1)):
        peak = np.degrees(SMALL * (1.0 if j == 0 else 0.5))
        low, high = panel.get_ylim()
        assert low < peak < high
        _, height = panel.transAxes.inverted().transform(panel.transData.transform((1.0, peak)))
        assert height > 0.2, f"peak at {height:.0%} of the panel's height"
        texts = [t.get_text() for t in panel.texts]
        assert any(t == f"max {peak:.2g}" for t in texts), texts


def test_joint_angles_needs_a_grid_axes(runs):
    fig = Figure()
    with pytest.raises(InvalidInputError, match=r"needs one made on a grid"):
        plot_joint_angles(fig.add_axes((0.1, 0.1, 0.8, 0.8)), runs)
    with pytest.raises(InvalidInputError, match=r"at least one result"):
        plot_joint_angles(Figure().add_subplot(), {})


def test_a_run_has_one_colour_in_every_panel(runs):
    """Joint angles, endpoint x/y and path side by side: each run keeps its colour."""
    fig = Figure(figsize=(14, 4), layout="constrained")
    grid = fig.add_gridspec(1, 3)
    panels = [plot(fig.add_subplot(grid[0, k]), runs) for k, plot in
              enumerate((plot_joint_angles, plot_endpoint_xy, plot_endpoint_path))]
    colours = {name: set() for name in runs}
    for axes in fig.axes:
        for line in axes.lines:
            if line.get_label() in runs:
                colours[line.get_label()].add(mcolors.to_hex(line.get_color()))
    assert all(len(c) == 1 for c in colours.values()), colours
    assert colours["feedback"] != colours["feedforward"]
    # Endpoint x and y of each run share its colour, next to the desired ones in black.
    xy = panels[1]
    for name, run in runs.items():
        lines = [ln for ln in xy.lines if mcolors.to_hex(ln.get_color()) in colours[name]]
        np.testing.assert_allclose(np.sort([ln.get_ydata()[-1] for ln in lines]),
                                   np.sort(run.x[-1]))


def sweep(statuses: dict[tuple[str, float], str], saturated: set[tuple[str, float, float]]
          ) -> SweepResult:
    gains = (0.02, 0.06, 0.1, 0.12)
    rows = []
    for controller in ("feedback", "feedforward"):
        for period in (0.0, 0.01):
            for k, gain in enumerate(gains):
                status = statuses.get((controller, period, gain), "ok")
                rows.append(SweepRow(controller, gain, period, status, 1e-3, 1e-3 / (k + 1),
                                     np.nan, 0.2 if (controller, period, gain) in saturated
                                     else 0.0))
    return SweepResult(tuple(rows), 100.0)


def delayed_sweep(period: float = 0.01) -> SweepResult:
    """Sampled runs with a delay: unstable from K = 0.06, errors 2e-3 / (k + 1)."""
    rows = [SweepRow(controller, gain, period, "ok" if gain < 0.06 else "unstable", 2e-3,
                     2e-3 / (k + 1), np.nan) for controller in ("feedback", "feedforward")
            for k, gain in enumerate((0.02, 0.06, 0.1, 0.12))]
    return SweepResult(tuple(rows), 100.0)


def test_gain_sweep_names_rates_and_marks_bad_runs():
    bad = {("feedback", 0.01, 0.1): "unstable", ("feedback", 0.01, 0.12): "diverged",
           ("feedforward", 0.01, 0.12): "diverged"}
    clipped = {("feedforward", 0.01, 0.1)}
    fig = Figure(figsize=(11, 5), layout="constrained")
    ax = plot_gain_sweep(fig.add_subplot(), sweep(bad, clipped))
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts[:4] == ["feedback, 1 kHz", "feedback, 100 Hz", "feedforward, 1 kHz",
                         "feedforward, 100 Hz"]
    assert not any("continuous" in t for t in texts)
    assert "run diverged or unstable" in texts and "torque clipped at its limit" in texts
    handles = dict(zip(texts, ax.get_legend().legend_handles, strict=True))
    assert handles["run diverged or unstable"].get_marker() == "x"
    crosses = [ln for ln in ax.lines if ln.get_marker() == "x"]
    crossed = {(mcolors.to_hex(ln.get_color()), float(g)) for ln in crosses
               for g in ln.get_xdata()}
    colour = {name: mcolors.to_hex(labelled(ax)[f"{name}, 1 kHz"].get_color())
              for name in ("feedback", "feedforward")}
    assert crossed == {(colour[c], g) for c, _, g in bad}
    # One colour per controller, whatever the rate.
    for name in colour:
        assert mcolors.to_hex(labelled(ax)[f"{name}, 100 Hz"].get_color()) == colour[name]
    assert not ax.patches, "no shaded band"
    # Another integration step is another rate; no bad run, no clipped run: no entry.
    ax = plot_gain_sweep(Figure().add_subplot(), sweep({}, set()), dt=0.002)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "feedback, 500 Hz" in texts
    assert not any("diverged" in t or "clipped" in t for t in texts)


def test_coinciding_thresholds_both_show():
    """Prediction and simulation at the same K: both lines visible in the render."""
    fig = Figure(figsize=(8, 4), dpi=100, layout="constrained")
    ax = plot_gain_sweep(fig.add_subplot(), sweep({}, set()), predicted_threshold=0.08,
                         simulated_threshold=0.08, delayed=delayed_sweep(),
                         delayed_threshold=0.04)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "100 Hz loop unstable above K = 0.0800 at the start pose (eigenvalues)" in texts
    assert "100 Hz loop threshold by simulation: K = 0.0800" in texts
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    (x0, y0), (x1, y1) = ax.get_window_extent().get_points()
    rows = slice(int(image.shape[0] - y1) + 3, int(image.shape[0] - y0) - 3)
    column = int(round(ax.transData.transform((0.08, 1e-3))[0]))
    strip = image[rows, column - 6:column + 7]
    hsv = mcolors.rgb_to_hsv(strip)
    pink = (np.abs((hsv[..., 0] + 0.5) % 1.0 - 0.5) < 0.05) & (hsv[..., 1] > 0.1)
    dark = strip.max(axis=-1) < 0.3
    # Along the axes' height, the pale band shows beside the dashes and the dashes on it.
    assert pink.any(axis=1).mean() > 0.9, f"band in {pink.any(axis=1).mean():.0%} of rows"
    assert dark.any(axis=1).mean() > 0.4, f"dashes in {dark.any(axis=1).mean():.0%} of rows"


def test_a_delayed_threshold_comes_with_the_delayed_runs():
    """The one-sample-delay threshold is drawn beside the runs it belongs to, never alone.

    It once stood alone at K = 0.0455 in the tutorial's figure, by 100 Hz runs fine up
    to 0.095: a threshold of runs the figure did not show.
    """
    with pytest.raises(InvalidInputError, match=r"^a one-sample-delay threshold needs the "
                       r"delayed runs it belongs to: pass delayed=gain_sweep\(\.\.\., "
                       r"control_delay=1\), or no delayed_threshold$"):
        plot_gain_sweep(Figure().add_subplot(), sweep({}, set()), delayed_threshold=0.04)
    with pytest.raises(InvalidInputError, match=r"control periods \[0\.02\] s that the sweep "
                       r"does not sample at \(its sampled periods: \[0\.01\] s\)"):
        plot_gain_sweep(Figure().add_subplot(), sweep({}, set()), delayed=delayed_sweep(0.02))
    runs = delayed_sweep()
    ax = plot_gain_sweep(Figure(figsize=(11, 5)).add_subplot(), sweep({}, set()),
                         delayed=runs, delayed_threshold=0.04)
    lines = labelled(ax)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts[:6] == ["feedback, 1 kHz", "feedback, 100 Hz", "feedback, 100 Hz, one-sample delay",
                         "feedforward, 1 kHz", "feedforward, 100 Hz",
                         "feedforward, 100 Hz, one-sample delay"]
    assert "100 Hz loop with a one-sample delay: K = 0.0400 (eigenvalues)" in texts
    for name in ("feedback", "feedforward"):
        line = lines[f"{name}, 100 Hz, one-sample delay"]
        want = runs.select(name, 0.01)
        np.testing.assert_array_equal(line.get_xdata(), [r.gain for r in want])
        np.testing.assert_array_equal(line.get_ydata(), [r.max_error for r in want])
        assert line.get_color() == lines[f"{name}, 1 kHz"].get_color()
    # The delayed runs from K = 0.06 on are unstable: crossed out in their colour.
    crossed = {(mcolors.to_hex(ln.get_color()), float(g), float(e)) for ln in ax.lines
               if ln.get_marker() == "x" for g, e in zip(ln.get_xdata(), ln.get_ydata())}
    for name in ("feedback", "feedforward"):
        colour = mcolors.to_hex(lines[f"{name}, 1 kHz"].get_color())
        assert {(colour, r.gain, r.max_error) for r in runs.select(name, 0.01)
                if r.status != "ok"} <= crossed


def test_gain_sweep_draws_other_sweeps_and_marks():
    """A further sweep by name, in its controller's colour, and a marked gain."""
    other = SweepResult((SweepRow("feedback", 0.02, 0.01, "ok", 1e-3, 3e-3, np.nan),
                         SweepRow("feedback", 0.06, 0.01, "diverged", 1e-2, 0.2, 1.0)), 100.0)
    ax = plot_gain_sweep(Figure(figsize=(11, 5)).add_subplot(), sweep({}, set()),
                         others={"replayed {scheme}": other}, marks={"seen at K = 0.06": 0.06})
    lines = labelled(ax)
    line = lines["feedback, replayed {scheme}"]
    np.testing.assert_array_equal(line.get_xdata(), [0.02, 0.06])
    np.testing.assert_array_equal(line.get_ydata(), [3e-3, 0.2])
    assert line.get_color() == lines["feedback, 1 kHz"].get_color()
    assert not any(label.startswith("feedforward, replayed") for label in lines)
    mark = lines["seen at K = 0.06"]
    assert list(mark.get_xdata()) == [0.06, 0.06]
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "run diverged or unstable" in texts and "seen at K = 0.06" in texts


def test_joint_angles_draw_each_runs_desired_angles(runs):
    """Runs with different desired angles each show theirs, named; the same, one curve.

    The figure once drew only the first run's desired angle, so a second run following
    another reference looked off its own.
    """
    t = np.linspace(0.0, 2.0, 401)
    other = fake_run(BIG, t)
    other.q_desired = other.q_desired + np.radians(5.0)
    other.q = other.q + np.radians(5.0)
    ax = plot_joint_angles(Figure(figsize=(8, 5)).add_subplot(),
                           {"feedback": runs["feedback"], "shifted": other,
                            "feedforward": runs["feedforward"]})
    top_l, top_r = ax.figure.axes[:2]
    for j, (top, name) in enumerate(((top_l, "q_L"), (top_r, "q_R"))):
        lines = labelled(top)
        desired = {label: line for label, line in lines.items() if label.startswith("desired")}
        assert set(desired) == {f"desired {name} (feedback, feedforward)",
                                f"desired {name} (shifted)"}
        np.testing.assert_allclose(desired[f"desired {name} (shifted)"].get_ydata(),
                                   np.degrees(other.q_desired[:, j]))
        np.testing.assert_allclose(desired[f"desired {name} (feedback, feedforward)"].get_ydata(),
                                   np.degrees(runs["feedback"].q_desired[:, j]))
        # Each desired curve in the colour of its first run.
        assert desired[f"desired {name} (shifted)"].get_color() == lines["shifted"].get_color()
        assert desired[f"desired {name} (feedback, feedforward)"].get_color() == \
            lines["feedback"].get_color()
        texts = [t.get_text() for t in top.get_legend().get_texts()]
        assert f"desired {name} (shifted)" in texts
    # The same desired angles for every run: one black curve, "desired q_L".
    ax = plot_joint_angles(Figure(figsize=(8, 5)).add_subplot(), runs)
    desired = [line for label, line in labelled(ax).items() if label.startswith("desired")]
    assert [line.get_label() for line in desired] == ["desired q_L"]
    assert mcolors.to_hex(desired[0].get_color()) == "#000000"


def test_endpoint_figures_draw_each_runs_desired_path(runs):
    """The endpoint figures follow the same rule for the desired path."""
    t = np.linspace(0.0, 2.0, 401)
    other = fake_run(BIG, t)
    other.x_desired = other.x_desired + 0.01
    results = {"feedback": runs["feedback"], "shifted": other}
    path = plot_endpoint_path(Figure().add_subplot(), results)
    desired = {label: line for label, line in labelled(path).items()
               if label.startswith("desired")}
    assert set(desired) == {"desired (feedback)", "desired (shifted)"}
    np.testing.assert_allclose(desired["desired (shifted)"].get_xydata(), other.x_desired)
    xy = plot_endpoint_xy(Figure().add_subplot(), results)
    assert {label for label in labelled(xy) if label.startswith("desired")} == {
        "desired x (feedback)", "desired y (feedback)", "desired x (shifted)",
        "desired y (shifted)"}
    same = plot_endpoint_path(Figure().add_subplot(), runs)
    assert [label for label in labelled(same) if label.startswith("desired")] == ["desired"]


def test_a_run_that_stopped_early_shares_the_desired_curve(runs):
    """A run cut short on the same reference (a diverged one) adds no desired curve."""
    short = fake_run(BIG, np.linspace(0.0, 2.0, 401))
    for name in ("t", "q", "q_desired", "x", "x_desired"):
        setattr(short, name, getattr(short, name)[:150])
    ax = plot_joint_angles(Figure(figsize=(8, 5)).add_subplot(),
                           {"stopped": short, "feedback": runs["feedback"]})
    desired = [line for label, line in labelled(ax).items() if label.startswith("desired")]
    assert [line.get_label() for line in desired] == ["desired q_L"]
    assert len(desired[0].get_xdata()) == 401  # the full run's, not the first one's
