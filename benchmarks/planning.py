"""Planning benchmark: ``pinfivebar.planning.time_optimal`` against toppra on Python dynamics.

Run from the repository root::

    python benchmarks/planning.py            # 21 timed runs per engine (under a minute here)
    python benchmarks/planning.py --quick    # 3 timed runs per engine

Two paths of 100 grid intervals (``grid=100``, 101 grid points), each retimed in one
process by three engines, timed interleaved (one run of each in turn, ``--repeats``
rounds after one untimed warm-up round) and summarised by medians:

- ``time_optimal(robot, path, torque_limit=..., grid=100)`` on the robot loaded with
  ``backend="compiled"`` and with ``backend="python"``: its own ``TimingReport`` gives the
  planning time (``total_time``) and the time in ``robot.path_dynamics`` calls
  (``dynamics_time``);
- toppra as a user would drive it with a pure-Python inverse dynamics: the motor angles
  at the 101 grid points (``robot.inverse_kinematics``), a joint-space
  ``toppra.SplineInterpolator`` through them, ``toppra.constraint.JointTorqueConstraint``
  whose ``inv_dyn(q, qd, qdd)`` calls ``robot.inverse_dynamics`` of the Python backend
  (one call per evaluation, three per grid point), ``JointVelocityConstraint`` at the
  robot's speed limits, ``TOPPRA(..., solver_wrapper="seidel")`` and
  ``compute_parameterization(0, 0)``; all of it is timed, and the callback is timed and
  counted.

Both durations are reported, with the largest torque each profile needs on the exact
path, sampled at 5 kHz by an independent mapping (inverse kinematics, Jacobian solves and
``Robot.motor_torque``). What each column means is in ``benchmarks/README.md``
("Planning"). It prints markdown and writes it to ``benchmarks/planning_results.md``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path as FilePath

HERE = FilePath(__file__).resolve().parent
if str(HERE) not in sys.path:  # running as a script puts it there already
    sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402
import toppra  # noqa: E402
import toppra.algorithm  # noqa: E402
import toppra.constraint  # noqa: E402
from scenarios import BACKENDS, TUTORIAL_REACH, Backends  # noqa: E402

import pinfivebar as pf  # noqa: E402
from pinfivebar.planning import Path, TimedPath, time_optimal  # noqa: E402

#: Grid intervals of every retiming (101 grid points).
GRID = 100
#: Tutorial robot: motor torque limit [N m] (the issue's reach at 0.5 N m per motor).
TUTORIAL_LIMIT = 0.5
#: Vertical (DexTAR-like) robot: via points [m], blend radius [m], torque limit [N m].
VERTICAL_POINTS = ((-0.05, 0.30), (0.03, 0.30), (0.08, 0.20))
VERTICAL_BLEND = 0.03
VERTICAL_LIMIT = 6.0
#: Sampling rate of the independent torque check of both profiles [Hz].
CHECK_RATE = 5000.0
#: The output file.
OUTPUT = HERE / "planning_results.md"


# ------------------------------------------------------------------------- the paths
@dataclass
class Case:
    """One robot and one path, loaded once per benchmarked pinfivebar backend.

    Attributes:
        name: Row label.
        what: The path and limits, in words.
        robots: The robot per benchmarked backend (``time_optimal``'s rows).
        baseline: The robot once more on the Python backend, for toppra's ``inv_dyn``
            (a robot of its own, so that no cache is shared with the pinfivebar rows).
        path: The geometric path (task space [m]).
        torque_limit: Motor torque limit [N m], both motors.
    """

    name: str
    what: str
    robots: dict[str, pf.Robot]
    baseline: pf.Robot
    path: Path
    torque_limit: float

    @property
    def speed_limit(self) -> np.ndarray:
        """Motor speed limits [rad/s]: the robot's, which ``time_optimal`` uses by default."""
        return self.baseline.velocity_limit


def _plan(robot: pf.Robot, case: Case) -> TimedPath:
    """The timed region of a pinfivebar row (its report has the times)."""
    return time_optimal(robot, case.path, torque_limit=case.torque_limit, grid=GRID)


def _case(name: str, what: str, urdf: FilePath | None, path: Path, limit: float,
          backends: Backends) -> Case:
    def check(robot: pf.Robot) -> object:  # a loaded backend must retime (warms toppra too)
        return time_optimal(robot, path, torque_limit=limit, grid=10)

    robots = backends.load(urdf, check)
    return Case(name, what, robots, pf.load_robot(urdf, backend="python"), path, limit)


def tutorial_case(backends: Backends) -> Case:
    """The tutorial reach on the embedded robot at 0.5 N m per motor."""
    start, goal, _ = TUTORIAL_REACH
    path = Path.line(start, goal)
    what = (f"`Path.line({start}, {goal})` ({path.length * 1e3:.1f} mm), torque limit "
            f"{TUTORIAL_LIMIT:g} N m")
    return _case("tutorial", what, None, path, TUTORIAL_LIMIT, backends)


def vertical_case(workdir: FilePath, backends: Backends) -> Case:
    """The DexTAR-like vertical five-bar: three via points with a blend, 6 N m."""
    urdf = pf.FiveBarGeometry.vertical().write_urdf(workdir / "v.urdf")
    points = [list(p) for p in VERTICAL_POINTS]
    path = Path.through(points, blend=VERTICAL_BLEND)
    what = (f"`Path.through({points}, blend={VERTICAL_BLEND:g})` "
            f"({path.length * 1e3:.1f} mm), torque limit {VERTICAL_LIMIT:g} N m")
    return _case("vertical", what, urdf, path, VERTICAL_LIMIT, backends)


# ------------------------------------------------------------------------- toppra
@dataclass
class ToppraRun:
    """One timed toppra retiming.

    Attributes:
        total: Wall time of the whole retiming, IK included [s].
        ik: Of which the inverse kinematics of the grid points [s].
        inv_dyn: Of which inside ``inv_dyn`` calls [s].
        calls: ``inv_dyn`` calls made.
        speed: Path speeds at the grid points [m/s].
    """

    total: float
    ik: float
    inv_dyn: float
    calls: int
    speed: np.ndarray


class ToppraBaseline:
    """toppra on a joint-space spline, its torque constraint calling Python inverse dynamics.

    Args:
        case: The robot (``case.baseline``, Python backend) and the path.
    """

    def __init__(self, case: Case) -> None:
        self.robot = case.baseline
        self.s = np.linspace(0.0, case.path.length, GRID + 1)
        self.x = case.path.sample(self.s).position  # the geometry, outside the timed region
        tau = np.full(self.robot.n_motors, case.torque_limit)
        self.torque_bounds = np.column_stack([-tau, tau])
        speed = case.speed_limit
        self.speed_bounds = np.column_stack([-speed, speed]) if np.all(np.isfinite(speed)) \
            else None
        self._calls = 0
        self._inv_dyn = 0.0

    def inv_dyn(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Motor torques [N m] at q [rad], qd [rad/s], qdd [rad/s^2]: one backend call, timed."""
        start = time.perf_counter()
        tau = self.robot.inverse_dynamics(q, qd, qdd)
        self._inv_dyn += time.perf_counter() - start
        self._calls += 1
        return tau

    def run(self) -> ToppraRun:
        """Retime the path once (the timed region: IK, spline, constraints, toppra)."""
        self._calls, self._inv_dyn = 0, 0.0
        started = time.perf_counter()
        q = np.array([self.robot.inverse_kinematics(x) for x in self.x])
        ik = time.perf_counter() - started
        spline = toppra.SplineInterpolator(self.s, q)
        constraints = [toppra.constraint.JointTorqueConstraint(
            self.inv_dyn, self.torque_bounds, np.zeros(self.robot.n_motors),
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)]
        if self.speed_bounds is not None:
            constraints.append(toppra.constraint.JointVelocityConstraint(self.speed_bounds))
        algorithm = toppra.algorithm.TOPPRA(constraints, spline, gridpoints=self.s,
                                            solver_wrapper="seidel")
        _, sd, _ = algorithm.compute_parameterization(0.0, 0.0)
        total = time.perf_counter() - started
        if sd is None or not np.all(np.isfinite(sd)):
            raise RuntimeError("toppra found no parameterization of the path")
        return ToppraRun(total, ik, self._inv_dyn, self._calls,
                         np.maximum(np.asarray(sd, dtype=float), 0.0))


def _grid_times(s: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Times at the grid points of a profile with constant s_ddot per interval [s]."""
    return np.concatenate(([0.0], np.cumsum(2.0 * np.diff(s) / (speed[:-1] + speed[1:]))))


# ------------------------------------------------------------------------- checks
def _count_dynamics(robot: pf.Robot, case: Case) -> list[int]:
    """Rows of each ``robot.path_dynamics`` call of one (untimed) ``time_optimal``."""
    rows: list[int] = []
    original = robot.path_dynamics

    def counted(s, q, dq, ddq):
        rows.append(len(s))
        return original(s, q, dq, ddq)

    robot.path_dynamics = counted  # type: ignore[method-assign]
    try:
        _plan(robot, case)
    finally:
        del robot.path_dynamics
    return rows


def _torque_ratio(robot: pf.Robot, timed: TimedPath, limit: float) -> float:
    """Largest |tau| / limit along a timed path at CHECK_RATE, by the planner-free mapping.

    q from ``inverse_kinematics``, v = J^-1 x_dot, a = J^-1 (x_ddot - J_dot v), the torque
    from ``Robot.motor_torque`` (inverse dynamics plus friction).
    """
    n = int(np.ceil(timed.duration * CHECK_RATE))
    ref = timed.sample(np.linspace(timed.start_time, timed.end_time, n + 1))
    worst = 0.0
    for x, xd, xdd in zip(ref.position, ref.velocity, ref.acceleration, strict=True):
        q = robot.inverse_kinematics(x)
        v = robot.solve_jacobian(q, xd)
        a = robot.solve_jacobian(q, xdd - robot.jacobian_derivative(q, v) @ v)
        worst = max(worst, float(np.max(np.abs(robot.motor_torque(q, v, a)))))
    return worst / limit


# ------------------------------------------------------------------------- the run
@dataclass
class Rows:
    """Everything measured on one case."""

    case: Case
    times: dict[str, list[float]] = field(default_factory=dict)     # engine -> total [s]
    dynamics: dict[str, list[float]] = field(default_factory=dict)  # engine -> in dynamics
    ik: list[float] = field(default_factory=list)
    passes: dict[str, int] = field(default_factory=dict)
    rows: dict[str, list[int]] = field(default_factory=dict)
    calls: int = 0
    plan: dict[str, TimedPath] = field(default_factory=dict)
    toppra: TimedPath | None = None
    torque_check: dict[str, float] = field(default_factory=dict)


def bench_case(case: Case, repeats: int, loads: list) -> Rows:
    """One warm-up round, then ``repeats`` interleaved rounds of every engine."""
    out = Rows(case)
    baseline = ToppraBaseline(case)
    for name in [*case.robots, "toppra"]:
        out.times[name], out.dynamics[name] = [], []
    for repeat in range(repeats + 1):
        for name, robot in case.robots.items():
            timed = _plan(robot, case)
            report = timed.report
            assert report is not None
            if repeat:
                out.times[name].append(report.total_time)
                out.dynamics[name].append(report.dynamics_time)
            else:
                out.plan[name], out.passes[name] = timed, report.passes
        run = baseline.run()
        if repeat:
            out.times["toppra"].append(run.total)
            out.dynamics["toppra"].append(run.inv_dyn)
            out.ik.append(run.ik)
        else:
            out.calls = run.calls
            out.toppra = TimedPath(case.path, baseline.s, run.speed,
                                   _grid_times(baseline.s, run.speed))
            loads.append((f"{case.name}: after the warm-up round", os.getloadavg()))
    for name, robot in case.robots.items():
        out.rows[name] = _count_dynamics(robot, case)
    checker = case.robots.get("compiled", case.robots["python"])
    out.torque_check["pinfivebar"] = _torque_ratio(checker, out.plan[next(iter(case.robots))],
                                                   case.torque_limit)
    assert out.toppra is not None  # set in the warm-up round
    out.torque_check["toppra"] = _torque_ratio(checker, out.toppra, case.torque_limit)
    return out


# ------------------------------------------------------------------------- the report
def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f}"


def _load(x: tuple[float, float, float]) -> str:
    return " / ".join(f"{v:.2f}" for v in x)


def _paired(numerators: list[float], denominators: list[float]) -> float:
    """Median of the ratios of two engines' times within each round."""
    return statistics.median(a / b for a, b in zip(numerators, denominators, strict=True))


def _shares(rows: Rows, name: str) -> float:
    """Median over the runs of (time in dynamics / planning time) of one engine."""
    return _paired(rows.dynamics[name], rows.times[name])


def machine_info(backends: Backends) -> dict[str, str]:
    """nproc, CPU model, versions and the benchmarked backends."""
    cpu = "unknown"
    try:
        for line in FilePath("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "-C", str(HERE), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(  # tracked files only, this benchmark's output aside
            ["git", "-C", str(HERE.parent), "status", "--porcelain", "--untracked-files=no",
             "--", ".", f":!benchmarks/{OUTPUT.name}"],
            capture_output=True, text=True, check=True).stdout.strip()
        commit += " (with uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {
        "nproc": str(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                     else os.cpu_count()),
        "CPU": cpu,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "toppra": importlib.metadata.version("toppra"),
        "pinfivebar": f"{pf.__version__}, git {commit}",
        "pinfivebar backends": backends.summary(),
    }


