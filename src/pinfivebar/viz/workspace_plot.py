"""Plots of a five-bar's workspace: dexterity map, singularity curves and a path.

The workspace itself is computed by :func:`pinfivebar.model.workspace.compute_workspace`;
this module only draws it. Matplotlib is imported lazily: :func:`plot_workspace` takes an
``Axes`` and returns it and never calls ``pyplot.show()``, and
:func:`save_workspace_figure` draws on a bare :class:`matplotlib.figure.Figure` (Agg
canvas) so it works headless.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write, check_destination
from ..exceptions import InvalidInputError, OutputPathError
from ..model.geometry import FiveBarGeometry
from ..model.modes import check_assembly_mode
from ..model.workspace import Workspace, compute_workspace

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.path import Path as MplPath

    from ..robot import Robot

__all__ = ["plot_workspace", "save_example_figures", "save_workspace_figure"]


def plot_workspace(ax: Axes, workspace: Workspace, *, path: np.ndarray | None = None,
                   colorbar: bool = True, title: str | None = None) -> Axes:
    """Draw a workspace: dexterity map, singularity curves, motors and an optional path.

    The reachable region is coloured by the inverse condition number ``1/kappa(J)``
    (1 = isotropic, 0 = singular) on a fixed scale from 0 to 1, so that panels of one
    figure compare; the part of the working mode's region reached only in the other
    assembly mode is grey. Type 1 curves (a leg stretched or folded) are solid red, type
    2 curves (distal links aligned) dashed purple. Each coloured region is clipped to its
    boundary curve (its grid cells extended under the curve), so no background shows
    between a region and the curve drawn on its edge. The legend lists only what is
    drawn, in the colours drawn: the reachable region's entry is a strip of the colour map
    from the least to the most dexterous cell of the region.

    Args:
        ax: Matplotlib axes to draw on.
        workspace: From :func:`compute_workspace`.
        path: Optional endpoint path [m], shape (N, 2), drawn on top.
        colorbar: Add a colour bar for the dexterity map.
        title: Axes title; None writes the modes.

    Returns:
        The same axes.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    ws = workspace
    extent = (ws.x[0] - 0.5 * (ws.x[1] - ws.x[0]), ws.x[-1] + 0.5 * (ws.x[1] - ws.x[0]),
              ws.y[0] - 0.5 * (ws.y[1] - ws.y[0]), ws.y[-1] + 0.5 * (ws.y[1] - ws.y[0]))
    sigma = check_assembly_mode(ws.assembly_mode)
    margin = np.asarray(ws.serial_margin, dtype=float)
    legs_meet = np.isfinite(ws.type2)  # the type 2 measure exists where both legs reach
    other = ws.working_reachable & ~ws.reachable
    with np.errstate(divide="ignore"):
        dexterity = 1.0 / ws.condition_number
    handles: list[Artist] = []
    handler_map: dict[Artist, Any] = {}
    image = None
    # Each region: its cells, their values, the sign of the type 2 measure on its side.
    regions = ((ws.reachable, dexterity, sigma, "viridis", 1.0),
               (other, np.where(other, 1.0, np.nan), -sigma, "Greys", 4.0))
    for k, (inside, values, sign, cmap, vmax) in enumerate(regions):
        if not inside.any():
            continue
        drawn = ax.imshow(_extended(values), origin="lower", extent=extent, cmap=cmap,
                          vmin=0.0, vmax=vmax, interpolation="nearest", zorder=1)
        # Positive inside the region, zero on its type 1 and type 2 curves.
        field = np.where(legs_meet, np.minimum(margin, sign * ws.type2), margin)
        drawn.set_clip_path(_region_path(ws.x, ws.y, field), ax.transData)
        if k == 0:
            image = drawn
            shown = values[inside & np.isfinite(values)]
            entry, strip = _colour_map_entry(
                drawn, float(np.min(shown)), float(np.max(shown)),
                f"reachable ({ws.working_mode}, {ws.assembly_mode})")
            handles.append(entry)
            handler_map[entry] = strip
        else:
            handles.append(Patch(color=drawn.cmap(1.0 / vmax),
                                 label="other assembly mode only"))
    if colorbar and image is not None:
        ax.figure.colorbar(image, ax=ax, label=r"inverse condition number $1/\kappa(J)$")
    curves: tuple[tuple[np.ndarray, dict[str, Any], str, dict[str, Any]], ...] = (
        (margin, dict(colors="tab:red", linestyles="solid"), "type 1 singularity",
         dict(color="tab:red")),
        (np.ma.masked_invalid(ws.type2), dict(colors="tab:purple", linestyles="--"),
         "type 2 singularity", dict(color="tab:purple", ls="--")))
    for field, style, label, handle in curves:
        segments = _zero_curves(ws.x, ws.y, field)
        if segments:
            ax.add_collection(LineCollection(segments, linewidths=1.5, zorder=2, **style))
            handles.append(Line2D([], [], label=label, **handle))
    motors = np.array(ws.motors)
    ax.plot(motors[:, 0], motors[:, 1], "ks", markersize=5, zorder=3)
    handles.append(Line2D([], [], color="k", marker="s", ls="", label="motors"))
    if path is not None:
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 2:
            raise InvalidInputError(f"path must have shape (N, 2), got {path.shape}")
        ax.plot(path[:, 0], path[:, 1], color="tab:orange", linewidth=2.0, zorder=4)
        ax.plot(*path[0], "o", color="tab:orange", zorder=4)
        ax.plot(*path[-1], "*", color="tab:orange", markersize=10, zorder=4)
        handles.append(Line2D([], [], color="tab:orange", marker="o",
                              label="reach path (start o, goal *)"))
    ax.legend(handles=handles, handler_map=handler_map, loc="lower left", fontsize="small",
              framealpha=0.9)
    ax.set_xlim(ws.x[0], ws.x[-1])
    ax.set_ylim(ws.y[0], ws.y[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title if title is not None else
                 f"workspace, working mode {ws.working_mode!r}, assembly mode "
                 f"{ws.assembly_mode!r}")
    return ax


def _colour_map_entry(image: Any, low: float, high: float, label: str,
                      steps: int = 24) -> tuple[Artist, Any]:
    """A legend entry showing an image's colours from ``low`` to ``high``: (handle, handler).

    The handle is a patch in the colour of the middle value (what a reader of the legend's
    handles sees); the handler draws the entry as ``steps`` abutting rectangles, the image's
    colour map at values evenly spaced from ``low`` to ``high``.
    """
    from matplotlib.legend_handler import HandlerBase
    from matplotlib.patches import Patch, Rectangle

    colours = [image.cmap(image.norm(v)) for v in np.linspace(low, high, steps)]

    class _Strip(HandlerBase):
        def create_artists(self, legend, orig_handle, xdescent, ydescent, width, height,
                           fontsize, trans):  # noqa: D102 (matplotlib's hook)
            step = width / steps
            return [Rectangle((-xdescent + i * step, -ydescent), step, height, facecolor=c,
                              edgecolor="none", transform=trans) for i, c in enumerate(colours)]

    handle = Patch(color=image.cmap(image.norm(0.5 * (low + high))), label=label)
    return handle, _Strip()


def _extended(values: np.ndarray, cells: int = 2) -> np.ndarray:
    """``values`` with its NaN cells next to finite ones filled, ``cells`` layers deep.

    A filled cell takes the mean of its finite 4-neighbours. The region is then clipped
    to its boundary curve, which runs between the last cell inside and the first outside:
    the extension puts colour under all of that gap.
    """
    out = np.array(values, dtype=float)
    for _ in range(cells):
        padded = np.pad(out, 1, constant_values=np.nan)
        near = np.stack([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2],
                         padded[1:-1, 2:]])
        count = np.isfinite(near).sum(axis=0)
        with np.errstate(invalid="ignore"):
            mean = np.nansum(near, axis=0) / count
        fill = np.isnan(out) & (count > 0)
        out[fill] = mean[fill]
    return out


