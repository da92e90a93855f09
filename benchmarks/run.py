"""Performance benchmark of pinfivebar against MuJoCo and hand-written baselines.

Run from the repository root::

    python benchmarks/run.py            # full run, about 2-3 minutes
    python benchmarks/run.py --quick    # fewer repeats and a smaller sweep, under 40 s

It prints markdown tables and writes them to ``benchmarks/results.md``. What is timed and
what each column means is in ``benchmarks/README.md``.

Every pinfivebar row is run once per backend, each robot loaded with
``pinfivebar.load_robot(..., backend="compiled")`` or ``backend="python"``. A backend that
this installation cannot run (``"compiled"`` missing from
``pinfivebar.available_backends()``, or ``load_robot`` refusing it with a
``pinfivebar.BackendError``) is reported on stderr and in the results, and its rows are
skipped; the Python backend is always there.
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
from pinfivebar.backends import Status
from pinfivebar.oracles.analytic import TutorialModel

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


#: The backends the pinfivebar rows are run on, in table order ("python" is always run).
BACKENDS = ("compiled", "python")


# ----------------------------------------------------------------------------- set-up
@dataclass
class Backends:
    """Which backends to benchmark, and why any of them is skipped.

    Attributes:
        wanted: Backend names asked for (``--backends``).
        skipped: Name -> reason, for every backend whose rows are skipped.
    """

    wanted: tuple[str, ...]
    skipped: dict[str, str] = field(default_factory=dict)

    def skip(self, name: str, reason: str) -> None:
        """Skip ``name``'s rows from now on, saying why on stderr (once)."""
        if name not in self.skipped:
            self.skipped[name] = reason
            print(f"benchmark: skipping the {name!r} backend rows: {reason}", file=sys.stderr)

    def load(self, path: Path | None, check: Callable[[pf.Robot], object]
             ) -> dict[str, pf.Robot]:
        """The robot at ``path`` (None: the embedded one) for every usable backend.

        ``check(robot)`` is called once on each loaded robot (a short simulation): an
        engine that loads but cannot run is skipped too.

        Raises:
            RuntimeError: If the Python backend fails, which the benchmark cannot skip.
        """
        robots = {}
        for name in self.wanted:
            if name in self.skipped:
                continue
            if name not in pf.available_backends():
                self.skip(name, "not in pinfivebar.available_backends() = "
                          f"{pf.available_backends()} (the extension was not built)")
                continue
            try:
                robot = pf.load_robot(path, backend=name)
                check(robot)
            except pf.BackendError as exc:
                self.skip(name, f"load_robot(..., backend={name!r}) raised BackendError: {exc}")
                continue
            except Exception as exc:  # noqa: BLE001 - e.g. an extension older than the package
                if name == "python":
                    raise RuntimeError(f"the Python backend failed: {exc!r}") from exc
                self.skip(name, f"the {name} backend failed with {type(exc).__name__} (not "
                          f"a BackendError; is the extension out of date? rebuild it with "
                          f"`pip install -e .`): {exc}")
                continue
            robots[name] = robot
        if "python" not in robots:
            raise RuntimeError("the benchmark needs the Python backend (--backends must "
                               "include python)")
        return robots

    def summary(self) -> str:
        """One line for the results' Machine section."""
        run = [n for n in self.wanted if n not in self.skipped]
        text = (f"available: {', '.join(pf.available_backends())}; benchmarked: "
                f"{', '.join(run)}")
        for name, reason in self.skipped.items():
            text += f"; **{name} skipped**: {reason}"
        return text


