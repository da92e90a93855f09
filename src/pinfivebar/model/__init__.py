"""Model: what a five-bar is, independent of how its dynamics are computed.

The geometry parameters and named robot families, the URDF and sidecar text they
generate, working and assembly modes, the closed-form planar legs, the numerical
:class:`~pinfivebar.Settings`, batch kinematics, singularity measures and the workspace.
This is the bottom layer: its modules import only each other and the package's private
helpers (``exceptions``, ``_validation``, ``_io``); the :class:`~pinfivebar.Robot` they
take as an argument is imported for type checking only. Layers import downward only:
model -> backends -> robot -> io -> control -> simulation -> viz -> apps.
"""
