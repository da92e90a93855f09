"""Reachable workspace of a five-bar on a grid and its singularity measures.

The grid is evaluated with the closed-form geometry of the two legs
(:mod:`pinfivebar.model.legs`, vectorised NumPy, no Pinocchio call per point): at an
endpoint ``P`` leg ``k`` reaches when ``|l_1 - l_2| < |P - A_k| < l_1 + l_2``, its elbow
follows from the triangle ``(A_k, E_k, P)`` and the leg's working-mode sign, and ``P``
belongs to the robot's workspace when, with those elbows, it lies on the side of the
elbow line given by the assembly mode. The measures are those of
:mod:`pinfivebar.model.singularities`. This module only computes; the plots are in
:mod:`pinfivebar.viz.workspace_plot`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from .._memory import WORKSPACE_BYTES_PER_POINT, check_memory
from .._validation import as_vector
from ..exceptions import InvalidInputError
from .geometry import FiveBarGeometry
from .legs import ARRAYS, Legs, PlanarLeg, side
from .modes import check_assembly_mode, check_working_mode


class CarriesLegs(Protocol):
    """What a workspace reads off a five-bar robot: its legs and its modes.

    :class:`~pinfivebar.Robot` has these; the workspace reads them as model data and
    calls nothing on the robot.
    """

    @property
    def legs(self) -> Legs | None: ...  # noqa: D102

    @property
    def working_mode(self) -> str: ...  # noqa: D102

    @property
    def assembly_mode(self) -> str: ...  # noqa: D102

__all__ = ["CarriesLegs", "FiveBarSolution", "Workspace", "compute_workspace", "five_bar_solution"]


@dataclass(frozen=True)
class Workspace:
    """A five-bar's workspace in one working and assembly mode, sampled on a grid.

    Arrays are indexed ``[iy, ix]`` (rows along y), like ``numpy.meshgrid(x, y)``.

    Attributes:
        x: Grid abscissae [m], shape (nx,).
        y: Grid ordinates [m], shape (ny,).
        reachable: True where the endpoint is reachable in this working *and* assembly
            mode, shape (ny, nx).
        boundary: True on the reachable cells with a non-reachable 4-neighbour (or on the
            grid's edge), shape (ny, nx).
        working_reachable: True where both legs reach (either assembly mode).
        type1: Type 1 measure ``min(|s_L|, |s_R|)`` [-] (NaN where a leg cannot reach).
        type2: Type 2 measure with this working mode's elbows [-] (NaN where a leg cannot
            reach); its sign is the assembly mode reached.
        serial_margin: ``min_k sin^2(elbow angle_k)`` [-] extended smoothly outside the
            legs' annuli (negative there): its zero contour is the type 1 singularity curves.
        condition_number: Condition number of the endpoint Jacobian [-] (NaN outside
            ``reachable``, ``inf`` where singular).
        working_mode: Working mode of the legs (see :mod:`pinfivebar.model.modes`).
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


class FiveBarSolution(NamedTuple):
    """Closed-form inverse kinematics and singularity measures of a five-bar at endpoints.

    Every array has the shape of the endpoints given to :func:`five_bar_solution`;
    where a leg cannot reach, its values are those of the clipped triangle (meaningless
    but finite, except at a motor axis).

    Attributes:
        reach: True where both legs reach the endpoint (either assembly mode).
        q: Motor angles (q_L, q_R) [rad], wrapped to (-pi, pi], of the working mode.
        elbows: Elbow positions ((x_L, y_L), (x_R, y_R)) [m].
        sines: Sines of the legs' elbow angles (s_L, s_R) [-]; their signs are the
            working mode (see :mod:`pinfivebar.model.singularities`).
        type1: Type 1 measure ``min(|s_L|, |s_R|)`` [-].
        type2: Type 2 measure ``(P - E_L) x (P - E_R) / (l_2L l_2R)`` [-]; its sign is
            the assembly mode the elbows meet in.
        condition_number: Condition number of the endpoint Jacobian [-] (``inf`` where
            singular).
        serial_margin: ``min_k sin^2(elbow angle_k)`` extended smoothly outside the
            legs' annuli (negative there) [-].
    """

    reach: np.ndarray
    q: tuple[np.ndarray, np.ndarray]
    elbows: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    sines: tuple[np.ndarray, np.ndarray]
    type1: np.ndarray
    type2: np.ndarray
    condition_number: np.ndarray
    serial_margin: np.ndarray


def _legs_of(source: CarriesLegs | Legs | FiveBarGeometry) -> Legs:
    """The legs of a geometry, of legs themselves or of a five-bar robot (``robot.legs``)."""
    if isinstance(source, FiveBarGeometry):
        return Legs.from_geometry(source)
    if isinstance(source, Legs):
        return source
    if not getattr(source, "is_closed", False):
        raise InvalidInputError(
            f"a workspace needs a FiveBarGeometry or a five-bar Robot, got {source!r}")
    if source.legs is None:
        raise InvalidInputError(
            f"a workspace map needs a planar five-bar's closed-form legs; {source!r} is a "
            "general loop (sample it with robot.inverse_kinematics instead)")
    return source.legs