@dataclass
class Scenario:
    """One robot, one reach, one PD law, and everything precomputed for the baselines.

    ``robots`` holds the robot once per benchmarked backend; the Python one (always
    there, the package's reference implementation) sets up the baselines and the
    reference solution.
    """

    name: str
    geometry: pf.FiveBarGeometry
    urdf: Path
    robots: dict[str, pf.Robot]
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
    def robot(self) -> pf.Robot:
        """The robot on the Python backend (the reference; sets up the baselines)."""
        return self.robots["python"]

    @property
    def default_backend(self) -> str:
        """What ``backend="auto"`` picks when it can: compiled if benchmarked, else python."""
        return "compiled" if "compiled" in self.robots else "python"

    @property
    def limit(self) -> float:
        """Motor torque limit [N m]."""
        return self.geometry.motor_effort_limit


def _runs(make_controller: Callable[[], pf.Controller]) -> Callable[[pf.Robot], object]:
    """A check that a freshly loaded robot simulates (the first 10 ms of the reach)."""
    return lambda robot: pf.simulate(robot, make_controller(), duration=0.01)


def tutorial_scenario(backends: Backends) -> Scenario:
    """The tutorial reach on the embedded robot, PD with K = 0.02, k = 100."""
    reach = pf.minimum_jerk([0.273, 0.273], [0.073, 0.173], 2.0)

    def make() -> pf.Controller:
        return pf.PDController.from_tutorial_gains(reach, 0.02, 100)

    return Scenario(
        "tutorial parallelogram (gravity normal to the plane)",
        pf.FiveBarGeometry.tutorial(), pf.default_robot_path(),
        backends.load(None, _runs(make)), make, 0.02, 2.0, 2.0, analytic=TutorialModel())


def vertical_scenario(workdir: Path, backends: Backends) -> Scenario:
    """A general five-bar (motors 0.118 m apart) mounted vertically, PD Kp = 50, Kd = 1."""
    geometry = pf.FiveBarGeometry.vertical()
    urdf = geometry.write_urdf(workdir / "vertical_fivebar.urdf")
    start, goal = np.array([-0.05, 0.30]), np.array([0.08, 0.20])
    reach = pf.minimum_jerk(start, goal, 2.0)

    def make() -> pf.Controller:
        return pf.PDController(reach, 50.0, 1.0)

    robots = backends.load(urdf, _runs(make))
    for x in (start, goal):  # inside the workspace of the robot's modes, or this raises
        robots["python"].inverse_kinematics(x)
    return Scenario(
        "general five-bar, vertical (gravity in the plane)", geometry, urdf, robots, make,
        50.0, 1.0, 2.0)


# ----------------------------------------------------------------------------- engines
@dataclass
class Engine:
    """A way of simulating a scenario: ``run`` is timed, ``finish`` is not."""

    key: str
    name: str
    run: Callable[[], object]
    finish: Callable[[object], tuple[np.ndarray, np.ndarray | None]]
    timed: str
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    q: np.ndarray | None = None
    closure: np.ndarray | None = None


#: Label and row name of the pinfivebar.simulate row of each backend.
SIMULATE_ROWS = {"compiled": ("a", "(a) pinfivebar.simulate, compiled backend"),
                 "python": ("a'", "(a') pinfivebar.simulate, Python backend")}


