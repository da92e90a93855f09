"""Workspace figures, checked in real Agg renders against the robots' known geometry.

The tutorial parallelogram (four 0.2 m links, both motors at the origin) reaches the disc
of radius 0.4 m, and nothing of it needs the other assembly mode; the DexTAR-style
five-bar has a region only the other assembly mode reaches, bounded by a type 2 curve.
These facts, not the plotting code, say what each figure must and must not show.
"""

from __future__ import annotations

import matplotlib.colors as mcolors
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from pinfivebar import FiveBarGeometry, compute_workspace
from pinfivebar.viz.workspace_plot import plot_workspace

REACH = 0.4  # [m] the tutorial's l1 + l2


def render(geometry: FiveBarGeometry, resolution: int = 201, dpi: int = 100):
    """(axes, image (rows, cols, 3) in [0, 1], data (x, y) of every pixel's centre)."""
    fig = Figure(figsize=(7, 6), dpi=dpi, layout="constrained")
    ax = plot_workspace(fig.add_subplot(), compute_workspace(geometry, resolution=resolution))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    rows, cols = image.shape[:2]
    px, py = np.meshgrid(np.arange(cols) + 0.5, rows - (np.arange(rows) + 0.5))
    data = ax.transData.inverted().transform(np.column_stack([px.ravel(), py.ravel()]))
    return ax, image, data.reshape(rows, cols, 2)


def in_axes_not_legend(ax, shape) -> np.ndarray:
    """Pixels inside the axes and outside the legend box."""
    rows, cols = shape
    px, py = np.meshgrid(np.arange(cols) + 0.5, rows - (np.arange(rows) + 0.5))
    box, legend = ax.get_window_extent(), ax.get_legend().get_window_extent()
    inside = (px > box.x0 + 2) & (px < box.x1 - 2) & (py > box.y0 + 2) & (py < box.y1 - 2)
    under = (px >= legend.x0 - 2) & (px <= legend.x1 + 2) & (py >= legend.y0 - 2) & \
            (py <= legend.y1 + 2)
    return inside & ~under


@pytest.mark.parametrize("resolution", [101, 201, 401])
def test_no_speckles_along_the_boundary(resolution):
    """Just inside r = 0.4 m every pixel is coloured; just outside, none is."""
    ax, image, data = render(FiveBarGeometry.tutorial(), resolution)
    r = np.hypot(data[..., 0], data[..., 1])
    keep = in_axes_not_legend(ax, image.shape[:2])
    white = image.min(axis=-1) > 0.97
    inner = keep & (r > REACH - 0.03) & (r < REACH - 0.006)  # clear of the boundary line
    outer = keep & (r > REACH + 0.006)
    assert inner.sum() > 1000 and outer.sum() > 1000
    assert not white[inner].any(), f"{white[inner].sum()} background pixels inside the edge"
    assert white[outer].all(), f"{(~white[outer]).sum()} coloured pixels outside the edge"


