"""The command line on a general single loop (a CAD-style 6d weld, tests/general).

The default reach is a five-bar's (a workspace map); a general loop needs --start and
--goal, and then runs as the Python API runs it.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import pinfivebar
from pinfivebar.apps.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "general"))
from cad_robots import weld_robot, write  # noqa: E402

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot


def test_general_loop_needs_a_reach_then_runs_as_the_api(tmp_path, capsys):
    urdf = write(weld_robot(), tmp_path / "cad")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # compiled -> Python fallback
        robot = pinfivebar.load_robot(urdf)
        x0 = robot.endpoint(robot.state.motor_angles)
        assert main(["simulate", "--robot", str(urdf), "--out", str(tmp_path / "no")]) == 2
        err = capsys.readouterr().err
        assert "is a general single loop (not a planar five-bar): its default reach cannot " \
               "be computed; give --start X Y and --goal X Y [m] in its plane" in err
        start, goal = np.round(x0, 4), np.round(x0, 4) + np.array([0.01, -0.01])
        out = tmp_path / "run"
        argv = ["simulate", "--robot", str(urdf), "--duration", "0.3", "--controller",
                "computed-torque", "--start", *map(str, start), "--goal", *map(str, goal),
                "--out", str(out)]
        assert main(argv) == 0
        res = pinfivebar.SimulationResult.load(out / "result.npz")
        ref = pinfivebar.minimum_jerk(start, goal, 0.3)
        expected = pinfivebar.simulate(pinfivebar.load_robot(urdf),
                                       pinfivebar.ComputedTorqueController(ref, 400.0, 40.0))
    assert res.status == expected.status == "ok"
    np.testing.assert_allclose(res.q, expected.q, rtol=0, atol=1e-12)
    assert res.closure_residual.max() <= 1e-9
