"""I/O: robots in and out of files -- a URDF with its loop-closure sidecar, and MJCF.

:func:`~pinfivebar.load_robot` reads a URDF of the tree and its sidecar into a
:class:`~pinfivebar.Robot`; :mod:`~pinfivebar.io.mjcf` writes the MuJoCo XML of a
five-bar and reads any MJCF, through MuJoCo's compilation of it
(:mod:`~pinfivebar.io.mujoco_model`); :mod:`~pinfivebar.io.validation` checks a file's
text (in linear time) and its links' inertias before and after Pinocchio reads it;
:mod:`~pinfivebar.io.record` keeps a robot with its results and
:mod:`~pinfivebar.io.provenance` what a run records of its inputs. I/O may import model,
backends and robot, and nothing above them (layers import downward only: model ->
backends -> robot -> io -> control -> planning -> simulation -> viz -> tutorial -> apps).
"""

from .loading import EMBEDDED_ROBOTS, default_robot_path, embedded_robot_path, load_robot
from .mjcf import load_mjcf, mjcf_string, write_mjcf

__all__ = ["EMBEDDED_ROBOTS", "default_robot_path", "embedded_robot_path", "load_mjcf",
           "load_robot", "mjcf_string", "write_mjcf"]