def legend_labels(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def grey_pixels(ax, image) -> int:
    """Pixels of the other assembly mode's grey, outside the legend."""
    grey = np.all(np.abs(image - image[..., :1]) < 0.01, axis=-1) & \
        (np.abs(image[..., 0] - 0.85) < 0.04)
    return int((grey & in_axes_not_legend(ax, image.shape[:2])).sum())


def purple_curves(ax) -> int:
    purple = mcolors.to_rgba("tab:purple")
    return sum(len(c.get_segments()) for c in ax.collections if isinstance(c, LineCollection)
               and np.allclose(c.get_colors()[0], purple))


def test_legend_lists_only_what_is_drawn():
    ax, image, _ = render(FiveBarGeometry.tutorial())
    assert legend_labels(ax) == ["reachable (+-, +)", "type 1 singularity", "motors"]
    assert grey_pixels(ax, image) == 0 and purple_curves(ax) == 0
    ax, image, _ = render(FiveBarGeometry.dextar())
    assert legend_labels(ax) == ["reachable (+-, +)", "other assembly mode only",
                                 "type 1 singularity", "type 2 singularity", "motors"]
    assert grey_pixels(ax, image) > 1000 and purple_curves(ax) > 0


def test_panels_of_one_figure_share_colours():
    """Two workspaces side by side: one dexterity scale, one colour per kind of curve."""
    fig = Figure(figsize=(12, 5), layout="constrained")
    grid = fig.add_gridspec(1, 2)
    axes = [plot_workspace(fig.add_subplot(grid[0, k]), compute_workspace(g, resolution=101),
                           path=np.array([[0.1, 0.2], [0.0, 0.25]]))
            for k, g in enumerate((FiveBarGeometry.tutorial(), FiveBarGeometry.dextar()))]
    maps = [[im for im in ax.images if im.get_cmap().name == "viridis"] for ax in axes]
    assert [len(m) for m in maps] == [1, 1]  # the dexterity map, once per panel
    assert all(m[0].get_clim() == (0.0, 1.0) for m in maps)
    for kind in ("type 1 singularity", "motors", "reach path (start o, goal *)"):
        colours = set()
        for ax in axes:
            handles = dict(zip(legend_labels(ax), ax.get_legend().legend_handles, strict=True))
            colours.add(mcolors.to_hex(handles[kind].get_color()))
        assert len(colours) == 1, (kind, colours)


def viridis_values(pixels: np.ndarray) -> np.ndarray:
    """Each pixel's value on the viridis map (NaN where its colour is not on the map)."""
    from matplotlib import colormaps

    table = colormaps["viridis"](np.linspace(0.0, 1.0, 256))[:, :3]
    distance = np.linalg.norm(pixels[:, None, :] - table[None, :, :], axis=-1)
    nearest = distance.argmin(axis=1)
    return np.where(distance[np.arange(len(pixels)), nearest] < 0.02, nearest / 255.0, np.nan)


@pytest.mark.parametrize("geometry", [FiveBarGeometry.tutorial(), FiveBarGeometry.dextar()],
                         ids=["tutorial", "dextar"])
@pytest.mark.slow  # seconds of runs: in the slow half (.ci/run)
def test_reachable_legend_shows_the_colours_of_the_map(geometry):
    """The legend's reachable entry shows the map's colours, from the least to the most
    dexterous cell drawn, and no colour the region does not have.

    It once showed one green patch (viridis at 0.75) for a region drawn in every colour
    of the map from dark purple to yellow.
    """
    ax, image, _ = render(geometry)
    handle = ax.get_legend().legend_handles[0]
    assert ax.get_legend().get_texts()[0].get_text() == "reachable (+-, +)"
    box = handle.get_window_extent()
    # The entry's strip: from the first rectangle's left edge, the legend's handle length.
    legend = ax.get_legend().get_window_extent()
    rows = image.shape[0]
    strip = image[int(rows - box.y1) + 1:int(rows - box.y0) - 1,
                  int(box.x0) + 1:int(legend.x0 + 0.5 * (legend.x1 - legend.x0))]
    shown = viridis_values(strip.reshape(-1, 3))
    shown = np.unique(np.round(shown[np.isfinite(shown)], 2))
    region = viridis_values(image[in_axes_not_legend(ax, image.shape[:2])])
    region = np.unique(np.round(region[np.isfinite(region)], 2))
    ws = compute_workspace(geometry, resolution=201)
    dexterity = 1.0 / ws.condition_number[ws.reachable]
    assert len(shown) >= 10, f"the entry shows {len(shown)} colours of the map: {shown}"
    assert shown.min() <= np.nanmin(dexterity) + 0.05
    assert shown.max() >= np.nanmax(dexterity) - 0.05
    missing = sorted(set(shown) - set(region))
    assert missing == [], f"colours in the legend that the region does not have: {missing}"
