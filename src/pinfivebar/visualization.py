"""Compatibility path: the names of :mod:`pinfivebar.viz.scene`.

``pinfivebar.visualization`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .viz.scene import (
    export_scene,
)

__all__ = [
    "export_scene",
]
