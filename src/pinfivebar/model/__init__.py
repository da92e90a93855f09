"""Model: what a five-bar is, independent of how its dynamics are computed.

The geometry parameters and named robot families, the URDF and sidecar text they
generate, working and assembly modes, the closed-form planar legs, the numerical
:class:`~pinfivebar.Settings`, batch kinematics, singularity measures and the workspace.
These are free functions on model data (legs, Pinocchio model and data, tree
configurations). This is the bottom layer: its modules import only each other and the
package's private helpers (``exceptions``, ``_validation``, ``_io``), type-only imports
included; their Robot-level forms live in :mod:`pinfivebar.robot`. Layers import
downward only:
model -> backends -> robot -> io -> control -> planning -> simulation -> viz -> tutorial -> apps.
"""

from .geometry import FiveBarGeometry, Link
from .legs import Legs, PlanarLeg
from .modes import ASSEMBLY_MODES, WORKING_MODES, check_assembly_mode, check_working_mode
from .motors import MotorModel
from .settings import Settings
from .singularities import SingularityMeasures
from .workspace import Workspace, compute_workspace

__all__ = [
    "ASSEMBLY_MODES",
    "FiveBarGeometry",
    "Legs",
    "Link",
    "MotorModel",
    "PlanarLeg",
    "Settings",
    "SingularityMeasures",
    "WORKING_MODES",
    "Workspace",
    "check_assembly_mode",
    "check_working_mode",
    "compute_workspace",
]
