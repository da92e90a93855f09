"""Command line: ``pinfivebar {tutorial,simulate,sweep,export-scene,workspace}``.

Every error -- a bad argument, an error of the package's family, a request larger than
the available memory, a file that cannot be read or written -- is printed as one line on
stderr with exit code 2 (no traceback); outputs are written where asked (folders are
created).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..backends.protocol import INTEGRATORS
from ..control.controllers import CONTROLLERS
from ..exceptions import PinFiveBarError

__all__ = ["main"]



class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr, with exit code 2."""

    def error(self, message: str) -> None:  # noqa: D102 (argparse's hook)
        _fail(self.prog, f"{message} (see {self.prog} --help)")


def _fail(prog: str, message: str) -> None:
    """Print ``prog: error: message`` as one line on stderr and exit with code 2."""
    print(f"{prog}: error: {_one_line(message)}", file=sys.stderr)
    raise SystemExit(2)


def _one_line(message: object) -> str:
    return " ".join(line.strip() for line in str(message).splitlines() if line.strip())


def _robot_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", type=Path, default=None,
                   help="URDF (sidecar beside it) or MJCF .xml; default: the embedded "
                        "tutorial robot")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pinfivebar",
        description="Model, simulate and control planar five-bar robots on Pinocchio.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tutorial", help="run the tutorial's reach: figures, summary, scene",
                       description="Simulate the tutorial's minimum-jerk reach with the "
                                   "feedback and feedforward controllers, sweep K and write "
                                   "figures, summary.json, results and scene.html.")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    _robot_arg(p)
    p.add_argument("--no-scene", action="store_true", help="skip the MeshCat scene")
    p.add_argument("--serial", action="store_true", help="run the sweep in this process")

    p = sub.add_parser("simulate", help="simulate one reach with one controller",
                       description="Simulate a minimum-jerk reach and save result.npz, "
                                   "summary.json and figures.")
    _robot_arg(p)
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default="feedback")
    p.add_argument("--kp", type=float, default=0.02, help="proportional gain [N m/rad] "
                   "(computed-torque: [1/s^2])")
    p.add_argument("--kd", type=float, default=2.0, help="derivative gain [N m s/rad] "
                   "(computed-torque: [1/s])")
    p.add_argument("--start", type=float, nargs=2, default=None, metavar=("X", "Y"),
                   help="start endpoint [m] (default: the tutorial's 0.273 0.273)")
    p.add_argument("--goal", type=float, nargs=2, default=None, metavar=("X", "Y"),
                   help="goal endpoint [m] (default: start + (-0.2, -0.1))")
    p.add_argument("--duration", type=float, default=2.0, help="reach duration [s]")
    p.add_argument("--dt", type=float, default=1e-3, help="integration step [s]")
    p.add_argument("--control-period", type=float, default=None,
                   help="controller period [s] (a multiple of dt; default dt)")
    p.add_argument("--control-delay", type=int, default=0,
                   help="control periods between sampling and applying a torque")
    _saturation_args(p)
    p.add_argument("--torque-limit", type=float, nargs="+", default=None, metavar="TAU",
                   help="motor torque limit [N m], one for all or one per motor "
                        "(default: the URDF effort limits)")
    p.add_argument("--integrator", choices=sorted(INTEGRATORS), default="rk4",
                   help="the plant's fixed-step integrator")
    p.add_argument("--out", type=Path, required=True, help="output folder")

    p = sub.add_parser("sweep", help="gain sweep of the tutorial reach",
                       description="Max endpoint error against K for the feedback and "
                                   "feedforward controllers, continuous and sampled.")
    _robot_arg(p)
    p.add_argument("--gains", type=float, nargs="+", default=None, help="K values [N m/rad]")
    p.add_argument("--k", type=float, default=100.0, help="Kd / Kp [s]")
    p.add_argument("--control-period", type=float, default=0.01,
                   help="sampled controller period [s]")
    p.add_argument("--serial", action="store_true", help="run in this process")
    _saturation_args(p)
    p.add_argument("--out", type=Path, required=True, help="output folder")

    p = sub.add_parser("export-scene", help="write a MeshCat HTML scene",
                       description="Write a self-contained MeshCat HTML scene of a robot "
                                   "or of a saved simulation result (.npz).")
    _robot_arg(p)
    p.add_argument("--result", type=Path, default=None, help="saved result .npz to animate")
    p.add_argument("--out", type=Path, required=True, help="output HTML file")

    p = sub.add_parser("workspace", help="plot the workspace and singularity curves",
                       description="Plot the reachable workspace, singularity curves and "
                                   "condition number of a five-bar.")
    _robot_arg(p)
    p.add_argument("--resolution", type=int, default=200, help="grid points per axis")
    p.add_argument("--out", type=Path, required=True, help="output PNG file")
    return parser