def _region_path(x: np.ndarray, y: np.ndarray, field: np.ndarray) -> MplPath:
    """The region ``field > 0`` as one path (holes included).

    From contourpy's marching squares: its edge is the field's zero curve, interpolated
    between grid points.
    """
    import contourpy
    from matplotlib.path import Path as MplPath

    finite = np.where(np.isfinite(field), field, -1.0)
    generator = contourpy.contour_generator(x, y, finite, fill_type="OuterCode")
    filled = generator.filled(0.0, max(1.0, float(finite.max())) * 2.0)
    points = [np.asarray(p) for p in filled[0] if p is not None]
    codes = [np.asarray(c) for c in filled[1] if c is not None]
    if not points:
        return MplPath(np.zeros((1, 2)))
    return MplPath(np.concatenate(points), np.concatenate(codes))


def _zero_curves(x: np.ndarray, y: np.ndarray, field: np.ndarray) -> list[np.ndarray]:
    """The zero curves of ``field`` on the grid, as polylines [m] of two points or more.

    NaN or masked cells are left out.
    """
    import contourpy

    lines = contourpy.contour_generator(x, y, field, line_type="Separate").lines(0.0)
    return [np.asarray(line) for line in lines if len(line) >= 2]


def save_workspace_figure(source: Robot | FiveBarGeometry, path: str | os.PathLike, *,
                          reach: np.ndarray | None = None, title: str | None = None,
                          resolution: int = 401, dpi: int = 120) -> Path:
    """Compute a workspace and save its plot as an image (headless, written atomically).

    Args:
        source: A five-bar robot or geometry (in its modes; ``"+-"``, ``"+"`` for a
            geometry).
        path: Image file (``.png``, ``.svg``, ...).
        reach: Optional endpoint path [m], shape (N, 2), drawn on top.
        title: Figure title.
        resolution: Grid points along the longer side.
        dpi: Resolution of a raster image [dots per inch].

    Returns:
        The image path.

    Raises:
        OutputPathError: If the extension is not an image format Matplotlib writes (the
            message lists them), or the destination is a directory, a device, a FIFO or
            a socket, or lies under a regular file.
        MemoryLimitError: If the workspace grid would not fit in memory.
    """
    from matplotlib.figure import Figure

    fmt = _image_format(path)
    check_destination(path)  # before the work, not after it
    workspace = compute_workspace(source, resolution=resolution)
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    plot_workspace(fig.add_subplot(), workspace, path=reach, title=title)
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi))


