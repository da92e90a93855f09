"""Compatibility path: the names of :mod:`pinfivebar.model.workspace`, :mod:`pinfivebar.viz.workspace_plot`.

``pinfivebar.workspace`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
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
