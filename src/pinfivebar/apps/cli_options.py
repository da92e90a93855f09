"""The options of the ``pinfivebar`` command line, in groups shared by its subcommands.

Every option's help names its unit and its default. Options whose default depends on
others (the reach on the robot, the gains on the controller) default to None here and
are resolved by :mod:`pinfivebar.apps.inputs` and :mod:`pinfivebar.apps.robots`, so that
a run can tell what was given from what was defaulted (``simulate --from``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..backends.protocol import INTEGRATORS
from ..control.controllers import CONTROLLERS, VELOCITY_ESTIMATES
from ..io.provenance import LOOP_DEFAULTS
from ..model.modes import ASSEMBLY_MODES, WORKING_MODES
from ..planning.time_optimal import DEFAULT_GRID
from ..tutorial.reach import TUTORIAL_K, TUTORIAL_k
from .inputs import CT_NATURAL_FREQUENCY
from .robots import FAMILIES

__all__ = ["PD_FAMILY", "add_controller_options", "add_loop_options", "add_output_options",
           "add_plan_options", "add_reach_options", "add_robot_options"]

#: The controllers whose gains are the tutorial's K and k (a sweep sweeps K; of computed
#: torque it sweeps the natural frequency, see :func:`~pinfivebar.simulation.sweep.gain_sweep`).
PD_FAMILY = tuple(name for name in sorted(CONTROLLERS) if name != "computed-torque")


def add_robot_options(p: argparse.ArgumentParser) -> None:
    """``--robot``, ``--gravity``, ``--working-mode``, ``--assembly-mode``."""
    g = p.add_argument_group("robot")
    g.add_argument("--robot", default=None, metavar="ROBOT",
                   help=f"a robot family ({', '.join(FAMILIES)}) or the path of a URDF "
                        "(sidecar beside it) or MJCF .xml file (default: tutorial, the "
                        "embedded tutorial parallelogram)")
    g.add_argument("--gravity", type=float, nargs=3, default=None, metavar=("GX", "GY", "GZ"),
                   help="gravity vector [m/s^2] in the robot's frame, the plane of motion "
                        "being x-y (default: the robot's own, from its sidecar: 0 0 -9.81 "
                        "for all families but vertical, 0 -9.81 0)")
    g.add_argument("--working-mode", choices=WORKING_MODES, default=None,
                   help="elbow signs of the legs (write --working-mode=-+ for a mode that "
                        "begins with -) (default: +-)")
    g.add_argument("--assembly-mode", choices=ASSEMBLY_MODES, default=None,
                   help="side of the elbow line the endpoint lies on (default: +)")


def add_reach_options(p: argparse.ArgumentParser) -> None:
    """``--start``, ``--goal``, ``--duration`` (the minimum-jerk reach) and ``--end-time``."""
    g = p.add_argument_group("reach (a minimum-jerk motion of the endpoint)")
    g.add_argument("--start", type=float, nargs=2, default=None, metavar=("X", "Y"),
                   help="start endpoint [m] (default: on the tutorial robot the tutorial's "
                        "0.273 0.273; on another five-bar its best-conditioned point)")
    g.add_argument("--goal", type=float, nargs=2, default=None, metavar=("X", "Y"),
                   help="goal endpoint [m] (default: on the tutorial robot the tutorial's "
                        "0.073 0.173; on another five-bar a point half a link away, the "
                        "reach staying clear of singularities)")
    g.add_argument("--duration", type=float, default=None,
                   help="duration of the reach [s] (default: 2)")
    g.add_argument("--end-time", type=float, default=None, metavar="T",
                   help="length of the run [s], from the start of the reach: longer than "
                        "--duration, it shows the settling after the reach (default: the "
                        "reach's duration; with simulate --path, the path's)")


def add_controller_options(p: argparse.ArgumentParser, *, default: str = "feedback") -> None:
    """``--controller`` and its gains, ``--K/--k`` or ``--kp/--kd``.

    Args:
        p: The subcommand's parser.
        default: The controller used when none is given (the help says it; the option
            itself defaults to None, resolved by the subcommand).
    """
    g = p.add_argument_group(
        "controller", "Gains in the tutorial's form tau = K (e + k e_dot), or as kp and kd "
        "(one form, not both).")
    g.add_argument("--controller", choices=sorted(CONTROLLERS), default=None,
                   help=f"control law (default: {default})")
    g.add_argument("--K", type=float, default=None, dest="K",
                   help=f"overall gain K [N m/rad] of the PD family ({', '.join(PD_FAMILY)}): "
                        f"kp = K (default: the tutorial's {TUTORIAL_K:g})")
    g.add_argument("--k", type=float, default=None, dest="k", metavar="k",
                   help="derivative time constant k [s] of the PD family: kd = k K "
                        f"(default: the tutorial's {TUTORIAL_k:g})")
    w = CT_NATURAL_FREQUENCY
    g.add_argument("--kp", type=float, default=None,
                   help="proportional gain [N m/rad]; computed-torque: [1/s^2] (default: "
                        f"K, i.e. {TUTORIAL_K:g}; computed-torque: omega_n^2 = {w * w:g}, "
                        f"error dynamics at omega_n = {w:g} rad/s)")
    g.add_argument("--kd", type=float, default=None,
                   help="derivative gain [N m s/rad]; computed-torque: [1/s] (default: "
                        f"k K, i.e. {TUTORIAL_K * TUTORIAL_k:g}; computed-torque: 2 omega_n "
                        f"= {2 * w:g}, critically damped)")


def add_loop_options(p: argparse.ArgumentParser, *, sweep: bool = False,
                     torque_option: str = "--torque-limit") -> None:
    """The simulated loop: step, control period and delay, torque limits, integrator.

    Args:
        p: The subcommand's parser.
        sweep: Describe ``--control-period`` as a sweep's (every gain also runs with
            control at every step).
        torque_option: Name of the option of the simulated motors' torque limit (``plan``
            calls it ``--sim-torque-limit``, its ``--torque-limit`` being the planner's);
            its value lands in the attribute of that name.
    """
    g = p.add_argument_group("simulated loop")
    d = LOOP_DEFAULTS
    g.add_argument("--dt", type=float, default=None,
                   help=f"integration step [s] (default: {d['dt']:g})")
    if sweep:
        g.add_argument("--control-period", type=float, default=None,
                       help="period of the sampled controller [s], a multiple of dt; every "
                            "gain also runs with control at every step (default: 0.01)")
    else:
        g.add_argument("--control-period", type=float, default=None,
                       help="controller period [s], a multiple of dt (default: dt)")
    g.add_argument("--control-delay", type=int, default=None,
                   help="control periods [-] between sampling the state and applying the "
                        f"torque computed from it (default: {d['control_delay']})")
    g.add_argument(torque_option, type=float, nargs="+", default=None, metavar="TAU",
                   help="motor torque limit [N m], one for all or one per motor, inf for "
                        "none (default: the URDF effort limits)")
    g.add_argument("--no-saturate", dest="saturate", action="store_false", default=None,
                   help="do not clip the torques to the motor limits (default: clip them, "
                        "as simulate() and gain_sweep() do)")
    g.add_argument("--integrator", choices=sorted(INTEGRATORS), default=None,
                   help=f"the plant's fixed-step integrator (default: {d['integrator']})")
    g = p.add_argument_group("what the controller reads")
    g.add_argument("--velocity-estimate", choices=VELOCITY_ESTIMATES,
                   default=None,
                   help="the speed the controller uses: the measured one, or the backward "
                        "difference of the sampled angles over the control period [rad/s] "
                        f"(default: {d['velocity_estimate']}; with an encoder the speed is "
                        "always estimated from its readings)")
    g.add_argument("--encoder-counts", type=int, default=None, metavar="N",
                   help="read the angles through incremental encoders of N counts per joint "
                        "revolution [-] (default: the true state)")
    g.add_argument("--encoder-noise", type=float, default=None, metavar="RAD",
                   help="standard deviation of the encoders' angle jitter [rad] (default: "
                        f"{d['encoder_noise']:g})")
    g.add_argument("--encoder-seed", type=int, default=None, metavar="SEED",
                   help=f"seed of that jitter [-] (default: {d['encoder_seed']})")
    g.add_argument("--velocity-cutoff", type=float, default=None, metavar="HZ",
                   help="cutoff of a first-order low-pass on the encoders' speed estimate "
                        "[Hz] (default: none, the plain backward difference)")


def add_plan_options(p: argparse.ArgumentParser) -> None:
    """The path and the limits of ``plan``: points, blend, space, limits, payload, grid."""
    g = p.add_argument_group("path (via points joined by straight segments)")
    g.add_argument("--points", type=float, nargs="+", default=None, metavar=("X", "Y"),
                   help="via points [m], X Y for each, at least 2 points; with --space joint "
                        "motor angles [rad], one per motor for each (default: the robot's "
                        "default reach, its start and goal, as simulate's)")
    g.add_argument("--blend", type=float, default=0.0, metavar="R",
                   help="blend radius [m] ([rad] with --space joint) at every interior via "
                        "point (default: 0, the motion stops at each corner)")
    g.add_argument("--space", choices=("task", "joint"), default="task",
                   help="what the points are: endpoint positions (task) or motor angles "
                        "(joint) (default: task)")
    g = p.add_argument_group("limits (the fastest motion within them)")
    g.add_argument("--torque-limit", type=float, nargs="+", default=None, metavar="TAU",
                   help="motor torque limit [N m], one for all or one per motor, inf for "
                        "none (default: the robot's effort limits)")
    g.add_argument("--speed-limit", type=float, nargs="+", default=None, metavar="V",
                   help="motor speed limit [rad/s], one for all or one per motor, inf for "
                        "none (default: the robot's velocity limits)")
    g.add_argument("--acceleration-limit", type=float, nargs="+", default=None, metavar="A",
                   help="endpoint acceleration limit [m/s^2], one for both axes or one per "
                        "axis (x, y) (default: none)")
    g.add_argument("--payload", type=float, default=None, metavar="KG",
                   help="point mass carried at the endpoint [kg] (default: none)")
    g.add_argument("--grid", type=int, default=DEFAULT_GRID, metavar="N",
                   help="grid intervals [-] per rest-to-rest piece of the path (default: "
                        f"{DEFAULT_GRID})")
    g = p.add_argument_group("check by simulation")
    g.add_argument("--simulate", action="store_true",
                   help="follow the timed path with a controller (options below) on the "
                        "robot carrying the payload, and report how well (default: plan "
                        "only)")


def add_output_options(p: argparse.ArgumentParser, *, folder: bool = True) -> None:
    """``--out`` (and ``--force`` for an output folder)."""
    g = p.add_argument_group("output")
    if not folder:
        g.add_argument("--out", type=Path, required=True,
                       help="output file (required; replaced if it is a regular file)")
        return
    g.add_argument("--out", type=Path, required=True,
                   help="output folder (required; created if missing); it must be new, "
                        "empty or hold only files this run rewrites")
    g.add_argument("--force", action="store_true",
                   help="delete the earlier pinfivebar outputs in --out that this run would "
                        "not rewrite; other files are left alone (default: refuse such a "
                        "folder)")