def _tutorial(args: argparse.Namespace) -> None:
    from .._io import check_destination
    from ..simulation.sweep import SerialExecutor
    from .tutorial import run_tutorial

    check_destination(args.out / "summary.json")  # before the work, not after it
    res = run_tutorial(args.out, robot=args.robot, scene=not args.no_scene, progress=True,
                       executor=SerialExecutor() if args.serial else None)
    s = res.summary
    print(f"start angles: {s['start_angles_deg'][0]:.2f} deg, {s['start_angles_deg'][1]:.2f} deg")
    for name, c in s["controllers"].items():
        print(f"{name:12s} RMS error {c['rms_endpoint_error_m'] * 1e3:.4f} mm, "
              f"max {c['max_endpoint_error_m'] * 1e3:.4f} mm")
    th = s["sampled_loop"]["thresholds"]["measured"]
    print(f"100 Hz loop unstable above K = {th['predicted_threshold_K']:.4f} (eigenvalues), "
          f"{th['simulated_threshold_K']:.4f} (simulation)")
    th1 = s["sampled_loop"]["thresholds"]["measured_one_sample_delay"]
    print(f"  with a one-sample control delay: K = {th1['predicted_threshold_K']:.4f} "
          f"(eigenvalues), {th1['simulated_threshold_K']:.4f} (simulation)")
    ws = s["worked_solution"]
    for name, c in ws["replay"].items():
        print(f"worked solution replayed, {name}: max error "
              f"{c['max_endpoint_error_m'] * 1e3:.4f} mm")
    rows = {r["key"]: r for r in ws["onset_table"]["rows"]}
    print(f"  its feedback loop oscillates from K = {rows['replay']['oscillation_K']:.4f}, "
          f"blows up from K = {rows['replay']['divergence_K']:.4f}; without its lagged speed "
          f"update from K = {rows['replay_without_speed_lag']['oscillation_K']:.4f} "
          f"(onset_table.md)")
    print(f"wrote {len(res.files)} files to {args.out}")


def _saturation_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-saturate", dest="saturate", action="store_false",
                   help="do not clip the torques to the motor limits (the default clips, "
                        "as simulate() and gain_sweep() do)")


def _status_line(res) -> str:
    """Status, reason and the saturated fraction of a run, in words."""
    saturated = float(np.mean(np.any(res.saturated, axis=1))) if len(res.t) else 0.0
    why = f" ({res.reason})" if res.reason else ""
    return f"{res.status}{why}; torque saturated at {saturated:.0%} of the samples"


def _simulate(args: argparse.Namespace) -> None:
    import matplotlib.figure

    from .._io import atomic_write, atomic_write_json, check_destination
    from ..control import controllers as c
    from ..control.planner import minimum_jerk
    from ..io.loading import load_robot
    from ..simulation.loop import simulate
    from ..viz.plotting import plot_endpoint_path, plot_joint_angles
    from .tutorial import TUTORIAL_DISPLACEMENT, TUTORIAL_START

    check_destination(args.out / "result.npz")  # before the work, not after it
    robot = load_robot(args.robot)
    start = np.array(args.start if args.start is not None else TUTORIAL_START)
    goal = (np.array(args.goal) if args.goal is not None
            else start + np.array(TUTORIAL_DISPLACEMENT))
    ref = minimum_jerk(start, goal, args.duration)
    cls = c.controller_class(args.controller)
    limit = None if args.torque_limit is None else (
        args.torque_limit[0] if len(args.torque_limit) == 1 else args.torque_limit)
    res = simulate(robot, cls(ref, args.kp, args.kd), dt=args.dt,
                   control_period=args.control_period, control_delay=args.control_delay,
                   saturate=args.saturate, torque_limit=limit, integrator=args.integrator)
    out = args.out
    res.save(out / "result.npz")
    atomic_write_json(out / "summary.json", res.summary())
    for name, plot in (("joint_angles", plot_joint_angles), ("endpoint_path", plot_endpoint_path)):
        fig = matplotlib.figure.Figure(figsize=(7, 4.5), layout="constrained")
        plot(fig.add_subplot(), {args.controller: res})
        atomic_write(out / f"{name}.png", lambda tmp, f=fig: f.savefig(tmp, format="png"))
    err = res.tracking_error()
    print(f"{_status_line(res)}: RMS error {err.rms * 1e3:.4f} mm, max {err.max * 1e3:.4f} "
          f"mm, max closure residual {np.max(res.closure_residual):.2e} m -> {out}")


