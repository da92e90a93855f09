"""Performance benchmark of pinfivebar against MuJoCo and hand-written baselines.

Run from the repository root::

    python benchmarks/run.py            # full run, about 2-3 minutes
    python benchmarks/run.py --quick    # fewer repeats and a smaller sweep, under 40 s

It prints markdown tables and writes them to ``benchmarks/results.md``. What is timed and
what each column means is in ``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import multiprocessing
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

import pinfivebar as pf
from pinfivebar import _compiled
from pinfivebar.analytic import TutorialModel

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # running as a script puts it there already
    sys.path.insert(0, str(HERE))

from baselines import (  # noqa: E402
    TreeRK4,
    analytic_rk4_floats,
    analytic_rk4_numpy,
    reference_analytic,
    reference_reduced,
)
from mjcf_bench import MujocoFiveBar  # noqa: E402

#: Targets of the "Performance" issue.
TARGET_SPEED_RATIO = 1.0  # simulate time / MuJoCo time
TARGET_CLOSURE_FACTOR = 1000.0  # MuJoCo closure residual / simulate closure residual
TARGET_CLOSURE = 1e-9  # [m]
TARGET_MASS_MATRIX = 3e-6  # [s] per call
TARGET_FORWARD_DYNAMICS = 10e-6  # [s] per call


# ----------------------------------------------------------------------------- set-up
def pure_python(robot: pf.Robot) -> pf.Robot:
    """The same robot without the compiled engine (the package's Python implementation)."""
    os.environ["PINFIVEBAR_PURE_PYTHON"] = "1"
    try:
        other = robot.with_modes()
    finally:
        del os.environ["PINFIVEBAR_PURE_PYTHON"]
    return other


@dataclass
class Scenario:
    """One robot, one reach, one PD law, and everything precomputed for the baselines."""

    name: str
    geometry: pf.FiveBarGeometry
    urdf: Path
    robot: pf.Robot
    make_controller: Callable[[], pf.Controller]
    kp: float
    kd: float
    duration: float
    dt: float = 1e-3
    analytic: TutorialModel | None = None
    times: np.ndarray = field(init=False)
    q_des: np.ndarray = field(init=False)
    v_des: np.ndarray = field(init=False)
    q0_tree: np.ndarray = field(init=False)
    v0_tree: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = int(round(self.duration / self.dt))
        self.times = self.dt * np.arange(n + 1)
        controller = self.make_controller()
        controller.bind(self.robot, self.times)
        self.q_des, self.v_des = controller.samples.q, controller.samples.v
        self.q0_tree = self.robot.full_configuration(self.q_des[0])
        self.v0_tree = self.robot.null_space(self.q_des[0]) @ self.v_des[0]

    @property
    def limit(self) -> float:
        """Motor torque limit [N m]."""
        return self.geometry.motor_effort_limit


def tutorial_scenario() -> Scenario:
    """The tutorial reach on the embedded robot, PD with K = 0.02, k = 100."""
    reach = pf.minimum_jerk([0.273, 0.273], [0.073, 0.173], 2.0)
    return Scenario(
        "tutorial parallelogram (gravity normal to the plane)",
        pf.FiveBarGeometry.tutorial(), pf.default_robot_path(), pf.load_robot(),
        lambda: pf.PDController.from_tutorial_gains(reach, 0.02, 100), 0.02, 2.0, 2.0,
        analytic=TutorialModel())


def vertical_scenario(workdir: Path) -> Scenario:
    """A general five-bar (motors 0.118 m apart) mounted vertically, PD Kp = 50, Kd = 1."""
    geometry = pf.FiveBarGeometry.vertical()
    urdf = geometry.write_urdf(workdir / "vertical_fivebar.urdf")
    robot = pf.load_robot(urdf)
    start, goal = np.array([-0.05, 0.30]), np.array([0.08, 0.20])
    for x in (start, goal):  # inside the workspace of the robot's modes, or this raises
        robot.inverse_kinematics(x)
    reach = pf.minimum_jerk(start, goal, 2.0)
    return Scenario(
        "general five-bar, vertical (gravity in the plane)", geometry, urdf, robot,
        lambda: pf.PDController(reach, 50.0, 1.0), 50.0, 1.0, 2.0)


# ----------------------------------------------------------------------------- engines
@dataclass
class Engine:
    """A way of simulating a scenario: ``run`` is timed, ``finish`` is not."""

    name: str
    run: Callable[[], object]
    finish: Callable[[object], tuple[np.ndarray, np.ndarray | None]]
    timed: str
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    q: np.ndarray | None = None
    closure: np.ndarray | None = None


def engines_for(sc: Scenario) -> tuple[list[Engine], MujocoFiveBar]:
    """The engines of a scenario (pinfivebar.simulate first, MuJoCo second) and the MuJoCo model."""
    robot = sc.robot
    robot_py = pure_python(robot)
    mj = MujocoFiveBar(sc.geometry, robot.model, sc.dt)
    tree = TreeRK4(sc.urdf, sc.geometry.gravity)
    args = (sc.q_des, sc.v_des, sc.kp, sc.kd)
    out = [
        Engine("(a) pinfivebar.simulate",
               lambda: pf.simulate(robot, sc.make_controller()),
               lambda r: (r.q, r.closure_residual),
               "everything: controller binding (reference IK), RK4, result arrays, "
               "endpoints and closure residuals"),
        Engine("(b) MuJoCo RK4 + connect",
               lambda: mj.run_pd(sc.q0_tree, sc.v0_tree, *args),
               lambda r: (r[0][:, mj.motor_index], mj.closure_residuals(r[0])),
               "the step loop with the PD in Python; reference precomputed, closure "
               "residual evaluated afterwards"),
        Engine("(a') pinfivebar.simulate, pure Python",
               lambda: pf.simulate(robot_py, sc.make_controller()),
               lambda r: (r.q, r.closure_residual),
               "the same as (a), with the compiled engine switched off "
               "(PINFIVEBAR_PURE_PYTHON=1)"),
        Engine("(d) pin.constraintDynamics, plain RK4",
               lambda: tree.run_pd(sc.q0_tree, sc.v0_tree, *args, sc.dt, sc.limit),
               lambda r: (r[:, tree.motor_index], tree.closure_residuals(r)),
               "the step loop; reference precomputed, closure residual evaluated "
               "afterwards"),
    ]
    if sc.analytic is not None:
        q0, v0 = sc.q_des[0], sc.v_des[0]
        out += [
            Engine("(c) analytic RK4, TutorialModel (NumPy)",
                   lambda: analytic_rk4_numpy(sc.analytic, q0, v0, *args, sc.dt, sc.limit),
                   lambda r: (r, None), "the step loop; reference precomputed"),
            Engine("(c') analytic RK4, inlined floats",
                   lambda: analytic_rk4_floats(sc.analytic, q0, v0, *args, sc.dt, sc.limit),
                   lambda r: (r, None), "the step loop; reference precomputed"),
        ]
    return out, mj


def reference_for(sc: Scenario) -> tuple[np.ndarray, str, float]:
    """Tight-tolerance reference motor angles, a description and its cost [s]."""
    t0 = time.perf_counter()
    q0, v0 = sc.q_des[0], sc.v_des[0]
    args = (q0, v0, sc.q_des, sc.v_des, sc.kp, sc.kd, sc.dt, sc.limit)
    if sc.analytic is not None:
        q_ref = reference_analytic(sc.analytic, *args)
        what = ("solve_ivp DOP853 rtol = atol = 1e-12 on the analytic alpha/beta/gamma model, "
                "one call per 1 ms interval with the sampled PD torque held")
    else:
        q_ref = reference_reduced(sc.robot, *args)
        what = ("solve_ivp DOP853 rtol = atol = 1e-11 on Robot.forward_dynamics (Pinocchio, "
                "motor coordinates), one call per 1 ms interval with the sampled PD torque held")
    return q_ref, what, time.perf_counter() - t0


def bench_scenario(sc: Scenario, repeats: int) -> dict:
    """Time every engine (interleaved, after one warm-up run each) and score its output."""
    engines, mj = engines_for(sc)
    rng = np.random.default_rng(42)
    dm, dg = mj.check_against(sc.robot.model, rng)
    if dm > 1e-12 or dg > 1e-10:
        raise RuntimeError(f"the MJCF does not match the URDF: |dM| = {dm:.3g}, |dg| = {dg:.3g}")
    q_ref, ref_what, ref_cost = reference_for(sc)
    for e in engines:  # warm-up, and the output that is scored
        e.q, e.closure = e.finish(e.run())
    for _ in range(repeats):  # interleaved so that load changes hit every engine alike
        for e in engines:
            c0, t0 = time.process_time(), time.perf_counter()
            e.run()
            e.times.append(time.perf_counter() - t0)
            e.cpu.append(time.process_time() - c0)
    return {"scenario": sc, "engines": engines, "mujoco": mj, "q_ref": q_ref,
            "ref_what": ref_what,
            "ref_cost": ref_cost, "mjcf_check": (dm, dg), "n_steps": len(sc.times) - 1}


# ----------------------------------------------------------------------------- per call
def _per_call(fn: Callable[..., object], args: list[tuple], calls: int, repeats: int,
              vary: bool) -> float:
    """Best-of-``repeats`` time per call ``fn(*args[i])`` [s] over ``calls`` calls.

    The argument tuples are built beforehand; the cost of the loop itself is subtracted.
    """
    picks = [args[i % len(args)] for i in range(calls)] if vary else [args[0]] * calls
    best = min(timeit.repeat(lambda: [fn(*a) for a in picks], number=1, repeat=repeats))
    loop = min(timeit.repeat(lambda: [a for a in picks], number=1, repeat=repeats))
    return (best - loop) / calls


def bench_calls(sc: Scenario, calls: int, repeats: int) -> dict:
    """Per-call times of Robot's motor-coordinate dynamics, compiled and pure Python."""
    robot = sc.robot
    robot_py = pure_python(robot)
    result = pf.simulate(robot, sc.make_controller())
    step = max(1, len(result.t) // 400)
    q, v, tau = result.q[::step], result.v[::step], result.tau[::step]
    rows, agreement = [], {}
    for name, target in (("mass_matrix", TARGET_MASS_MATRIX), ("bias_forces", None),
                         ("forward_dynamics", TARGET_FORWARD_DYNAMICS),
                         ("inverse_dynamics", None), ("full_configuration", None)):
        args = [{"mass_matrix": (q[i],), "bias_forces": (q[i], v[i]),
                 "forward_dynamics": (q[i], v[i], tau[i]),
                 "inverse_dynamics": (q[i], v[i], tau[i]),
                 "full_configuration": (q[i],)}[name] for i in range(len(q))]
        fns = {label: getattr(obj, name) for label, obj in (("compiled", robot),
                                                            ("python", robot_py))}
        agreement[name] = max(
            float(np.max(np.abs(fns["compiled"](*a) - fns["python"](*a))))
            / max(1e-300, float(np.max(np.abs(fns["python"](*a))))) for a in args[::4])
        row = {"name": name, "target": target}
        for label, fn in fns.items():
            for vary in (False, True):
                row[label, vary] = _per_call(fn, args, calls, repeats, vary)
        rows.append(row)
    return {"rows": rows, "agreement": agreement, "states": len(q)}


def bench_pieces(sc: Scenario, mj: MujocoFiveBar, calls: int, repeats: int) -> dict:
    """Per-call cost [s] of what one simulation step is made of, in each engine."""
    robot = sc.robot
    model, data = robot.model, robot.model.createData()
    cmodels = robot._constraint_models
    cdatas = pin.StdVec_RigidConstraintData()
    cdatas.append(cmodels[0].createData())
    pin.initConstraintDynamics(model, data, cmodels, cdatas)
    prox = pin.ProximalSettings(1e-14, 1e-14, 1e-12, 20)
    q, v, tau = sc.q0_tree, np.zeros(model.nv), np.zeros(model.nv)
    y, tmp, out = np.zeros(2 * model.nq), np.zeros(2 * model.nq), np.zeros(2 * model.nq)
    controller = sc.make_controller()
    controller.bind(robot, sc.times[:1])
    qm, vm = sc.q_des[0].copy(), sc.v_des[0].copy()
    mujoco.mj_resetData(mj.model, mj.data)
    mj.data.qpos[:] = mj.to_mujoco(sc.q0_tree)
    engine = robot._engine
    pieces = {
        "pin.constraintDynamics (one call from Python)":
            lambda: pin.constraintDynamics(model, data, q, v, tau, cmodels, cdatas, prox),
        "the engine's constraintDynamics (one call from Python, C++ inside)":
            lambda: engine.constraint_dynamics(q, v, tau),
        "NumPy ufunc on the 8-vector state (np.add, out=)": lambda: np.add(y, tmp, out=out),
        "PDController.torque (one call)": lambda: controller.torque(0.0, qm, vm),
        "mujoco.mj_step (one RK4 step, 4 stages)": lambda: mujoco.mj_step(mj.model, mj.data),
    }
    cost = {name: min(timeit.repeat(fn, number=calls, repeat=repeats)) / calls
            for name, fn in pieces.items()}
    return cost


# ----------------------------------------------------------------------------- scaling
def bench_durations(sc: Scenario, durations: tuple[float, ...], repeats: int) -> list[dict]:
    """simulate and MuJoCo wall time against the simulated duration."""
    mj = MujocoFiveBar(sc.geometry, sc.robot.model, sc.dt)
    rows = []
    for duration in durations:
        n = int(round(duration / sc.dt))
        times = sc.dt * np.arange(n + 1)
        controller = sc.make_controller()
        controller.bind(sc.robot, times)
        qd, vd = controller.samples.q, controller.samples.v
        runs = {
            "simulate": lambda: pf.simulate(sc.robot, sc.make_controller(), duration=duration),
            "mujoco": lambda: mj.run_pd(sc.q0_tree, sc.v0_tree, qd, vd, sc.kp, sc.kd),
        }
        row = {"duration": duration, "steps": n}
        for name, fn in runs.items():
            fn()
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                ts.append(time.perf_counter() - t0)
            row[name] = statistics.median(ts)
        rows.append(row)
    return rows


_WORKER_ROBOT: pf.Robot | None = None
_SWEEP_REACH = ([0.273, 0.273], [0.073, 0.173], 2.0)


def _worker_init() -> None:
    global _WORKER_ROBOT
    _WORKER_ROBOT = pf.load_robot()


def sweep_job(gain: float) -> tuple[float, float]:
    """One sweep point: the tutorial reach with feedback gain K; returns (K, RMS error [m])."""
    robot = _WORKER_ROBOT if _WORKER_ROBOT is not None else pf.load_robot()
    reach = pf.minimum_jerk(*_SWEEP_REACH)
    result = pf.simulate(robot, pf.PDController.from_tutorial_gains(reach, gain, 100))
    return gain, result.tracking_error().rms


def bench_sweep(sizes: tuple[int, ...], workers: int) -> list[dict]:
    """Serial vs ProcessPoolExecutor sweeps over the feedback gain."""
    rows = []
    _worker_init()
    sweep_job(0.02)  # warm-up in this process
    for size in sizes:
        gains = np.linspace(0.01, 0.05, size).tolist()
        t0 = time.perf_counter()
        serial = [sweep_job(k) for k in gains]
        t_serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        with concurrent.futures.ProcessPoolExecutor(workers, initializer=_worker_init) as pool:
            list(pool.map(sweep_job, [0.02] * workers))  # start and warm every worker
            t_start = time.perf_counter() - t0
            t1 = time.perf_counter()
            chunk = max(1, size // (4 * workers))
            parallel = list(pool.map(sweep_job, gains, chunksize=chunk))
            t_warm = time.perf_counter() - t1
        t_total = time.perf_counter() - t0
        if parallel != serial:
            raise RuntimeError("the parallel sweep gave other results than the serial one")
        rows.append({"size": size, "serial": t_serial, "warm": t_warm, "start": t_start,
                     "total": t_total})
    return rows


# ----------------------------------------------------------------------------- profile
def profile_text(sc: Scenario, runs: int = 10, calls: int = 2000) -> str:
    """pyinstrument profiles of simulate and of Robot's per-call dynamics (not timed)."""
    from pyinstrument import Profiler

    robot = sc.robot
    result = pf.simulate(robot, sc.make_controller())
    q, v, tau = result.q, result.v, result.tau
    jobs = {
        f"{runs} x pinfivebar.simulate (tutorial reach)":
            lambda: [pf.simulate(robot, sc.make_controller()) for _ in range(runs)],
        f"{calls} x Robot.mass_matrix (varying states)":
            lambda: [robot.mass_matrix(q[i % len(q)]) for i in range(calls)],
        f"{calls} x Robot.forward_dynamics (varying states)":
            lambda: [robot.forward_dynamics(q[i % len(q)], v[i % len(q)], tau[i % len(q)])
                     for i in range(calls)],
    }
    parts = []
    for title, job in jobs.items():
        profiler = Profiler(interval=1e-4)
        profiler.start()
        job()
        profiler.stop()
        parts += [f"## {title}", "", profiler.output_text(unicode=False, show_all=True), ""]
    return "\n".join(parts)


# ----------------------------------------------------------------------------- report
def machine_info() -> dict[str, str]:
    """nproc, CPU model, load and versions."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "-C", str(HERE), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(HERE), "status", "--porcelain"],
                               capture_output=True, text=True, check=True).stdout.strip()
        commit += " (with uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {
        "nproc": str(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                     else os.cpu_count()),
        "CPU": cpu,
        "load average (1, 5, 15 min) at start": " ".join(f"{x:.2f}" for x in os.getloadavg()),
        "python": platform.python_version(),
        "pinocchio": pin.__version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "pinfivebar": f"{pf.__version__}, git {commit}",
        "multiprocessing start method": multiprocessing.get_start_method(),
        "compiled engine": "built (pinfivebar._engine)" if _compiled.available()
        else "NOT available: every row runs the pure-Python path",
    }


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f}"


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.1f}"


def _e(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.1e}"


def _verdict(ok: bool) -> str:
    return "**met**" if ok else "**not met**"


def scenario_table(res: dict, lines: list[str]) -> dict:
    """Append a scenario's table; return the numbers the targets are judged on."""
    sc, engines, q_ref, n = res["scenario"], res["engines"], res["q_ref"], res["n_steps"]
    mujoco_time = statistics.median(engines[1].times)
    lines += [f"### {sc.name}", "",
              f"{n} steps of {sc.dt * 1e3:g} ms, PD kp = {sc.kp:g} N m/rad, "
              f"kd = {sc.kd:g} N m s/rad at 1 kHz. Reference: {res['ref_what']} "
              f"(took {res['ref_cost']:.1f} s). MJCF check against Pinocchio: "
              f"max |M_mujoco - M_pinocchio| = {res['mjcf_check'][0]:.1e} kg m^2, "
              f"max |g_mujoco - g_pinocchio| = {res['mjcf_check'][1]:.1e} N m.", "",
              "| engine | run [ms] median | min | max | CPU [ms] median | per step [us] "
              "| x MuJoCo | max motor error [rad] | max closure residual [m] |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    scores = {}
    for e in engines:
        med = statistics.median(e.times)
        err = float(np.max(np.abs(e.q - q_ref)))
        clo = None if e.closure is None else float(np.max(e.closure))
        scores[e.name] = (med, err, clo)
        lines.append(f"| {e.name} | {_ms(med)} | {_ms(min(e.times))} | {_ms(max(e.times))} "
                     f"| {_ms(statistics.median(e.cpu))} | {_us(med / n)} "
                     f"| {med / mujoco_time:.2f} | {_e(err)} | {_e(clo)} |")
    lines += ["", "Timed region: " + "; ".join(f"{e.name.split()[0]} {e.timed}"
                                               for e in engines[:4]) + ".", ""]
    sim, mjc = scores[engines[0].name], scores[engines[1].name]
    return {"name": sc.name, "ratio": sim[0] / mujoco_time, "sim_err": sim[1],
            "mj_err": mjc[1], "sim_clo": sim[2], "mj_clo": mjc[2]}


def report(info: dict, scenarios: list[dict], calls: dict, pieces: dict, durations: list[dict],
           sweep: list[dict], args: argparse.Namespace, elapsed: float) -> str:
    """The whole report as markdown."""
    lines = ["# pinfivebar performance benchmark", "",
             f"`python benchmarks/run.py{' --quick' if args.quick else ''}` "
             f"({args.repeats} timed runs per engine after one warm-up, run time median; "
             f"the whole benchmark took {elapsed:.0f} s). Column meanings: "
             "benchmarks/README.md.", "", "## Machine", ""]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    lines += [f"- load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", "",
              "## One reach, side by side", ""]
    judged = [scenario_table(res, lines) for res in scenarios]

    lines += ["## Per-call motor-coordinate dynamics (tutorial robot)", "",
              f"Time per call [us] from Python, best of {args.call_repeats} x {args.calls} "
              "calls, loop overhead subtracted, input checks included. *same state*: every "
              "call at one state (both implementations cache the closed configuration, S "
              "and H of the last motor angles); *varying*: cycling through "
              f"{calls['states']} states of the reach, a new state every call (closure "
              "solve, crba, rnea each time). *compiled*: Robot with the compiled engine (the "
              "default); *pure Python*: the same Robot with PINFIVEBAR_PURE_PYTHON=1.", "",
              "| function | compiled, same state | compiled, varying | pure Python, same "
              "state | pure Python, varying | target | compiled vs pure Python (max rel. "
              "diff) |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for row in calls["rows"]:
        target = "" if row["target"] is None else f"<= {_us(row['target'])}"
        lines.append(f"| Robot.{row['name']} | {_us(row['compiled', False])} "
                     f"| {_us(row['compiled', True])} | {_us(row['python', False])} "
                     f"| {_us(row['python', True])} | {target} "
                     f"| {calls['agreement'][row['name']]:.1e} |")
    fd, fd_engine, uf, tq, step = pieces.values()
    floor_py = 4 * fd + 12 * uf + tq
    tut = scenarios[0]
    sim_step, mj_step, py_step = (statistics.median(tut["engines"][k].times)
                                  / tut["n_steps"] for k in (0, 1, 2))
    lines += ["", "## What one step costs", "",
              "Per call [us], best of "
              f"{args.call_repeats} x {5 * args.calls} calls (tutorial robot):", "",
              "| piece | per call [us] |", "|---|---:|"]
    lines += [f"| {name} | {_us(c)} |" for name, c in pieces.items()]
    lines += ["", "With the compiled engine a PD run is one call: the RK4 stages, the "
              "sampled PD law, the closure watch and the recording run in C++ on "
              "Pinocchio's templates, so a step costs four constraintDynamics evaluations "
              f"and nothing of Python: {_us(sim_step)} us per step in this run, whole-run "
              f"overhead (reference IK, result arrays) included, against {_us(mj_step)} us "
              f"for MuJoCo (`mj_step` alone: {_us(step)} us, plus its PD line in Python). "
              "Without the engine a step needs at least 4 dynamics calls from Python, 12 "
              f"NumPy operations and one controller call: {_us(floor_py)} us; measured "
              f"{_us(py_step)} us.", ""]
    lines += ["## How cost grows", "", "Against the simulated duration (tutorial robot; "
              "after 2 s the reference holds the goal):", "",
              "| duration [s] | steps | simulate [ms] | per step [us] | MuJoCo [ms] "
              "| per step [us] | x MuJoCo |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for row in durations:
        n = row["steps"]
        lines.append(f"| {row['duration']:g} | {n} | {_ms(row['simulate'])} "
                     f"| {_us(row['simulate'] / n)} | {_ms(row['mujoco'])} "
                     f"| {_us(row['mujoco'] / n)} | {row['simulate'] / row['mujoco']:.2f} |")
    lines += ["", f"Against the size of a sweep (tutorial reach, gain K swept over "
              f"[0.01, 0.05], each point a full `simulate`), serial and on a "
              f"ProcessPoolExecutor with {args.workers} workers. *pool, warm*: the sweep on "
              "started workers; *pool, total*: including starting them:", "",
              "| simulations | serial [s] | per sim [ms] | pool, warm [s] | pool start [s] "
              "| pool, total [s] | speed-up (warm) | speed-up per core (warm) "
              "| speed-up (total) |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in sweep:
        sp_w, sp_t = row["serial"] / row["warm"], row["serial"] / row["total"]
        lines.append(f"| {row['size']} | {row['serial']:.2f} "
                     f"| {_ms(row['serial'] / row['size'])} | {row['warm']:.2f} "
                     f"| {row['start']:.2f} | {row['total']:.2f} | {sp_w:.2f} "
                     f"| {sp_w / args.workers:.2f} | {sp_t:.2f} |")

    lines += ["", "## Targets", ""]
    for j in judged:
        fast = j["ratio"] <= TARGET_SPEED_RATIO
        factor = j["mj_clo"] / max(j["sim_clo"], 1e-300)
        tight = factor >= TARGET_CLOSURE_FACTOR and j["sim_clo"] <= TARGET_CLOSURE
        lines.append(f"- {j['name']}: simulate / MuJoCo time = {j['ratio']:.2f} "
                     f"(target <= {TARGET_SPEED_RATIO:g}): {_verdict(fast)}; "
                     f"closure {_e(j['sim_clo'])} m vs MuJoCo {_e(j['mj_clo'])} m, "
                     f"{factor:.0f}x tighter (target >= {TARGET_CLOSURE_FACTOR:g}x and "
                     f"<= {TARGET_CLOSURE:g} m): {_verdict(tight)}; "
                     f"motor error {_e(j['sim_err'])} rad vs MuJoCo {_e(j['mj_err'])} rad "
                     f"(target: as accurate): {_verdict(j['sim_err'] <= j['mj_err'])}.")
    for row in calls["rows"]:
        target = row["target"]
        if target is None:
            continue
        same, vary = row["compiled", False], row["compiled", True]
        lines.append(f"- Robot.{row['name']} <= {_us(target)} us: varying states "
                     f"{_us(vary)} us {_verdict(vary <= target)}, same state {_us(same)} us "
                     f"{_verdict(same <= target)} (pure Python: {_us(row['python', True])} / "
                     f"{_us(row['python', False])} us).")
    lines += ["", "Timings on a shared 2-core machine: other processes ran during the "
              "benchmark (see the load averages), so single numbers can move by tens of "
              "per cent between runs; the engines are timed interleaved so that a load "
              "change hits all of them, and ratios in one run are more stable than "
              "absolute times.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the tables and write them to ``--output``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="3 repeats, shorter per-call timing, sweep of 1 and 10 (< 40 s)")
    parser.add_argument("--output", type=Path, default=HERE / "results.md",
                        help="markdown file to write (default: benchmarks/results.md)")
    parser.add_argument("--workers", type=int, default=2, help="process pool size")
    parser.add_argument("--profile", action="store_true",
                        help="only write pyinstrument profiles to benchmarks/profile.txt")
    args = parser.parse_args(argv)
    if args.profile:
        text = profile_text(tutorial_scenario())
        (HERE / "profile.txt").write_text(text, encoding="utf-8")
        print(text)
        return 0
    args.repeats = 3 if args.quick else 11
    args.calls = 300 if args.quick else 2000
    args.call_repeats = 3 if args.quick else 5
    sizes = (1, 10) if args.quick else (1, 10, 100)
    durations = (1.0, 2.0, 10.0)
    start = time.perf_counter()
    info = machine_info()
    with tempfile.TemporaryDirectory() as tmp:
        tutorial = tutorial_scenario()
        scenarios = [bench_scenario(tutorial, args.repeats),
                     bench_scenario(vertical_scenario(Path(tmp)), args.repeats)]
    calls = bench_calls(tutorial, args.calls, args.call_repeats)
    pieces = bench_pieces(tutorial, scenarios[0]["mujoco"], 5 * args.calls, args.call_repeats)
    duration_rows = bench_durations(tutorial, durations, 1 if args.quick else 3)
    sweep_rows = bench_sweep(sizes, args.workers)
    text = report(info, scenarios, calls, pieces, duration_rows, sweep_rows, args,
                  time.perf_counter() - start)
    print(text)
    args.output.write_text(text, encoding="utf-8")
    print(f"written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
