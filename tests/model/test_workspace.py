"""The workspace grid against the Pinocchio robot and against closed-form areas.

The grid is computed with vectorised closed-form geometry; here every sampled cell is
checked with the robot itself (Pinocchio inverse kinematics and singularity measures),
and the areas with the plane geometry of disks: the tutorial reaches the disk of radius
2 l; a DexTAR working mode reaches the lens where the two legs' disks overlap, split
between the two assembly modes.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, InvalidInputError, Link, SingularityError, WorkspaceError
from pinfivebar.model.workspace import compute_workspace
from pinfivebar.robot.singularities import singularity_measures
from pinfivebar.viz.workspace_plot import (
    plot_workspace,
    save_example_figures,
    save_workspace_figure,
)

GENERAL = FiveBarGeometry(0.1, Link(0.15, 0.5, 0.07, 0.002), Link(0.22, 0.3, 0.1, 0.003),
                          Link(0.17, 0.6, 0.08, 0.002), Link(0.2, 0.35, 0.09, 0.004),
                          name="general")
GEOMETRIES = {"tutorial": FiveBarGeometry.tutorial(), "dextar": FiveBarGeometry.dextar(),
              "general": GENERAL}


@pytest.fixture(scope="module")
def robots(tmp_path_factory, backend):
    folder = tmp_path_factory.mktemp("workspace")
    return {name: pinfivebar.load_robot(g.write_urdf(folder / f"{name}.urdf"))
            for name, g in GEOMETRIES.items()}


@pytest.mark.parametrize("name", list(GEOMETRIES))
@pytest.mark.parametrize("working, assembly", [("+-", "+"), ("-+", "-"), ("++", "+"),
                                               ("--", "-"), ("+-", "-")])
def test_grid_agrees_with_pinocchio(robots, name, working, assembly, rng):
    robot = robots[name].with_modes(working, assembly)
    ws = compute_workspace(robot, resolution=81)
    assert (ws.working_mode, ws.assembly_mode) == (working, assembly)
    good = (ws.reachable & ~ws.boundary & (ws.type1 > 1e-3)
            & (np.abs(np.nan_to_num(ws.type2)) > 1e-3))
    iy, ix = np.nonzero(good)
    # the parallelogram's "++"/"--" elbows coincide everywhere and its assembly mode "-"
    # folds the endpoint onto the motors: nothing regular to reach there
    degenerate = name == "tutorial" and (working in ("++", "--") or (working, assembly) in
                                         (("+-", "-"), ("-+", "+")))
    assert degenerate or len(ix) > 0
    for k in rng.choice(len(ix), size=min(15, len(ix)), replace=False):
        x = np.array([ws.x[ix[k]], ws.y[iy[k]]])
        q = robot.inverse_kinematics(x)
        np.testing.assert_allclose(robot.endpoint(q), x, atol=1e-10)
        m = singularity_measures(robot, q)
        assert m.type1 == pytest.approx(ws.type1[iy[k], ix[k]], abs=1e-9)
        assert m.type2 == pytest.approx(ws.type2[iy[k], ix[k]], abs=1e-9)
        assert m.condition_number == pytest.approx(ws.condition_number[iy[k], ix[k]], rel=1e-8)
    iy, ix = np.nonzero(~ws.reachable)
    for k in rng.choice(len(ix), size=15, replace=False):
        x = np.array([ws.x[ix[k]], ws.y[iy[k]]])
        if ws.working_reachable[iy[k], ix[k]] and abs(ws.type2[iy[k], ix[k]]) < 1e-6:
            continue
        with pytest.raises((WorkspaceError, SingularityError)):
            robot.inverse_kinematics(x)


def test_tutorial_reaches_the_disk_of_radius_2l():
    ws = compute_workspace(FiveBarGeometry.tutorial(), resolution=401)
    assert ws.area == pytest.approx(math.pi * 0.4**2, rel=0.01)
    r = np.hypot(*np.meshgrid(ws.x, ws.y))
    assert np.all(ws.reachable[(r < 0.399) & (r > 1e-9)])
    assert not np.any(ws.reachable[r > 0.4])
    # no type 2 curve inside: the distal links of the parallelogram are parallel to the
    # proximal ones, aligned only when the arm is stretched or folded
    assert np.nanmin(ws.type2) >= 0.0 or np.nanmax(ws.type2) <= 0.0


def lens_area(radius: float, distance: float) -> float:
    """Area where two disks of equal radius, centres ``distance`` apart, overlap."""
    return (2 * radius**2 * math.acos(distance / (2 * radius))
            - distance / 2 * math.sqrt(4 * radius**2 - distance**2))


@pytest.mark.parametrize("working", ["+-", "-+", "++", "--"])
def test_dextar_assembly_modes_split_the_lens(working):
    g = FiveBarGeometry.dextar()
    plus = compute_workspace(g, working_mode=working, assembly_mode="+", resolution=401)
    minus = compute_workspace(g, working_mode=working, assembly_mode="-", resolution=401)
    lens = lens_area(0.4, g.base_separation)
    assert plus.area + minus.area == pytest.approx(lens, rel=0.01)
    np.testing.assert_array_equal(plus.working_reachable, plus.reachable | minus.reachable)
    assert not np.any(plus.reachable & minus.reachable)


def test_boundary_cells():
    ws = compute_workspace(FiveBarGeometry.dextar(), resolution=101)
    assert np.all(ws.reachable[ws.boundary])
    padded = np.pad(ws.reachable, 1)
    for iy, ix in zip(*np.nonzero(ws.boundary), strict=True):
        neighbours = [padded[iy, ix + 1], padded[iy + 2, ix + 1], padded[iy + 1, ix],
                      padded[iy + 1, ix + 2]]
        assert not all(neighbours)
    # the boundary surrounds the region: about its perimeter / cell size cells
    assert 50 < np.count_nonzero(ws.boundary) < 2000


def test_grid_shape_and_bounds():
    ws = compute_workspace(FiveBarGeometry.dextar(), resolution=51, bounds=(-0.1, 0.1, 0.1, 0.3))
    assert ws.x[0] == -0.1 and ws.x[-1] == 0.1 and ws.y[0] == 0.1 and ws.y[-1] == pytest.approx(0.3)
    assert ws.reachable.shape == (len(ws.y), len(ws.x)) == (51, 51)


def test_bad_arguments(robots):
    with pytest.raises(InvalidInputError, match=r"resolution must be an integer >= 3, got 2"):
        compute_workspace(GENERAL, resolution=2)
    with pytest.raises(InvalidInputError, match=r"bounds must satisfy x_min < x_max"):
        compute_workspace(GENERAL, bounds=(0.1, -0.1, 0.0, 0.2))
    with pytest.raises(InvalidInputError, match=r"unknown working mode 'x'; valid modes"):
        compute_workspace(GENERAL, working_mode="x")
    serial = pinfivebar.load_robot(_double_pendulum())
    with pytest.raises(InvalidInputError, match="a workspace needs a FiveBarGeometry or a "
                                                "five-bar Robot"):
        compute_workspace(serial)


def _double_pendulum():
    import example_robot_data

    return example_robot_data.load("double_pendulum").urdf


def test_plot_returns_its_axes_and_draws_the_curves(tmp_path):
    from matplotlib.colors import to_rgba
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.add_subplot()
    ws = compute_workspace(FiveBarGeometry.dextar(), resolution=121)
    path = np.array([[0.0, 0.25], [0.1, 0.3]])
    assert plot_workspace(ax, ws, path=path) is ax
    # type 1 (red) and type 2 (purple) contours, the grey and dexterity images, the path
    colours = [tuple(c.get_edgecolor()[0]) for c in ax.collections]
    assert colours == [to_rgba("tab:red"), to_rgba("tab:purple")]
    assert len(ax.images) == 2
    np.testing.assert_array_equal(ax.lines[-3].get_xydata(), path)
    with pytest.raises(InvalidInputError, match=r"path must have shape \(N, 2\)"):
        plot_workspace(fig.add_subplot(), ws, path=np.zeros(3))


def test_saved_figures_are_images(tmp_path):
    out = save_workspace_figure(GENERAL, tmp_path / "general.png", resolution=61)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tutorial, dextar = save_example_figures(tmp_path)
    assert tutorial.name == "workspace_tutorial.png" and dextar.name == "workspace_dextar.png"
    assert tutorial.stat().st_size > 10_000 and dextar.stat().st_size > 10_000


def test_workspace_module_does_not_import_matplotlib():
    code = ("import sys, pinfivebar.model.workspace, pinfivebar.robot.singularities, "
            "pinfivebar.viz, pinfivebar.io.mjcf; "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