def engines_for(sc: Scenario) -> tuple[list[Engine], MujocoFiveBar]:
    """The engines of a scenario (timing order: a, b, a', d, c, c') and the MuJoCo model.

    The pinfivebar rows are those of the benchmarked backends (see ``sc.robots``).
    """
    mj = MujocoFiveBar(sc.geometry, sc.robot.model, sc.dt)
    tree = TreeRK4(sc.urdf, sc.geometry.gravity)
    args = (sc.q_des, sc.v_des, sc.kp, sc.kd)

    def simulate_row(backend: str) -> Engine:
        robot = sc.robots[backend]
        key, name = SIMULATE_ROWS[backend]
        timed = ("everything: controller binding (reference IK), RK4, result arrays, "
                 "endpoints and closure residuals")
        return Engine(key, name, lambda: pf.simulate(robot, sc.make_controller()),
                      lambda r: (r.q, r.closure_residual), timed)

    out = [simulate_row("compiled")] if "compiled" in sc.robots else []
    out += [
        Engine("b", "(b) MuJoCo RK4 + connect",
               lambda: mj.run_pd(sc.q0_tree, sc.v0_tree, *args),
               lambda r: (r[0][:, mj.motor_index], mj.closure_residuals(r[0])),
               "the step loop with the PD in Python; reference precomputed, closure "
               "residual evaluated afterwards"),
        simulate_row("python"),
        Engine("d", "(d) pin.constraintDynamics, plain RK4",
               lambda: tree.run_pd(sc.q0_tree, sc.v0_tree, *args, sc.dt, sc.limit),
               lambda r: (r[:, tree.motor_index], tree.closure_residuals(r)),
               "the step loop; reference precomputed, closure residual evaluated "
               "afterwards"),
    ]
    if sc.analytic is not None:
        q0, v0 = sc.q_des[0], sc.v_des[0]
        out += [
            Engine("c", "(c) analytic RK4, TutorialModel (NumPy)",
                   lambda: analytic_rk4_numpy(sc.analytic, q0, v0, *args, sc.dt, sc.limit),
                   lambda r: (r, None), "the step loop; reference precomputed"),
            Engine("c'", "(c') analytic RK4, inlined floats",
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
    """Per-call times of Robot's motor-coordinate dynamics on every benchmarked backend.

    The rows hold ``row[backend, vary]`` for the backends in ``sc.robots`` only.
    """
    result = pf.simulate(sc.robot, sc.make_controller())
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
        fns = {label: getattr(robot, name) for label, robot in sc.robots.items()}
        if "compiled" in fns:
            agreement[name] = max(
                float(np.max(np.abs(fns["compiled"](*a) - fns["python"](*a))))
                / max(1e-300, float(np.max(np.abs(fns["python"](*a))))) for a in args[::4])
        row = {"name": name, "target": target}
        for label, fn in fns.items():
            for vary in (False, True):
                row[label, vary] = _per_call(fn, args, calls, repeats, vary)
        rows.append(row)
    return {"rows": rows, "agreement": agreement, "states": len(q)}


#: Names of the pieces :func:`bench_pieces` times, by role.
PIECE_DYNAMICS = "pin.constraintDynamics (one call from Python)"
PIECE_UFUNC = "NumPy ufunc on the 8-vector state (np.add, out=)"
PIECE_CONTROLLER = "PDController.torque (one call)"
PIECE_MUJOCO = "mujoco.mj_step (one RK4 step, 4 stages)"
PIECE_HOLD = ("one RK4 step of the {backend} backend (robot.implementation.hold, 4 "
              "constraintDynamics and the closure check inside)")


def bench_pieces(sc: Scenario, mj: MujocoFiveBar, calls: int, repeats: int) -> dict:
    """Per-call cost [s] of what one simulation step is made of, in each engine.

    ``pin.constraintDynamics`` is timed on the benchmark's own Pinocchio objects (the
    plain RK4 baseline's, read from the URDF); a backend's step through the backend
    protocol (``robot.implementation.hold`` for one step with a held torque) on every
    benchmarked backend.
    """
    tree = TreeRK4(sc.urdf, sc.geometry.gravity)
    model, data, cmodels, cdatas, prox = (tree.model, tree.data, tree.cmodels, tree.cdatas,
                                          tree.prox)
    q, v, tau = sc.q0_tree, np.zeros(model.nv), np.zeros(model.nv)
    y, tmp, out = np.zeros(2 * model.nq), np.zeros(2 * model.nq), np.zeros(2 * model.nq)
    controller = sc.make_controller()
    controller.bind(sc.robot, sc.times[:1])
    qm, vm = sc.q_des[0].copy(), sc.v_des[0].copy()
    mujoco.mj_resetData(mj.model, mj.data)
    mj.data.qpos[:] = mj.to_mujoco(sc.q0_tree)
    pieces = {
        PIECE_DYNAMICS:
            lambda: pin.constraintDynamics(model, data, q, v, tau, cmodels, cdatas, prox),
    }
    for backend, robot in sc.robots.items():
        pieces[PIECE_HOLD.format(backend=backend)] = _one_step(robot, sc)
    pieces |= {
        PIECE_UFUNC: lambda: np.add(y, tmp, out=out),
        PIECE_CONTROLLER: lambda: controller.torque(0.0, qm, vm),
        PIECE_MUJOCO: lambda: mujoco.mj_step(mj.model, mj.data),
    }
    cost = {name: min(timeit.repeat(fn, number=calls, repeat=repeats)) / calls
            for name, fn in pieces.items()}
    return cost


def _one_step(robot: pf.Robot, sc: Scenario) -> Callable[[], object]:
    """One RK4 step from the start state with the start's gravity torque held (protocol API).

    The buffers are laid out as ``simulate`` lays them out: ``states`` (samples, 2 nv)
    tree states, ``tips`` (samples, 6) the closure frames' positions.
    """
    impl = robot.implementation
    nv = robot.model.nv
    states, tips = np.empty((2, 2 * nv)), np.empty((2, 6))
    states[0] = np.concatenate([sc.q0_tree, sc.v0_tree])
    tau = np.zeros(nv)
    tau[robot.motor_v_idx] = robot.gravity_forces(sc.q_des[0])
    max_speed2 = 1000.0**2  # speed bound [rad/s] squared, far above one step's speeds

    def step() -> object:
        status, _ = impl.hold(states, tips, 0, 1, tau, sc.dt, max_speed2)
        return status

    status = step()
    if status != Status.OK:
        raise RuntimeError(f"one step of the {robot.backend} backend failed: {status!r}")
    return step


# ----------------------------------------------------------------------------- scaling
def bench_durations(sc: Scenario, durations: tuple[float, ...], repeats: int) -> list[dict]:
    """Wall time of simulate (on ``sc.default_backend``) and MuJoCo against the duration."""
    mj = MujocoFiveBar(sc.geometry, sc.robot.model, sc.dt)
    robot = sc.robots[sc.default_backend]
    rows = []
    for duration in durations:
        n = int(round(duration / sc.dt))
        times = sc.dt * np.arange(n + 1)
        controller = sc.make_controller()
        controller.bind(sc.robot, times)
        qd, vd = controller.samples.q, controller.samples.v
        runs = {
            "simulate": lambda duration=duration: pf.simulate(robot, sc.make_controller(),
                                                              duration=duration),
            "mujoco": lambda qd=qd, vd=vd: mj.run_pd(sc.q0_tree, sc.v0_tree, qd, vd, sc.kp,
                                                     sc.kd),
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


def _worker_init(backend: str) -> None:
    global _WORKER_ROBOT
    _WORKER_ROBOT = pf.load_robot(backend=backend)


def sweep_job(gain: float) -> tuple[float, float]:
    """One sweep point: the tutorial reach with feedback gain K; returns (K, RMS error [m]).

    Runs on the robot that ``_worker_init`` loaded in this process.
    """
    robot = _WORKER_ROBOT
    reach = pf.minimum_jerk(*_SWEEP_REACH)
    result = pf.simulate(robot, pf.PDController.from_tutorial_gains(reach, gain, 100))
    return gain, result.tracking_error().rms


def bench_sweep(sizes: tuple[int, ...], workers: int, backend: str) -> list[dict]:
    """Serial vs ProcessPoolExecutor sweeps over the feedback gain, on ``backend``."""
    rows = []
    _worker_init(backend)
    sweep_job(0.02)  # warm-up in this process
    for size in sizes:
        gains = np.linspace(0.01, 0.05, size).tolist()
        t0 = time.perf_counter()
        serial = [sweep_job(k) for k in gains]
        t_serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        with concurrent.futures.ProcessPoolExecutor(workers, initializer=_worker_init,
                                                    initargs=(backend,)) as pool:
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
    """Profiles (pyinstrument) of simulate and of Robot's per-call dynamics (not timed).

    Profiled on ``sc.default_backend`` (the compiled one if benchmarked).
    """
    from pyinstrument import Profiler

    robot = sc.robots[sc.default_backend]
    result = pf.simulate(robot, sc.make_controller())
    q, v, tau = result.q, result.v, result.tau
    on = f"{robot.backend} backend"
    jobs = {
        f"{runs} x pinfivebar.simulate (tutorial reach, {on})":
            lambda: [pf.simulate(robot, sc.make_controller()) for _ in range(runs)],
        f"{calls} x Robot.mass_matrix (varying states, {on})":
            lambda: [robot.mass_matrix(q[i % len(q)]) for i in range(calls)],
        f"{calls} x Robot.forward_dynamics (varying states, {on})":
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
    """nproc, CPU model, load and versions (main adds the backends once they are loaded)."""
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
    }


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f}"


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.1f}"


def _e(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.1e}"


def _verdict(ok: bool) -> str:
    return "**met**" if ok else "**not met**"


def _skipped_row(backend: str, columns: int) -> str:
    """A table row saying that a backend's row was skipped (the reason is under Machine)."""
    return (f"| {SIMULATE_ROWS[backend][1]} | skipped: {backend} backend not benchmarked "
            f"(see Machine) |" + " |" * (columns - 2))


def scenario_table(res: dict, lines: list[str], skipped: dict[str, str]) -> dict:
    """Append a scenario's table; return the numbers the targets are judged on.

    The targets are judged on (a), the compiled backend (what ``backend="auto"`` runs),
    or on (a') when the compiled backend was skipped.
    """
    sc, engines, q_ref, n = res["scenario"], res["engines"], res["q_ref"], res["n_steps"]
    by_key = {e.key: e for e in engines}
    mujoco_time = statistics.median(by_key["b"].times)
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
    if "compiled" in skipped:
        lines.append(_skipped_row("compiled", 9))
    for e in engines:
        med = statistics.median(e.times)
        err = float(np.max(np.abs(e.q - q_ref)))
        clo = None if e.closure is None else float(np.max(e.closure))
        scores[e.key] = (med, err, clo)
        lines.append(f"| {e.name} | {_ms(med)} | {_ms(min(e.times))} | {_ms(max(e.times))} "
                     f"| {_ms(statistics.median(e.cpu))} | {_us(med / n)} "
                     f"| {med / mujoco_time:.2f} | {_e(err)} | {_e(clo)} |")
    regions: dict[str, list[str]] = {}  # timed region -> the rows that time it
    for e in engines:
        regions.setdefault(e.timed, []).append(e.name.split()[0])
    lines += ["", "Timed region: " + "; ".join(f"{', '.join(rows)} {timed}"
                                               for timed, rows in regions.items()) + ".", ""]
    judged = "a" if "a" in scores else "a'"
    sim, mjc = scores[judged], scores["b"]
    return {"name": sc.name, "row": by_key[judged].name, "ratio": sim[0] / mujoco_time,
            "sim_err": sim[1], "mj_err": mjc[1], "sim_clo": sim[2], "mj_clo": mjc[2]}


def report(info: dict, scenarios: list[dict], calls: dict, pieces: dict, durations: list[dict],
           sweep: list[dict], args: argparse.Namespace, elapsed: float,
           backends: Backends) -> str:
    """The whole report as markdown."""
    skipped = backends.skipped
    default = scenarios[0]["scenario"].default_backend
    lines = ["# pinfivebar performance benchmark", "",
             f"`python benchmarks/run.py{' --quick' if args.quick else ''}` "
             f"({args.repeats} timed runs per engine after one warm-up, run time median; "
             f"the whole benchmark took {elapsed:.0f} s). Column meanings: "
             "benchmarks/README.md.", "", "## Machine", ""]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    lines += [f"- load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", "",
              "## One reach, side by side", ""]
    judged = [scenario_table(res, lines, skipped) for res in scenarios]

    lines += ["## Per-call motor-coordinate dynamics (tutorial robot)", "",
              f"Time per call [us] from Python, best of {args.call_repeats} x {args.calls} "
              "calls, loop overhead subtracted, input checks included. *same state*: every "
              "call at one state (both implementations cache the closed configuration, S "
              "and H of the last motor angles); *varying*: cycling through "
              f"{calls['states']} states of the reach, a new state every call (closure "
              "solve, crba, rnea each time). *compiled*: the robot loaded with "
              "`load_robot(..., backend=\"compiled\")` (what `\"auto\"` picks when it can); "
              "*pure Python*: the same robot loaded with `backend=\"python\"`.", "",
              "| function | compiled, same state | compiled, varying | pure Python, same "
              "state | pure Python, varying | target | compiled vs pure Python (max rel. "
              "diff) |",
              "|---|---:|---:|---:|---:|---:|---:|"]

    def cell(row: dict, backend: str, vary: bool) -> str:
        return _us(row[backend, vary]) if (backend, vary) in row else "skipped"

    for row in calls["rows"]:
        target = "" if row["target"] is None else f"<= {_us(row['target'])}"
        agree = calls["agreement"].get(row["name"])
        lines.append(f"| Robot.{row['name']} | {cell(row, 'compiled', False)} "
                     f"| {cell(row, 'compiled', True)} | {cell(row, 'python', False)} "
                     f"| {cell(row, 'python', True)} | {target} "
                     f"| {'n/a' if agree is None else f'{agree:.1e}'} |")
    if "compiled" in skipped:
        lines += ["", "The compiled columns are skipped: the compiled backend was not "
                  "benchmarked (see Machine)."]
    fd, uf, tq, step = (pieces[k] for k in (PIECE_DYNAMICS, PIECE_UFUNC, PIECE_CONTROLLER,
                                            PIECE_MUJOCO))
    floor_py = 4 * fd + 12 * uf + tq
    tut = scenarios[0]
    per_step = {e.key: statistics.median(e.times) / tut["n_steps"] for e in tut["engines"]}
    lines += ["", "## What one step costs", "",
              "Per call [us], best of "
              f"{args.call_repeats} x {5 * args.calls} calls (tutorial robot):", "",
              "| piece | per call [us] |", "|---|---:|"]
    rows = [f"| {name} | {_us(c)} |" for name, c in pieces.items()]
    if "compiled" in skipped:  # where its row would be, after pin.constraintDynamics
        rows.insert(1, f"| {PIECE_HOLD.format(backend='compiled')} | skipped |")
    lines += rows + [""]
    if "a" in per_step:
        lines += ["With the compiled backend a PD run is one call (`run_law`): the RK4 "
                  "stages, the sampled PD law, the closure watch and the recording run in "
                  "C++ on Pinocchio's templates, so a step costs four constraintDynamics "
                  f"evaluations and nothing of Python: {_us(per_step['a'])} us per step in "
                  "this run, whole-run overhead (reference IK, result arrays) included, "
                  f"against {_us(per_step['b'])} us for MuJoCo (`mj_step` alone: "
                  f"{_us(step)} us, plus its PD line in Python)."]
    else:
        lines += [f"The compiled backend was skipped; MuJoCo took {_us(per_step['b'])} us per "
                  f"step (`mj_step` alone: {_us(step)} us, plus its PD line in Python)."]
    py_step = per_step["a'"]
    lines += ["On the Python backend a step needs at least 4 dynamics calls from Python, 12 "
              f"NumPy operations and one controller call: {_us(floor_py)} us; measured "
              f"{_us(py_step)} us.", ""]
    lines += ["## How cost grows", "", "Against the simulated duration (tutorial robot, "
              f"simulate on the {default} backend; after 2 s the reference holds the goal):",
              "",
              "| duration [s] | steps | simulate [ms] | per step [us] | MuJoCo [ms] "
              "| per step [us] | x MuJoCo |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for row in durations:
        n = row["steps"]
        lines.append(f"| {row['duration']:g} | {n} | {_ms(row['simulate'])} "
                     f"| {_us(row['simulate'] / n)} | {_ms(row['mujoco'])} "
                     f"| {_us(row['mujoco'] / n)} | {row['simulate'] / row['mujoco']:.2f} |")
    lines += ["", f"Against the size of a sweep (tutorial reach, gain K swept over "
              f"[0.01, 0.05], each point a full `simulate` on the {default} backend), "
              "serial and on a "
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
    if "compiled" in skipped:
        lines += ["The compiled backend was skipped (see Machine): the simulate targets are "
                  "judged on (a'), the Python backend, and the per-call targets are not "
                  "judged.", ""]
    for j in judged:
        fast = j["ratio"] <= TARGET_SPEED_RATIO
        factor = j["mj_clo"] / max(j["sim_clo"], 1e-300)
        tight = factor >= TARGET_CLOSURE_FACTOR and j["sim_clo"] <= TARGET_CLOSURE
        lines.append(f"- {j['name']}, {j['row']}: simulate / MuJoCo time = {j['ratio']:.2f} "
                     f"(target <= {TARGET_SPEED_RATIO:g}): {_verdict(fast)}; "
                     f"closure {_e(j['sim_clo'])} m vs MuJoCo {_e(j['mj_clo'])} m, "
                     f"{factor:.0f}x tighter (target >= {TARGET_CLOSURE_FACTOR:g}x and "
                     f"<= {TARGET_CLOSURE:g} m): {_verdict(tight)}; "
                     f"motor error {_e(j['sim_err'])} rad vs MuJoCo {_e(j['mj_err'])} rad "
                     f"(target: as accurate): {_verdict(j['sim_err'] <= j['mj_err'])}.")
    for row in calls["rows"]:
        target = row["target"]
        if target is None or ("compiled", True) not in row:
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
    parser.add_argument("--backends", default=",".join(BACKENDS),
                        help="comma-separated pinfivebar backends to benchmark (default: "
                             f"{','.join(BACKENDS)}; python is always needed)")
    args = parser.parse_args(argv)
    wanted = tuple(name.strip() for name in args.backends.split(",") if name.strip())
    unknown = sorted(set(wanted) - set(BACKENDS))
    if unknown or "python" not in wanted:
        parser.error(f"--backends must list python and any of {list(BACKENDS)}, "
                     f"got {args.backends!r}")
    backends = Backends(tuple(name for name in BACKENDS if name in wanted))
    for name in BACKENDS:
        if name not in wanted:
            backends.skip(name, f"not asked for (--backends {args.backends})")
    if args.profile:
        text = profile_text(tutorial_scenario(backends))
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
        tutorial = tutorial_scenario(backends)
        vertical = vertical_scenario(Path(tmp), backends)
        if "compiled" in backends.skipped:  # skipped on the second robot only: on both
            tutorial.robots.pop("compiled", None)
        scenarios = [bench_scenario(tutorial, args.repeats),
                     bench_scenario(vertical, args.repeats)]
    info["pinfivebar backends"] = backends.summary()
    calls = bench_calls(tutorial, args.calls, args.call_repeats)
    pieces = bench_pieces(tutorial, scenarios[0]["mujoco"], 5 * args.calls, args.call_repeats)
    duration_rows = bench_durations(tutorial, durations, 1 if args.quick else 3)
    sweep_rows = bench_sweep(sizes, args.workers, tutorial.default_backend)
    text = report(info, scenarios, calls, pieces, duration_rows, sweep_rows, args,
                  time.perf_counter() - start, backends)
    print(text)
    args.output.write_text(text, encoding="utf-8")
    print(f"written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