def _leg_solution(leg: PlanarLeg, sign: float, px: np.ndarray, py: np.ndarray
                  ) -> dict[str, Any]:
    """One leg at endpoints (px, py): reach, motor angle, elbow, elbow sine and margin."""
    l1, l2 = leg.proximal, leg.distal
    lo, hi = leg.reach
    rho = leg.distance((px, py), ARRAYS)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = leg.motor_angle(leg.inverse((px, py), sign, ARRAYS), ARRAYS)
    ex, ey = leg.elbow(q, ARRAYS)
    dx, dy = px - leg.motor[0], py - leg.motor[1]
    # s = (P - A) x (E - A) / (l1 l2): the sine of the elbow angle, signed as the mode.
    s = (dx * (ey - leg.motor[1]) - dy * (ex - leg.motor[0])) / (l1 * l2)
    # 16 area^2 of the triangle (A, E, P) = ((l1+l2)^2 - rho^2)(rho^2 - (l1-l2)^2)
    rho2 = rho * rho
    margin = (hi * hi - rho2) * (rho2 - lo * lo) / (4.0 * l1 * l1 * l2 * l2)
    return {"reach": (rho > lo) & (rho < hi), "q": q, "elbow": (ex, ey), "s": s,
            "margin": margin}


def five_bar_solution(legs: Legs, working_mode: str, px: np.ndarray, py: np.ndarray
                      ) -> FiveBarSolution:
    """Closed-form inverse kinematics and measures of both legs at endpoints (px, py).

    Vectorised over any array shape (no Pinocchio call): this is what
    :func:`compute_workspace` evaluates on its grid.

    Args:
        legs: The five-bar's legs (``robot.legs`` or :meth:`Legs.from_geometry`).
        working_mode: Elbow signs (see :mod:`pinfivebar.model.modes`).
        px: Endpoint abscissae [m].
        py: Endpoint ordinates [m], same shape.

    Returns:
        The :class:`FiveBarSolution`.

    Raises:
        InvalidInputError: On an unknown working mode.
    """
    signs = check_working_mode(working_mode)
    left, right = (_leg_solution(leg, s, px, py) for leg, s in zip(legs, signs, strict=True))
    (elx, ely), (erx, ery) = left["elbow"], right["elbow"]
    det_a = side(left["elbow"], right["elbow"], (px, py))  # = (P - E_L) x (P - E_R)
    type2 = det_a / (legs.left.distal * legs.right.distal)
    # J_theta = A_x^-1 diag(b), b_k = (E_k - A_k) x (P - E_k)
    b = [(ex - leg.motor[0]) * (py - ey) - (ey - leg.motor[1]) * (px - ex)
         for leg, (ex, ey) in zip(legs, (left["elbow"], right["elbow"]), strict=True)]
    dlx, dly, drx, dry = px - elx, py - ely, px - erx, py - ery
    with np.errstate(divide="ignore", invalid="ignore"):
        j11, j12 = dry * b[0] / det_a, -dly * b[1] / det_a
        j21, j22 = -drx * b[0] / det_a, dlx * b[1] / det_a
        fro2 = j11**2 + j12**2 + j21**2 + j22**2
        det_j = np.abs(j11 * j22 - j12 * j21)
        cond = (fro2 + np.sqrt(np.maximum(fro2**2 - 4.0 * det_j**2, 0.0))) / (2.0 * det_j)
    cond = np.where(np.isfinite(cond), cond, np.inf)
    return FiveBarSolution(
        reach=left["reach"] & right["reach"], q=(left["q"], right["q"]),
        elbows=(left["elbow"], right["elbow"]), sines=(left["s"], right["s"]),
        type1=np.minimum(np.abs(left["s"]), np.abs(right["s"])), type2=type2,
        condition_number=cond, serial_margin=np.minimum(left["margin"], right["margin"]))


def _default_bounds(legs: Legs) -> tuple[float, float, float, float]:
    reach = [leg.reach[1] for leg in legs]
    xs = [leg.motor[0] - r for leg, r in zip(legs, reach, strict=True)]
    xs += [leg.motor[0] + r for leg, r in zip(legs, reach, strict=True)]
    ys = [leg.motor[1] - r for leg, r in zip(legs, reach, strict=True)]
    ys += [leg.motor[1] + r for leg, r in zip(legs, reach, strict=True)]
    pad = 0.03 * (max(xs) - min(xs))
    return min(xs) - pad, max(xs) + pad, min(ys) - pad, max(ys) + pad


def compute_workspace(
    source: CarriesLegs | Legs | FiveBarGeometry,
    *,
    working_mode: str | None = None,
    assembly_mode: str | None = None,
    resolution: int = 301,
    bounds: tuple[float, float, float, float] | None = None,
) -> Workspace:
    """Sample the reachable workspace and the singularity measures on a grid.

    Args:
        source: A five-bar robot (its legs, ``robot.legs``, are read from its Pinocchio
            model, and its modes), a five-bar's :class:`~pinfivebar.model.legs.Legs` or
            a geometry.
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
        MemoryLimitError: If the grid would need more memory than is available.
    """
    legs = _legs_of(source)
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
    nx, ny = (max(3, round(span / step) + 1) for span in (x1 - x0, y1 - y0))
    check_memory(nx * ny * WORKSPACE_BYTES_PER_POINT,
                 f"compute_workspace(resolution={resolution}) with {nx} x {ny} grid points",
                 "use a smaller resolution")
    x = np.linspace(x0, x1, nx)
    y = np.linspace(y0, y1, ny)
    px, py = np.meshgrid(x, y)
    sol = five_bar_solution(legs, working_mode, px, py)
    working = sol.reach
    reachable = working & (sigma * sol.type2 > 0.0)
    padded = np.pad(reachable, 1, constant_values=False)
    interior = (padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:])
    nan = np.nan
    return Workspace(
        x=x, y=y, reachable=reachable, boundary=reachable & ~interior,
        working_reachable=working,
        type1=np.where(working, sol.type1, nan),
        type2=np.where(working, sol.type2, nan),
        serial_margin=sol.serial_margin,
        condition_number=np.where(reachable, sol.condition_number, nan),
        working_mode=working_mode, assembly_mode=assembly_mode,
        motors=(legs[0].motor, legs[1].motor),
    )
