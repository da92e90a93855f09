"""Compatibility path: the names of :mod:`pinfivebar.viz.plotting`.

``pinfivebar.plotting`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .viz.plotting import (
    plot_endpoint_path,
    plot_endpoint_xy,
    plot_gain_sweep,
    plot_joint_angles,
)

__all__ = [
    "plot_endpoint_path",
    "plot_endpoint_xy",
    "plot_gain_sweep",
    "plot_joint_angles",
]
