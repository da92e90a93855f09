"""The public API: every exported name exists, and the documented module paths still work."""

from __future__ import annotations

import importlib

import pytest

import pinfivebar

#: Module paths documented in the README and the notebook before the package had
#: subpackages, with a name each must still provide, and the module it now lives in.
DOCUMENTED = {
    "pinfivebar.modes": ("check_working_mode", "pinfivebar.model.modes"),
    "pinfivebar.mjcf": ("load_mjcf", "pinfivebar.io.mjcf"),
    "pinfivebar.stability": ("simulated_critical_gain", "pinfivebar.simulation.thresholds"),
    "pinfivebar.sweep": ("gain_sweep", "pinfivebar.simulation.sweep"),
    "pinfivebar.workspace": ("plot_workspace", "pinfivebar.viz.workspace_plot"),
    "pinfivebar.visualization": ("export_scene", "pinfivebar.viz.scene"),
    "pinfivebar.analytic": ("TutorialModel", "pinfivebar.oracles.analytic"),
    "pinfivebar.symbolic": ("lagrange_derivation", "pinfivebar.oracles.symbolic"),
    "pinfivebar.plotting": ("plot_joint_angles", "pinfivebar.viz.plotting"),
    "pinfivebar.tutorial": ("run_tutorial", "pinfivebar.apps.tutorial"),
    "pinfivebar.cli": ("main", "pinfivebar.apps.cli"),
    "pinfivebar.simulation": ("simulate", "pinfivebar.simulation.loop"),
    "pinfivebar.robot": ("Robot", "pinfivebar.robot"),
    "pinfivebar.worked_solution": ("replay", "pinfivebar.simulation.replay"),
}


def test_every_exported_name_exists():
    """pinfivebar.__all__ is sorted and every name in it is importable."""
    assert pinfivebar.__all__ == sorted(pinfivebar.__all__)
    missing = [name for name in pinfivebar.__all__ if not hasattr(pinfivebar, name)]
    assert not missing
    assert pinfivebar.__version__


@pytest.mark.parametrize("path", sorted(DOCUMENTED))
def test_documented_module_paths_still_work(path):
    """Each old path re-exports the very objects of the module that now holds them."""
    name, home = DOCUMENTED[path]
    module = importlib.import_module(path)
    assert getattr(module, name) is getattr(importlib.import_module(home), name)
    assert getattr(module, "__all__", []) == sorted(getattr(module, "__all__", []))
    for exported in getattr(module, "__all__", []):
        assert hasattr(module, exported), f"{path}.{exported}"
