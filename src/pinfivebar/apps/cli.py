"""Command line: ``pinfivebar {tutorial,simulate,sweep,export-scene,workspace}``.

The subcommands share their option groups (:mod:`pinfivebar.apps.cli_options`: robot,
reach, controller, simulated loop, output); the robot is a file or a named family
(:mod:`pinfivebar.apps.robots`) and the inputs are resolved and recorded by
:mod:`pinfivebar.apps.inputs`. ``tutorial``, ``simulate`` and ``sweep`` write into an
output folder, which must be new, empty or hold only files the run rewrites (``--force``
deletes earlier pinfivebar outputs), and write there a strict ``summary.json`` of every
input; ``simulate --from summary.json`` repeats a run.

Every error -- a bad argument, an error of the package's family, a request larger than
the available memory, a file that cannot be read or written -- is printed as one line on
stderr with exit code 2 (no traceback); outputs are written where asked (folders are
created). ``simulate`` exits with code 1 (:data:`SATURATED_EXIT`) when its run ends
``"saturated"`` (:attr:`~pinfivebar.SimulationResult.status`: the motors were held at
their limits and missed the reference), after writing its outputs and printing the
status and its reason.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from functools import partial
from pathlib import Path
from typing import NoReturn, cast

import numpy as np

from ..exceptions import PinFiveBarError
from ..io.provenance import (
    LOOP_DEFAULTS,
    LoadedRobot,
    check_robot_files,
    robot_description,
    versions,
)
from ..tutorial.app import SWEEP_GAINS, run_tutorial, tutorial_outputs
from ..tutorial.reach import SAMPLED_PERIOD, TUTORIAL_DURATION, TUTORIAL_k
from .cli_options import (
    PD_FAMILY,
    add_controller_options,
    add_loop_options,
    add_output_options,
    add_reach_options,
    add_robot_options,
)
from .inputs import (
    SIMULATE_FORMAT,
    prepare_output_folder,
    read_simulate_inputs,
    resolve_gains,
    simulate_kwargs,
    split_loop,
)
from .robots import (
    FAMILIES,
    default_reach,
    family_files,
    resolve_robot,
)

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr, with exit code 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D102 (argparse's hook)
        _fail(self.prog, f"{message} (see {self.prog} --help)")


def _fail(prog: str, message: str) -> NoReturn:
    """Print ``prog: error: message`` as one line on stderr and exit with code 2."""
    print(f"{prog}: error: {_one_line(message)}", file=sys.stderr)
    raise SystemExit(2)


def _one_line(message: object) -> str:
    return " ".join(line.strip() for line in str(message).splitlines() if line.strip())


def _version() -> str:
    v = versions()
    return (f"pinfivebar {v['pinfivebar']} (Pinocchio {v['pinocchio']}, NumPy {v['numpy']}, "
            f"Python {v['python']})")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pinfivebar",
        description="Model, simulate and control planar five-bar robots on Pinocchio.")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tutorial", help="run the tutorial's reach: figures, summary, scene",
                       description="Simulate the tutorial's minimum-jerk reach with the "
                                   "feedback and feedforward controllers, sweep K and write "
                                   "figures, summary.json, results and scene.html.")
    add_robot_options(p)
    g = p.add_argument_group("run")
    g.add_argument("--no-scene", action="store_true",
                   help="skip the MeshCat scene (default: write scene.html)")
    g.add_argument("--serial", action="store_true",
                   help="run the sweep in this process (default: threads or processes, one "
                        "per core)")
    add_output_options(p)

    p = sub.add_parser("simulate", help="simulate one reach with one controller",
                       description="Simulate a minimum-jerk reach and save result.npz, "
                                   "summary.json (every input: the run repeats from it) and "
                                   "figures.")
    p.add_argument("--from", dest="from_", type=Path, default=None, metavar="SUMMARY",
                   help="repeat the run recorded in a simulate summary.json; options given "
                        "beside it replace the recorded ones (a --robot also the recorded "
                        "gravity, modes and reach; a --controller or any gain option also "
                        "the recorded gains) (default: none)")
    add_robot_options(p)
    add_reach_options(p)
    add_controller_options(p)
    add_loop_options(p)
    add_output_options(p)

    p = sub.add_parser("sweep", help="gain sweep of a reach",
                       description="Max endpoint error against K for controllers of the PD "
                                   "family, continuous and sampled; writes sweep.json, "
                                   "gain_sweep.png and summary.json.")
    add_robot_options(p)
    add_reach_options(p)
    g = p.add_argument_group("controllers and gains")
    g.add_argument("--controllers", nargs="+", choices=PD_FAMILY, default=None,
                   metavar="NAME", help=f"controllers to sweep, among {', '.join(PD_FAMILY)} "
                                        "(default: feedback feedforward)")
    g.add_argument("--gains", type=float, nargs="+", default=None, metavar="K",
                   help="values of K [N m/rad], kp = K, kd = k K (default: 0.01 to 0.12 "
                        "by 0.005)")
    g.add_argument("--k", type=float, default=None, dest="k", metavar="k",
                   help=f"derivative time constant k = kd / kp [s] (default: {TUTORIAL_k:g})")
    add_loop_options(p, sweep=True)
    g = p.add_argument_group("run")
    g.add_argument("--serial", action="store_true",
                   help="run in this process (default: threads or processes, one per core)")
    add_output_options(p)

    p = sub.add_parser("export-scene", help="write a MeshCat HTML scene",
                       description="Write a self-contained MeshCat HTML scene of a robot "
                                   "or of a saved simulation result (.npz).")
    add_robot_options(p)
    p.add_argument("--result", type=Path, default=None,
                   help="saved result .npz to animate (default: none, the robot at rest)")
    add_output_options(p, folder=False)

    p = sub.add_parser("workspace", help="plot the workspace and singularity curves",
                       description="Plot the reachable workspace, singularity curves and "
                                   "condition number of a five-bar.")
    add_robot_options(p)
    p.add_argument("--resolution", type=int, default=200,
                   help="grid points [-] along the longer side (default: 200)")
    add_output_options(p, folder=False)
    return parser


#: Files ``simulate`` and ``sweep`` write in their output folder (beside a family's robot).
SIMULATE_FILES = ("result.npz", "summary.json", "joint_angles.png", "endpoint_path.png")
SWEEP_FILES = ("sweep.json", "gain_sweep.png", "summary.json")
#: Format tag of the inputs a sweep records in its ``summary.json``.
SWEEP_FORMAT = "pinfivebar.sweep/1"
#: Options a simulate run records (``"arguments"``) and ``--from`` reads back.
RECORDED = ("robot", "gravity", "working_mode", "assembly_mode", "start", "goal", "duration",
            "controller", "kp", "kd", *LOOP_DEFAULTS)


def _known_outputs() -> set[str]:
    """Every file name a pinfivebar run writes in an output folder (what --force deletes)."""
    names = {*tutorial_outputs(scene=True), *SIMULATE_FILES, *SWEEP_FILES}
    return names.union(*(family_files(f) for f in FAMILIES))


def _prepare(args: argparse.Namespace, files: tuple[str, ...]) -> None:
    """Check --out before the work (see :func:`prepare_output_folder`)."""
    writes = (*files, *family_files(args.robot or "tutorial"))
    prepare_output_folder(args.out, writes, _known_outputs(), args.force)


def _robot(args: argparse.Namespace, folder) -> LoadedRobot:
    return resolve_robot(args.robot, folder, gravity=args.gravity,
                         working_mode=args.working_mode, assembly_mode=args.assembly_mode)


def _reach(args: argparse.Namespace, loaded: LoadedRobot) -> tuple[np.ndarray, np.ndarray, float]:
    """Start [m], goal [m] and duration [s]: as given, else the robot's default reach.

    A start without a goal moves by the default reach's displacement.
    """
    if args.start is not None and args.goal is not None:
        start, goal, duration = np.array(args.start), np.array(args.goal), TUTORIAL_DURATION
    else:
        d_start, d_goal, duration = default_reach(loaded)
        start = d_start if args.start is None else np.array(args.start, dtype=float)
        if args.goal is not None:
            goal = np.array(args.goal, dtype=float)
        else:
            goal = d_goal if args.start is None else start + (d_goal - d_start)
    return start, goal, duration if args.duration is None else args.duration


def _tutorial(args: argparse.Namespace) -> None:
    from ..simulation.sweep import SerialExecutor

    _prepare(args, tutorial_outputs(scene=not args.no_scene))
    loaded = _robot(args, args.out)
    res = run_tutorial(args.out, robot=loaded.robot, scene=not args.no_scene, progress=True,
                       executor=SerialExecutor() if args.serial else None,
                       robot_info=robot_description(loaded))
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


#: Exit code of ``simulate`` for a run whose status is ``"saturated"``.
SATURATED_EXIT = 1


def _status_line(res) -> str:
    """Status, reason and the saturated fraction of a run, in words."""
    saturated = float(np.mean(np.any(res.saturated, axis=1))) if len(res.t) else 0.0
    why = f" ({res.reason})" if res.reason else ""
    return f"{res.status}{why}; torque saturated at {saturated:.0%} of the samples"


def _apply_recorded(args: argparse.Namespace, arguments: dict) -> bool:
    """Fill the options not given with those recorded; True if --robot was given.

    A --robot given drops the recorded gravity, modes and reach (they were the other
    robot's); a --controller other than the recorded one, or any gain option, drops the
    recorded gains.
    """
    robot_given = args.robot is not None
    gains_given = any(getattr(args, n) is not None for n in ("K", "k", "kp", "kd")) or (
        args.controller is not None and args.controller != arguments.get("controller"))
    skip = {"gravity", "working_mode", "assembly_mode", "start", "goal"} if robot_given else set()
    if gains_given:
        skip |= {"kp", "kd"}
    for name in RECORDED:
        if name not in skip and getattr(args, name) is None and arguments.get(name) is not None:
            setattr(args, name, arguments[name])
    return robot_given


def _versions_text(names: object) -> str:
    if not isinstance(names, dict):
        return "unrecorded versions"
    return ", ".join(f"{k} {v}" for k, v in names.items())


def _simulate(args: argparse.Namespace) -> int:
    import matplotlib.figure

    from .._io import atomic_write, atomic_write_json
    from ..control.controllers import controller_class
    from ..control.planner import minimum_jerk
    from ..simulation.loop import simulate
    from ..viz.plotting import plot_endpoint_path, plot_joint_angles

    recorded = None if args.from_ is None else read_simulate_inputs(args.from_)
    robot_given = recorded is not None and _apply_recorded(args, recorded["arguments"])
    _prepare(args, SIMULATE_FILES)
    loaded = _robot(args, args.out)
    robot = loaded.robot
    if recorded is not None and not robot_given:
        check_robot_files(robot, recorded["robot"]["files_sha256"], args.from_)
    if recorded is not None and recorded.get("versions") != versions():
        print(f"pinfivebar simulate: note: {args.from_} was written with "
              f"{_versions_text(recorded.get('versions'))}; this run uses "
              f"{_versions_text(versions())}", file=sys.stderr)
    start, goal, duration = _reach(args, loaded)
    name = args.controller or "feedback"
    gains = resolve_gains(name, K=args.K, k=args.k, kp=args.kp, kd=args.kd)
    kwargs = simulate_kwargs(args, cast(float, LOOP_DEFAULTS["dt"]) if args.dt is None else args.dt)
    simulate_args, controller_args = split_loop(kwargs)
    ref = minimum_jerk(start, goal, duration)
    res = simulate(robot, controller_class(name)(ref, gains["kp"], gains["kd"],
                                                 **controller_args), **simulate_args)
    limit = kwargs["torque_limit"]
    arguments = {
        "robot": loaded.family or str(Path(loaded.name).resolve()),
        "gravity": [float(g) for g in robot.model.gravity.linear],
        "working_mode": robot.working_mode, "assembly_mode": robot.assembly_mode,
        "start": start.tolist(), "goal": goal.tolist(), "duration": float(duration),
        "controller": name, "kp": gains["kp"], "kd": gains["kd"],
        **kwargs, "torque_limit": None if limit is None else np.atleast_1d(limit).tolist()}
    inputs = {"format": SIMULATE_FORMAT, "arguments": arguments,
              "robot": robot_description(loaded),
              "reach": {"start_m": start.tolist(), "goal_m": goal.tolist(),
                        "duration_s": float(duration)},
              "controller": {"name": name, **gains}, "simulation": kwargs,
              "from": None if args.from_ is None else str(args.from_),
              "versions": versions()}
    out = args.out
    files = [res.save(out / "result.npz").name]
    for figure, plot in (("joint_angles", plot_joint_angles),
                         ("endpoint_path", plot_endpoint_path)):
        fig = matplotlib.figure.Figure(figsize=(7, 4.5), layout="constrained")
        plot(fig.add_subplot(), {name: res})
        files.append(atomic_write(out / f"{figure}.png", partial(fig.savefig, format="png")).name)
    files += [*family_files(loaded.family or ""), "summary.json"]
    atomic_write_json(out / "summary.json", {**res.summary(), "inputs": inputs, "files": files})
    err = res.tracking_error()
    if err.space == "task":
        errors = f"RMS error {err.rms * 1e3:.4f} mm, max {err.max * 1e3:.4f} mm"
    else:
        errors = f"RMS joint error {err.rms:.4g} rad, max {err.max:.4g} rad"
    print(f"{_status_line(res)}: {errors}, max closure residual "
          f"{np.max(res.closure_residual):.2e} m -> {out}")
    return SATURATED_EXIT if res.status == "saturated" else 0


def _sweep(args: argparse.Namespace) -> None:
    import matplotlib.figure

    from .._io import atomic_write, atomic_write_json
    from ..control.planner import minimum_jerk
    from ..control.stability import critical_gain
    from ..simulation.result import STATUSES
    from ..simulation.sweep import SerialExecutor, gain_sweep
    from ..viz.plotting import plot_gain_sweep

    _prepare(args, SWEEP_FILES)
    loaded = _robot(args, args.out)
    robot = loaded.robot
    start, goal, duration = _reach(args, loaded)
    ref = minimum_jerk(start, goal, duration)
    gains = list(args.gains or SWEEP_GAINS)
    k = TUTORIAL_k if args.k is None else args.k
    controllers = list(args.controllers or ("feedback", "feedforward"))
    period = SAMPLED_PERIOD if args.control_period is None else args.control_period
    loop = simulate_kwargs(args, cast(float, LOOP_DEFAULTS["dt"]) if args.dt is None else args.dt)
    loop.pop("control_period")
    sweep_args, controller_args = split_loop(loop)
    sweep = gain_sweep(robot, ref, gains, k=k, controllers=controllers,
                       control_periods=(None, period), progress=True,
                       executor=SerialExecutor() if args.serial else None, **sweep_args,
                       **controller_args)
    q0 = robot.inverse_kinematics(start)
    threshold = critical_gain(robot, q0, period, k, delay=loop["control_delay"])
    out = args.out
    fig = matplotlib.figure.Figure(figsize=(8, 5), layout="constrained")
    plot_gain_sweep(fig.add_subplot(), sweep, predicted_threshold=threshold)
    atomic_write(out / "gain_sweep.png", lambda tmp: fig.savefig(tmp, format="png"))
    rows = [r._asdict() for r in sweep.rows]
    atomic_write_json(out / "sweep.json",
                      {"k": k, "predicted_threshold_K": threshold, "rows": rows})
    counts = {s: sum(r.status == s for r in sweep.rows) for s in STATUSES}
    inputs = {"format": SWEEP_FORMAT, "robot": robot_description(loaded),
              "reach": {"start_m": start.tolist(), "goal_m": goal.tolist(),
                        "duration_s": float(duration)},
              "controllers": controllers, "gains_K": gains, "k": k,
              "units": {"K": "N m/rad", "k": "s"},
              "simulation": {**loop, "control_periods": [0.0, period]},
              "versions": versions()}
    files = ["sweep.json", "gain_sweep.png", *family_files(loaded.family or ""), "summary.json"]
    atomic_write_json(out / "summary.json",
                      {"inputs": inputs, "runs": counts, "predicted_threshold_K": threshold,
                       "files": files})
    text = ", ".join(f"{n} {s}" for s, n in counts.items())
    saturated = max((r.saturated_fraction for r in sweep.rows), default=0.0)
    print(f"{len(rows)} runs ({text}; torque saturated at up to {saturated:.0%} of a "
          f"run's samples); sampled loop predicted unstable above K = {threshold:.4f} -> {out}")


def _export_scene(args: argparse.Namespace) -> None:
    from ..simulation.result import SimulationResult
    from ..viz.scene import export_scene

    with tempfile.TemporaryDirectory(prefix="pinfivebar-robot-") as folder:
        if args.result is None:
            path = export_scene(_robot(args, folder).robot, args.out)
        else:
            # Without --robot the result is drawn on the robot stored in it; a --robot is
            # checked against the result (its loop must close at the result's states).
            robot = None if args.robot is None else _robot(args, folder).robot
            path = export_scene(SimulationResult.load(args.result), args.out, robot=robot)
    print(f"wrote {path}")


def _workspace(args: argparse.Namespace) -> None:
    from ..viz.workspace_plot import save_workspace_figure

    with tempfile.TemporaryDirectory(prefix="pinfivebar-robot-") as folder:
        path = save_workspace_figure(_robot(args, folder).robot, args.out,
                                     resolution=args.resolution)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pinfivebar`` command.

    Returns:
        0 on success; 1 (:data:`SATURATED_EXIT`) for a ``simulate`` run whose status
        is ``"saturated"``; 2 on an error printed as one line on stderr (a pinfivebar error, a
        ``MemoryError`` or an ``OSError``); 130 on Ctrl-C. A bad argument is printed the
        same way and exits with ``SystemExit(2)``, as ``--help`` exits with 0.
    """
    args = _parser().parse_args(argv)
    handlers = {"tutorial": _tutorial, "simulate": _simulate, "sweep": _sweep,
                "export-scene": _export_scene, "workspace": _workspace}
    prog = f"pinfivebar {args.command}"
    try:
        code = handlers[args.command](args)
    except (PinFiveBarError, MemoryError, OSError) as exc:
        kind = "" if isinstance(exc, PinFiveBarError) else f"{type(exc).__name__}: "
        print(f"{prog}: error: {kind}{_one_line(exc) or type(exc).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