def _sweep(args: argparse.Namespace) -> None:
    import matplotlib.figure

    from .._io import atomic_write, atomic_write_json, check_destination
    from ..control.stability import critical_gain
    from ..io.loading import load_robot
    from ..simulation.sweep import SerialExecutor, gain_sweep
    from ..viz.plotting import plot_gain_sweep
    from .tutorial import SWEEP_GAINS, tutorial_reference

    check_destination(args.out / "sweep.json")  # before the work, not after it
    robot = load_robot(args.robot)
    ref = tutorial_reference()
    gains = args.gains or SWEEP_GAINS
    sweep = gain_sweep(robot, ref, gains, k=args.k, control_periods=(None, args.control_period),
                       executor=SerialExecutor() if args.serial else None, progress=True,
                       saturate=args.saturate)
    q0 = robot.inverse_kinematics(ref.start)
    threshold = critical_gain(robot, q0, args.control_period, args.k)
    out = args.out
    fig = matplotlib.figure.Figure(figsize=(8, 5), layout="constrained")
    plot_gain_sweep(fig.add_subplot(), sweep, predicted_threshold=threshold)
    atomic_write(out / "gain_sweep.png", lambda tmp: fig.savefig(tmp, format="png"))
    rows = [r._asdict() for r in sweep.rows]
    atomic_write_json(out / "sweep.json",
                      {"k": args.k, "predicted_threshold_K": threshold, "rows": rows})
    counts = ", ".join(f"{sum(r.status == s for r in sweep.rows)} {s}"
                       for s in ("ok", "unstable", "diverged"))
    saturated = max((r.saturated_fraction for r in sweep.rows), default=0.0)
    print(f"{len(rows)} runs ({counts}; torque saturated at up to {saturated:.0%} of a "
          f"run's samples); sampled loop predicted unstable above K = {threshold:.4f} -> {out}")


def _export_scene(args: argparse.Namespace) -> None:
    from ..io.loading import load_robot
    from ..simulation.loop import SimulationResult
    from ..viz.scene import export_scene

    if args.result is None:
        path = export_scene(load_robot(args.robot), args.out)
    else:
        # Without --robot the result is drawn on the robot stored in it; a --robot is
        # checked against the result (its loop must close at the result's states).
        robot = None if args.robot is None else load_robot(args.robot)
        path = export_scene(SimulationResult.load(args.result), args.out, robot=robot)
    print(f"wrote {path}")


def _workspace(args: argparse.Namespace) -> None:
    from ..io.loading import load_robot
    from ..viz.workspace_plot import save_workspace_figure

    robot = load_robot(args.robot)
    path = save_workspace_figure(robot, args.out, resolution=args.resolution)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pinfivebar`` command.

    Returns:
        0 on success; 2 on an error printed as one line on stderr (a pinfivebar error, a
        ``MemoryError`` or an ``OSError``); 130 on Ctrl-C. A bad argument is printed the
        same way and exits with ``SystemExit(2)``, as ``--help`` exits with 0.
    """
    args = _parser().parse_args(argv)
    handlers = {"tutorial": _tutorial, "simulate": _simulate, "sweep": _sweep,
                "export-scene": _export_scene, "workspace": _workspace}
    prog = f"pinfivebar {args.command}"
    try:
        handlers[args.command](args)
    except (PinFiveBarError, MemoryError, OSError) as exc:
        kind = "" if isinstance(exc, PinFiveBarError) else f"{type(exc).__name__}: "
        print(f"{prog}: error: {kind}{_one_line(exc) or type(exc).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
