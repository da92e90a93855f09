"""Planning: geometric paths, time-optimal retiming, pick-and-place cycles, feasibility.

A geometric :class:`Path` is a curve ``x(s)`` in task space (the endpoint [m]) or in
joint space (motor angles [rad]), with no time attached. :func:`time_optimal` gives it
the fastest timing within the motors' limits; the result, like a
:class:`~pinfivebar.MinimumJerkPath`, implements the reference protocol
(:class:`~pinfivebar.control.Reference`) that controllers follow.
:func:`singularity_crossing` plans a motion in tree coordinates
(:class:`TreeTrajectory`) from one assembly mode to the other through a type 2
singularity, dynamically consistent there.
Planning may import the layers below it -- model, backends, robot, io, control -- but
never simulation, viz, tutorial or apps.
"""

from .crossing import CrossingReport, singularity_crossing
from .cycles import ADEPT_CYCLE, Cycle, pick_and_place
from .feasibility import Feasibility, check_feasible
from .files import load_timed_path, save_timed_path
from .path import Path, PathSample
from .time_optimal import TimedPath, TimingReport, time_optimal
from .tree_trajectory import TreeTrajectory

__all__ = [
    "ADEPT_CYCLE",
    "CrossingReport",
    "Cycle",
    "Feasibility",
    "Path",
    "PathSample",
    "TimedPath",
    "TimingReport",
    "TreeTrajectory",
    "check_feasible",
    "load_timed_path",
    "pick_and_place",
    "save_timed_path",
    "singularity_crossing",
    "time_optimal",
]
