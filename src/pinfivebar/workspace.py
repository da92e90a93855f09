"""Compatibility path: the names of the workspace and its plots.

``pinfivebar.workspace`` keeps working for code written before the package had
subpackages; new code imports from :mod:`pinfivebar.model.workspace` and
:mod:`pinfivebar.viz.workspace_plot`.
"""

from .model.workspace import (
    FiveBarSolution,
    Workspace,
    compute_workspace,
    five_bar_solution,
)
from .viz.workspace_plot import (
    plot_workspace,
    save_example_figures,
    save_workspace_figure,
)

__all__ = [
    "FiveBarSolution",
    "Workspace",
    "compute_workspace",
    "five_bar_solution",
    "plot_workspace",
    "save_example_figures",
    "save_workspace_figure",
]
