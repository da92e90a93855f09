"""Reachable workspace of a five-bar on a grid, its singularity curves and plots.

The grid is evaluated with the closed-form geometry of the two legs (vectorised numpy,
no Pinocchio call per point): at an endpoint ``P`` leg ``k`` reaches when
``|l_1 - l_2| < |P - A_k| < l_1 + l_2``, its elbow follows from the triangle
``(A_k, E_k, P)`` and the leg's working-mode sign, and ``P`` belongs to the robot's
workspace when, with those elbows, it lies on the side of the elbow line given by the
assembly mode. The measures are those of :mod:`pinfivebar.singularities`.

Plotting imports matplotlib lazily, takes an ``Axes`` and returns it, and never calls
``pyplot.show()``; :func:`save_workspace_figure` draws on a bare
:class:`matplotlib.figure.Figure` (Agg canvas) so it works headless.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._validation import as_vector
from .exceptions import InvalidInputError
from .geometry import FiveBarGeometry
from .modes import check_assembly_mode, check_working_mode

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .robot import Robot

__all__ = ["Workspace", "compute_workspace", "plot_workspace", "save_example_figures",
           "save_workspace_figure"]


@dataclass(frozen=True)
class Workspace:
    """A five-bar's workspace in one working and assembly mode, sampled on a grid.

    Arrays are indexed ``[iy, ix]`` (rows along y), like ``numpy.meshgrid(x, y)``.

    Attributes:
        x: Grid abscissae [m], shape (nx,).
        y: Grid ordinates [m], shape (ny,).
        reachable: True where the endpoint is reachable in this working *and* assembly
            mode, shape (ny, nx).
        boundary: Reachable cells with a non-reachable 4-neighbour (or on the grid's
            edge), shape (ny, nx).
        working_reachable: True where both legs reach (either assembly mode).
        type1: Type 1 measure ``min(|s_L|, |s_R|)`` (NaN where a leg cannot reach).
        type2: Type 2 measure with this working mode's elbows (NaN where a leg cannot
            reach); its sign is the assembly mode reached.
        serial_margin: ``min_k sin^2(elbow angle_k)`` extended smoothly outside the legs'
            annuli (negative there): its zero contour is the type 1 singularity curves.
        condition_number: Condition number of the endpoint Jacobian (NaN outside
            ``reachable``, ``inf`` where singular).
        working_mode: Working mode of the legs (see :mod:`pinfivebar.modes`).
        assembly_mode: Assembly mode.
        motors: Motor axis positions ``((x_L, y_L), (x_R, y_R))`` [m].
    """

    x: np.ndarray
    y: np.ndarray
    reachable: np.ndarray
    boundary: np.ndarray
    working_reachable: np.ndarray
    type1: np.ndarray
    type2: np.ndarray
    serial_margin: np.ndarray
    condition_number: np.ndarray
    working_mode: str
    assembly_mode: str
    motors: tuple[tuple[float, float], tuple[float, float]]

    @property
    def cell_area(self) -> float:
        """Area of one grid cell [m^2]."""
        return float((self.x[1] - self.x[0]) * (self.y[1] - self.y[0]))

    @property
    def area(self) -> float:
        """Reachable area estimated from the grid [m^2]."""
        return float(np.count_nonzero(self.reachable)) * self.cell_area


@dataclass(frozen=True)
class _PlanarLeg:
    motor: tuple[float, float]  # motor axis (x, y) [m]
    proximal: float  # [m]
    distal: float  # [m]


def _planar_legs(source: Robot | FiveBarGeometry) -> tuple[_PlanarLeg, _PlanarLeg]:
    if isinstance(source, FiveBarGeometry):
        (al, ar) = source.motor_positions
        return (_PlanarLeg(al, source.proximal_left.length, source.distal_left.length),
                _PlanarLeg(ar, source.proximal_right.length, source.distal_right.length))
    if not getattr(source, "is_closed", False):
        raise InvalidInputError(
            f"a workspace needs a FiveBarGeometry or a five-bar Robot, got {source!r}")
    legs = source._legs  # noqa: SLF001 - planar leg parameters read by the Robot
    return tuple(_PlanarLeg((float(leg.motor[0]), float(leg.motor[1])), leg.proximal, leg.distal)
                 for leg in legs)  # type: ignore[return-value]


def _leg_solution(leg: _PlanarLeg, sign: float, px: np.ndarray, py: np.ndarray
                  ) -> dict[str, np.ndarray]:
    """Closed-form leg at endpoints (px, py): reach, proximal angle, elbow, sine, margin."""
    l1, l2 = leg.proximal, leg.distal
    dx, dy = px - leg.motor[0], py - leg.motor[1]
    rho2 = dx * dx + dy * dy
    rho = np.sqrt(rho2)
    reach = (rho > abs(l1 - l2)) & (rho < l1 + l2)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_c = np.clip((l1 * l1 + rho2 - l2 * l2) / (2.0 * l1 * rho), -1.0, 1.0)
    theta = np.arctan2(dy, dx) + sign * np.arccos(cos_c)
    ex = leg.motor[0] + l1 * np.cos(theta)
    ey = leg.motor[1] + l1 * np.sin(theta)
    # s = (P - A) x (E - A) / (l1 l2): the sine of the elbow angle, signed as the mode.
    s = (dx * (ey - leg.motor[1]) - dy * (ex - leg.motor[0])) / (l1 * l2)
    # 16 area^2 of the triangle (A, E, P) = ((l1+l2)^2 - rho^2)(rho^2 - (l1-l2)^2)
    margin = ((l1 + l2) ** 2 - rho2) * (rho2 - (l1 - l2) ** 2) / (4.0 * l1 * l1 * l2 * l2)
    return {"reach": reach, "theta": theta, "ex": ex, "ey": ey, "s": s, "margin": margin}


def _five_bar_solution(legs: tuple[_PlanarLeg, _PlanarLeg], working_mode: str,
                       px: np.ndarray, py: np.ndarray) -> dict[str, Any]:
    """Closed-form inverse kinematics and measures of both legs at endpoints (px, py)."""
    signs = check_working_mode(working_mode)
    left, right = (_leg_solution(leg, s, px, py) for leg, s in zip(legs, signs, strict=True))
    reach = left["reach"] & right["reach"]
    dlx, dly = px - left["ex"], py - left["ey"]
    drx, dry = px - right["ex"], py - right["ey"]
    det_a = dlx * dry - dly * drx  # (P - E_L) x (P - E_R)
    type2 = det_a / (legs[0].distal * legs[1].distal)
    # J_theta = A_x^-1 diag(b), b_k = (E_k - A_k) x (P - E_k)
    b = [(leg_sol["ex"] - leg.motor[0]) * (py - leg_sol["ey"])
         - (leg_sol["ey"] - leg.motor[1]) * (px - leg_sol["ex"])
         for leg, leg_sol in zip(legs, (left, right), strict=True)]
    with np.errstate(divide="ignore", invalid="ignore"):
        j11, j12 = dry * b[0] / det_a, -dly * b[1] / det_a
        j21, j22 = -drx * b[0] / det_a, dlx * b[1] / det_a
        fro2 = j11**2 + j12**2 + j21**2 + j22**2
        det_j = np.abs(j11 * j22 - j12 * j21)
        cond = (fro2 + np.sqrt(np.maximum(fro2**2 - 4.0 * det_j**2, 0.0))) / (2.0 * det_j)
    cond = np.where(np.isfinite(cond), cond, np.inf)
    return {"reach": reach, "left": left, "right": right,
            "type1": np.minimum(np.abs(left["s"]), np.abs(right["s"])),
            "type2": type2, "condition_number": cond,
            "serial_margin": np.minimum(left["margin"], right["margin"])}


def _default_bounds(legs: tuple[_PlanarLeg, _PlanarLeg]) -> tuple[float, float, float, float]:
    reach = [leg.proximal + leg.distal for leg in legs]
    xs = [leg.motor[0] - r for leg, r in zip(legs, reach, strict=True)]
    xs += [leg.motor[0] + r for leg, r in zip(legs, reach, strict=True)]
    ys = [leg.motor[1] - r for leg, r in zip(legs, reach, strict=True)]
    ys += [leg.motor[1] + r for leg, r in zip(legs, reach, strict=True)]
    pad = 0.03 * (max(xs) - min(xs))
    return min(xs) - pad, max(xs) + pad, min(ys) - pad, max(ys) + pad


def compute_workspace(
    source: Robot | FiveBarGeometry,
    *,
    working_mode: str | None = None,
    assembly_mode: str | None = None,
    resolution: int = 301,
    bounds: tuple[float, float, float, float] | None = None,
) -> Workspace:
    """Sample the reachable workspace and the singularity measures on a grid.

    Args:
        source: A five-bar robot (its legs are read from its Pinocchio model) or a
            geometry.
        working_mode: Elbow signs; None uses the robot's (``"+-"`` for a geometry).
        assembly_mode: Side of the elbow line; None uses the robot's (``"+"`` for a
            geometry).
        resolution: Number of grid points along the longer side of ``bounds`` (>= 3).
        bounds: ``(x_min, x_max, y_min, y_max)`` [m]; None covers both legs' reach.

    Returns:
        The workspace (see :class:`Workspace`).

    Raises:
        InvalidInputError: On an unknown mode, a bad resolution or bounds, or a source
            that is not a five-bar.
    """
    legs = _planar_legs(source)
    if working_mode is None:
        working_mode = getattr(source, "working_mode", "+-")
    if assembly_mode is None:
        assembly_mode = getattr(source, "assembly_mode", "+")
    check_working_mode(working_mode)
    sigma = check_assembly_mode(assembly_mode)
    if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer) \
            or resolution < 3:
        raise InvalidInputError(f"resolution must be an integer >= 3, got {resolution!r}")
    if bounds is None:
        bounds = _default_bounds(legs)
    x0, x1, y0, y1 = as_vector(bounds, 4, "bounds (x_min, x_max, y_min, y_max) [m]")
    if not (x1 > x0 and y1 > y0):
        raise InvalidInputError(
            f"bounds must satisfy x_min < x_max and y_min < y_max, got {list(bounds)}")
    step = max(x1 - x0, y1 - y0) / (resolution - 1)
    x = np.linspace(x0, x1, max(3, round((x1 - x0) / step) + 1))
    y = np.linspace(y0, y1, max(3, round((y1 - y0) / step) + 1))
    px, py = np.meshgrid(x, y)
    sol = _five_bar_solution(legs, working_mode, px, py)
    working = sol["reach"]
    reachable = working & (sigma * sol["type2"] > 0.0)
    padded = np.pad(reachable, 1, constant_values=False)
    interior = (padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:])
    nan = np.nan
    return Workspace(
        x=x, y=y, reachable=reachable, boundary=reachable & ~interior,
        working_reachable=working,
        type1=np.where(working, sol["type1"], nan),
        type2=np.where(working, sol["type2"], nan),
        serial_margin=sol["serial_margin"],
        condition_number=np.where(reachable, sol["condition_number"], nan),
        working_mode=working_mode, assembly_mode=assembly_mode,
        motors=(legs[0].motor, legs[1].motor),
    )


def plot_workspace(ax: Axes, workspace: Workspace, *, path: np.ndarray | None = None,
                   colorbar: bool = True, title: str | None = None) -> Axes:
    """Draw a workspace: dexterity map, singularity curves, motors and an optional path.

    The reachable region is coloured by the inverse condition number ``1/kappa(J)``
    (1 = isotropic, 0 = singular); the part of the working mode's region reached only
    in the other assembly mode is grey. Type 1 curves (a leg stretched or folded) are
    solid red, type 2 curves (distal links aligned) dashed purple.

    Args:
        ax: Matplotlib axes to draw on.
        workspace: From :func:`compute_workspace`.
        path: Optional endpoint path [m], shape (N, 2), drawn on top.
        colorbar: Add a colour bar for the dexterity map.
        title: Axes title; None writes the modes.

    Returns:
        The same axes.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    ws = workspace
    extent = (ws.x[0], ws.x[-1], ws.y[0], ws.y[-1])
    other = ws.working_reachable & ~ws.reachable
    ax.imshow(np.where(other, 1.0, np.nan), origin="lower", extent=extent, cmap="Greys",
              vmin=0.0, vmax=4.0, interpolation="nearest")
    with np.errstate(divide="ignore"):
        dexterity = 1.0 / ws.condition_number
    image = ax.imshow(dexterity, origin="lower", extent=extent, cmap="viridis", vmin=0.0,
                      vmax=1.0, interpolation="nearest")
    if colorbar:
        ax.figure.colorbar(image, ax=ax, label=r"inverse condition number $1/\kappa(J)$")
    px, py = np.meshgrid(ws.x, ws.y)
    margin = ws.serial_margin
    if np.nanmin(margin) < 0.0 < np.nanmax(margin):
        ax.contour(px, py, margin, levels=[0.0], colors="tab:red", linewidths=1.5)
    type2 = np.ma.masked_invalid(ws.type2)
    if type2.count() and type2.min() < 0.0 < type2.max():
        ax.contour(px, py, type2, levels=[0.0], colors="tab:purple", linewidths=1.5,
                   linestyles="--")
    motors = np.array(ws.motors)
    ax.plot(motors[:, 0], motors[:, 1], "ks", markersize=5)
    handles = [Patch(color=image.cmap(0.75), label=f"reachable ({ws.working_mode}, "
                                                      f"{ws.assembly_mode})"),
               Patch(color="0.85", label="other assembly mode only"),
               Line2D([], [], color="tab:red", label="type 1 singularity"),
               Line2D([], [], color="tab:purple", ls="--", label="type 2 singularity"),
               Line2D([], [], color="k", marker="s", ls="", label="motors")]
    if path is not None:
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 2:
            raise InvalidInputError(f"path must have shape (N, 2), got {path.shape}")
        ax.plot(path[:, 0], path[:, 1], color="tab:orange", linewidth=2.0)
        ax.plot(*path[0], "o", color="tab:orange")
        ax.plot(*path[-1], "*", color="tab:orange", markersize=10)
        handles.append(Line2D([], [], color="tab:orange", marker="o", label="reach path"))
    ax.legend(handles=handles, loc="lower left", fontsize="small", framealpha=0.9)
    ax.set_xlim(ws.x[0], ws.x[-1])
    ax.set_ylim(ws.y[0], ws.y[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title if title is not None else
                 f"workspace, working mode {ws.working_mode!r}, assembly mode "
                 f"{ws.assembly_mode!r}")
    return ax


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
    """
    from matplotlib.figure import Figure

    from ._io import atomic_write

    workspace = compute_workspace(source, resolution=resolution)
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    plot_workspace(fig.add_subplot(), workspace, path=reach, title=title)
    dest = Path(path)
    fmt = dest.suffix.lstrip(".") or "png"
    return atomic_write(dest, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi))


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