def _image_format(path: str | os.PathLike) -> str:
    """The Matplotlib image format named by a file's extension (``"png"`` if it has none).

    Raises:
        OutputPathError: If ``path`` is not a path, or Matplotlib cannot write its
            extension (the valid ones are listed).
    """
    from matplotlib.backend_bases import FigureCanvasBase

    if not isinstance(path, str | os.PathLike):
        raise OutputPathError(
            f"an image path must be a file path (str or os.PathLike), got {path!r}", path)
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    valid = sorted(FigureCanvasBase.get_supported_filetypes())
    if fmt not in valid:
        raise OutputPathError(
            f"cannot write an image to {os.fspath(path)}: unknown extension {'.' + fmt!r}; "
            f"valid: {', '.join('.' + v for v in valid)}", path)
    return fmt


def save_example_figures(directory: str | os.PathLike) -> tuple[Path, Path]:
    """Save the workspace figures of the tutorial robot and of the DexTAR-style five-bar.

    The tutorial figure carries the tutorial's reach, (0.273, 0.273) m to
    (0.073, 0.173) m.

    Args:
        directory: Destination folder; files ``workspace_tutorial.png`` and
            ``workspace_dextar.png``.

    Returns:
        The two image paths.
    """
    out = Path(directory)
    reach = np.array([0.273, 0.273]) + np.linspace(0.0, 1.0, 50)[:, None] * np.array([-0.2, -0.1])
    tutorial = save_workspace_figure(
        FiveBarGeometry.tutorial(), out / "workspace_tutorial.png", reach=reach,
        title="tutorial parallelogram (l = 0.2 m) and its reach")
    dextar = save_workspace_figure(
        FiveBarGeometry.dextar(), out / "workspace_dextar.png",
        title="DexTAR-style five-bar (motors 0.118 m apart, 0.2 m links)")
    return tutorial, dextar