def report(results: list[Rows], info: dict, loads: list, repeats: int, quick: bool,
           elapsed: float, skipped: dict[str, str]) -> str:
    """The markdown of the whole run."""
    lines = ["# pinfivebar planning benchmark", "",
             f"`python benchmarks/planning.py{' --quick' if quick else ''}`: {repeats} timed "
             f"runs per engine after one warm-up round, the engines interleaved; medians "
             f"(the whole benchmark took {elapsed:.0f} s). Column meanings: "
             "benchmarks/README.md, section *Planning*.", "", "## Machine", ""]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    lines += ["- load average (1 / 5 / 15 min), sampled as the run went: "
              + "; ".join(f"{where} {_load(x)}" for where, x in loads), "",
              "## Paths", "",
              f"Every retiming uses `grid={GRID}` ({GRID} intervals, {GRID + 1} grid points), "
              "starts and ends at rest, and the robot's speed limits.", ""]
    for res in results:
        case = res.case
        lines.append(f"- **{case.name}**: {case.what}, speed limit "
                     f"{case.speed_limit.tolist()} rad/s.")
    lines += ["", "## `pinfivebar.planning.time_optimal`", "",
              "| robot | backend | planning [ms] median | min | max | in path_dynamics "
              "[ms] median | dynamics share | passes | path_dynamics calls (rows) "
              "| per row [us] | duration [s] |",
              "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|"]
    for res in results:
        if "compiled" in skipped:
            lines.append(f"| {res.case.name} | compiled: skipped (see Machine) |" + " |" * 9)
        for name in res.case.robots:
            t, inside = res.times[name], statistics.median(res.dynamics[name])
            lines.append(
                f"| {res.case.name} | {name} | {_ms(statistics.median(t))} | {_ms(min(t))} "
                f"| {_ms(max(t))} | {_ms(inside)} | {_shares(res, name):.0%} "
                f"| {res.passes[name]} "
                f"| {len(res.rows[name])} ({', '.join(map(str, res.rows[name]))}) "
                f"| {inside / sum(res.rows[name]) * 1e6:.1f} "
                f"| {res.plan[name].duration:.5f} |")
    first = next(iter(results[0].case.robots))
    lines += ["", "## Against toppra driven by a pure-Python inverse dynamics", "",
              "| robot | planning [ms] median | min | max | of which IK [ms] | in inv_dyn "
              "[ms] median | dynamics share | inv_dyn calls | per call [us] "
              "| pinfivebar compiled / toppra | pinfivebar python / toppra "
              "| in dynamics: compiled / toppra |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for res in results:
        t, d = res.times["toppra"], res.dynamics["toppra"]
        ratio = {name: f"{_paired(res.times[name], t):.2f}" for name in res.case.robots}
        dynamics = "skipped"
        if "compiled" in res.case.robots:
            dynamics = f"{_paired(res.dynamics['compiled'], d):.2f}"
        lines.append(
            f"| {res.case.name} | {_ms(statistics.median(t))} | {_ms(min(t))} | {_ms(max(t))} "
            f"| {_ms(statistics.median(res.ik))} | {_ms(statistics.median(d))} "
            f"| {_shares(res, 'toppra'):.0%} | {res.calls} "
            f"| {statistics.median(d) / res.calls * 1e6:.1f} "
            f"| {ratio.get('compiled', 'skipped')} | {ratio['python']} | {dynamics} |")
    lines += ["", "## Durations found", "",
              f"Both profiles on the exact path, checked at {CHECK_RATE / 1e3:g} kHz by a "
              "mapping of their own (IK, Jacobian solves, `Robot.motor_torque`). They "
              "differ a little: toppra runs once on a cubic spline through the motor "
              "angles at the grid points (its q'(s), q''(s) are the spline's, checked "
              "nowhere else), pinfivebar on the exact q'(s), q''(s) of the path, and "
              "tightens its limits until a dense check passes (*limit scale*); both time "
              "the grid with a constant s_ddot per interval. The last two columns say "
              "which profile stays within the limits between grid points.", "",
              "| robot | pinfivebar [s] | toppra [s] | toppra / pinfivebar - 1 "
              "| pinfivebar limit scale | max abs(tau) / limit: pinfivebar | toppra |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for res in results:
        ours, theirs = res.plan[first], res.toppra
        assert ours.report is not None and theirs is not None
        lines.append(f"| {res.case.name} | {ours.duration:.5f} | {theirs.duration:.5f} "
                     f"| {theirs.duration / ours.duration - 1:+.3%} "
                     f"| {ours.report.limit_scale:.4f} "
                     f"| {res.torque_check['pinfivebar']:.4f} "
                     f"| {res.torque_check['toppra']:.4f} |")
    lines += ["", "Timings on a shared 2-core machine (see the load averages): the engines "
              "are timed interleaved so that a load change hits all of them; the ratios "
              "are medians of the ratios within each round.", ""]
    return "\n".join(lines)


def _write(path: FilePath, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file beside it, then a rename)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's file is private; a plain file's mode
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the tables and write them to ``--output``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="3 timed runs per engine")
    parser.add_argument("--output", type=FilePath, default=OUTPUT,
                        help="markdown file to write (default: benchmarks/planning_results.md)")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else 21
    start = time.perf_counter()
    loads = [("start", os.getloadavg())]
    backends = Backends(BACKENDS)
    with tempfile.TemporaryDirectory() as tmp:
        cases = [tutorial_case(backends), vertical_case(FilePath(tmp), backends)]
        if "compiled" in backends.skipped:  # skipped on the second robot only: on both
            for case in cases:
                case.robots.pop("compiled", None)
        results = [bench_case(case, repeats, loads) for case in cases]
    loads.append(("end", os.getloadavg()))
    text = report(results, machine_info(backends), loads, repeats, args.quick,
                  time.perf_counter() - start, backends.skipped)
    print(text)
    _write(args.output, text)
    print(f"written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
