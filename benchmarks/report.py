"""The benchmark's markdown report (``benchmarks/results.md``)."""

from __future__ import annotations

import multiprocessing
import os
import platform
import statistics
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
from overhead import STAGES, TARGET_OVERHEAD
from per_call import PIECE_CONTROLLER, PIECE_DYNAMICS, PIECE_HOLD, PIECE_MUJOCO, PIECE_UFUNC
from scenarios import LAWS
from side_by_side import REFERENCES, SIMULATE_ROWS

import pinfivebar as pf

HERE = Path(__file__).resolve().parent
#: Files the benchmark writes (not counted as uncommitted changes of the code measured).
OUTPUTS = ("results.md", "scaling.png", "profile.txt")
#: Targets of issue 13: pinfivebar time / MuJoCo rollout's PD time, per law.
TARGET_RATIO = {"pd": 0.5, "feedforward": 0.7, "computed-torque": 0.7}
#: Target of issue 13: 100-run gain sweep / MuJoCo's batched rollout of 100 PD runs.
TARGET_SWEEP_RATIO = 0.7
#: Targets of the issue "Performance", kept: closure residual against MuJoCo's.
TARGET_CLOSURE_FACTOR = 1000.0  # MuJoCo closure residual / simulate closure residual
TARGET_CLOSURE = 1e-9  # [m]
#: Row label of each law's row per backend.
LAW_ROWS = {law: {backend: SIMULATE_ROWS[law, backend][0] for backend in ("compiled", "python")}
            for law in LAWS}


def machine_info() -> dict[str, str]:
    """nproc, CPU model and versions (main adds the backends once they are loaded)."""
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
        dirty = subprocess.run(  # tracked files only, this benchmark's outputs aside
            ["git", "-C", str(HERE.parent), "status", "--porcelain", "--untracked-files=no",
             "--", ".", *(f":!benchmarks/{name}" for name in OUTPUTS)],
            capture_output=True, text=True, check=True).stdout.strip()
        commit += " (with uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {
        "nproc": str(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                     else os.cpu_count()),
        "CPU": cpu,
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


def _load(x: tuple[float, float, float]) -> str:
    return " / ".join(f"{v:.2f}" for v in x)


def scenario_table(res: dict, lines: list[str], skipped: dict[str, str]) -> dict:
    """Append a scenario's table; return the numbers the targets are judged on.

    The targets are judged on the compiled backend's rows (what ``backend="auto"`` runs),
    or on the Python backend's when the compiled one was skipped.
    """
    sc, engines, refs, n = res["scenario"], res["engines"], res["refs"], res["n_steps"]
    by_key = {e.key: e for e in engines}
    bar = statistics.median(by_key["r"].times)
    bar_cpu = statistics.median(by_key["r"].cpu)
    dm, dg = res["mjcf_check"]
    lines += [f"### {sc.name}", "",
              f"{n} steps of {sc.dt * 1e3:g} ms; PD kp = {sc.kp:g} N m/rad, kd = {sc.kd:g} "
              f"N m s/rad at 1 kHz; reference: {res['ref_what']} (took "
              f"{res['ref_cost']:.1f} s). MJCF check against Pinocchio: max |M_mujoco - "
              f"M_pinocchio| = {dm:.1e} kg m^2, max |g_mujoco - g_pinocchio| = {dg:.1e} N m.",
              "",
              "| engine | reference | run [ms] median | min | max | CPU [ms] median "
              "| per step [us] | x MuJoCo rollout | x MuJoCo rollout, CPU "
              "| max motor error [rad] | max closure residual [m] |",
              "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    scores, cpus = {}, {}
    if "compiled" in skipped:
        lines.append("| (a), (e), (f): compiled backend | skipped (see Machine) |"
                     + " |" * 9)
    for e in engines:
        med = statistics.median(e.times)
        err = float(np.max(np.abs(e.q - refs[e.reference])))
        clo = None if e.closure is None else float(np.max(e.closure))
        scores[e.key] = (med, err, clo)
        cpu = cpus[e.key] = statistics.median(e.cpu)
        lines.append(f"| {e.name} | {REFERENCES[e.reference]} | {_ms(med)} "
                     f"| {_ms(min(e.times))} | {_ms(max(e.times))} "
                     f"| {_ms(cpu)} | {_us(med / n)} "
                     f"| {med / bar:.2f} | {cpu / bar_cpu:.2f} | {_e(err)} | {_e(clo)} |")
    held = float(np.max(np.abs(by_key["r"].q - refs["pd"])))
    regions: dict[str, list[str]] = {}  # timed region -> the rows that time it
    for e in engines:
        regions.setdefault(e.timed, []).append(e.name.split()[0])
    lines += ["", f"(r) against the *held* PD reference instead: {_e(held)} rad (the law "
              "is evaluated at every RK4 stage, see the in-model PD check above).", "",
              "Timed region: " + "; ".join(f"{', '.join(rows)} {timed}"
                                           for timed, rows in regions.items()) + ".", ""]
    backend = "python" if "compiled" in skipped else "compiled"
    judged = {law: scores[LAW_ROWS[law][backend]] for law in LAWS}
    cpu_ratio = {law: cpus[LAW_ROWS[law][backend]] / bar_cpu for law in LAWS}
    return {"name": sc.name, "backend": backend, "bar": bar, "judged": judged,
            "cpu_ratio": cpu_ratio,
            "rollout": scores["r"], "rows": {law: by_key[LAW_ROWS[law][backend]].name
                                             for law in LAWS}}


def _pd_check(scenarios: list[dict], lines: list[str]) -> None:
    lines += ["## MuJoCo's PD inside the model against the PD in Python", "",
              "Checked before any timing, on the same reach (max |difference| of MuJoCo's "
              "joint angles over the run [rad]). *Euler*: both MJCFs with "
              "`integrator=\"Euler\"`, where the actuators are evaluated once per step, "
              "so the in-model PD and the PD in Python are the same law at the same "
              "instants (checks gains, signs, ctrl = q_d + (kd/kp) qdot_d and its "
              "indexing; the run stops above 1e-9). *rollout vs mj_step*: the RK4 rollout "
              "against `mj_step` from Python on the in-model-PD MJCF (stops above 1e-12). "
              "*RK4*: the RK4 rollout against the RK4 Python-PD loop: RK4 evaluates the "
              "actuators at each of its four stages, so the in-model PD acts on the stage "
              "states while the PD in Python is sampled once per step and held; that is "
              "a different sampled-data system, not round-off (row (r) is scored "
              "against a reference of its own law).", "",
              "| robot | Euler | rollout vs mj_step (RK4) | RK4: in-model vs Python PD |",
              "|---|---:|---:|---:|"]
    for res in scenarios:
        c = res["pd_check"]
        lines.append(f"| {res['scenario'].short} | {_e(c['euler'])} "
                     f"| {_e(c['rollout_vs_step'])} | {_e(c['rk4'])} |")
    lines.append("")


def _overhead(rows: list[dict], backend: str, lines: list[str]) -> None:
    laws = [row["law"] for row in rows]
    lines += ["## Overhead outside the integration loop", "",
              f"`simulate` on the tutorial reach, {backend} backend, {rows[0]['runs']} runs "
              "per law (interleaved), median per run [ms]. *inside*: the backend's one call "
              "that integrates the run (`run_model_law`, which runs every built-in law, "
              "the PD included), timed around the call; *outside* = simulate - inside; "
              "the stages are timed by wrapping the functions `simulate` calls (the "
              "indented ones are parts of the stage above them, *(rest)* what the stage "
              "spends outside its listed parts; *other* = outside - bind - assemble). "
              f"Target: outside <= {_ms(TARGET_OVERHEAD)} ms per run.", "",
              "| stage [ms per run] | " + " | ".join(laws) + " |",
              "|---|" + "---:|" * len(laws)]

    def line(label: str, values: list[float]) -> None:
        lines.append(f"| {label} | " + " | ".join(f"{x * 1e3:.2f}" for x in values) + " |")

    med = [row["median"] for row in rows]
    line("simulate (whole call)", [m["total"] for m in med])
    line("inside the backend's run call", [m["inside"] for m in med])
    line("**outside** (simulate - inside)", [m["outside"] for m in med])
    line("outside, smallest of the runs", [row["outside_min"] for row in rows])
    line("outside, CPU time of the thread", [m["outside cpu"] for m in med])
    missing = rows[0]["missing"]

    def stage(label: str, depth: int) -> None:
        if label in missing:
            lines.append(f"| {'&nbsp;&nbsp;' * depth}{label} |" + " n/a (not in this "
                         "version of the library) |" * len(rows))
            return
        line("&nbsp;&nbsp;" * depth + label, [m[label] for m in med])
        children = [c for c, (_, _, above) in STAGES.items()
                    if above == label and c not in missing]
        for child in children:
            stage(child, depth + 1)
        if children:
            line("&nbsp;&nbsp;" * (depth + 1) + "(rest)",
                 [m[label] - sum(m[c] for c in children) for m in med])

    for top in ("bind", "assemble", "other"):
        stage(top, 0)
    lines.append("")


def _sweep(sweep: dict, backend: str, lines: list[str]) -> None:
    times, cpu, threads = sweep["times"], sweep["cpu"], sweep["threads"]
    g0, g1, ng = sweep["gains"]
    bar = times["rollout"]
    runs = sweep["runs"]
    executor = (f"{os.cpu_count()} threads" if backend == "compiled"
                else f"a process pool of {os.cpu_count()}")
    lines += ["## A 100-run gain sweep against MuJoCo's batched rollout", "",
              f"The tutorial reach at 1 kHz control (dt = 1 ms, 2 s): pinfivebar runs "
              f"{ng} gains K in [{g0:g}, {g1:g}] N m/rad (k = 100: Kd = 100 K) for both "
              f"the feedback and the feedforward controller, {runs} runs "
              f"(statuses: {', '.join(sweep['statuses'])}), on the {backend} backend; "
              f"MuJoCo runs {sweep['mj_runs']} PD runs over K in the same range (one "
              "MjModel per gain, prepared beforehand) in one `mujoco.rollout.rollout` "
              f"with {threads} MjData (nthread = {threads}). Medians of "
              f"{sweep['repeats']} interleaved runs (the first run's results are checked: "
              "`gain_sweep` and `simulate_batch` give the same errors, a batched rollout "
              "equals its single one); the anchors run once. *CPU*: the process's CPU "
              "time, every thread (CPU / wall = the cores actually obtained).", "",
              "| way | wall [s] | CPU [s] | per run [ms] | x MuJoCo rollout |",
              "|---|---:|---:|---:|---:|",
              f"| `gain_sweep(robot, ref, gains, controllers=('feedback', 'feedforward'), "
              f"control_periods=(None,))`, default executor ({executor}) "
              f"| {times['gain_sweep']:.2f} | {cpu['gain_sweep']:.2f} "
              f"| {_ms(times['gain_sweep'] / runs)} | {times['gain_sweep'] / bar:.2f} |",
              f"| `simulate_batch(robot, controllers, threads={threads})` "
              f"| {times['simulate_batch']:.2f} | {cpu['simulate_batch']:.2f} "
              f"| {_ms(times['simulate_batch'] / runs)} "
              f"| {times['simulate_batch'] / bar:.2f} |",
              f"| MuJoCo `rollout`, nthread = {threads} | {bar:.2f} | {cpu['rollout']:.2f} "
              f"| {_ms(bar / sweep['mj_runs'])} | 1.00 |"]
    for name, t in sweep["anchors"].items():
        n = sweep["mj_runs"] if name.startswith("rollout") else runs
        lines.append(f"| {name} | {t:.2f} | | {_ms(t / n)} | {t / bar:.2f} |")
    lines.append("")
    if sweep["split"]:
        lines += ["Where the threads' time goes (one more run of each, every `simulate` "
                  "and every backend run call timed on its thread; CPU time of the thread, "
                  "which excludes waiting for the GIL): the backend's run calls release "
                  "the GIL and can run side by side; the rest of each `simulate` (binding, "
                  "checks, result assembly) is Python holding the GIL, one thread at a "
                  f"time. With {threads} threads the wall time is at least max(all CPU / "
                  f"{threads}, the Python part).", "",
                  "| way | wall [s] | simulate CPU, all threads [s] | of which in the "
                  "backend's run calls [s] | Python outside them [s] | per run [ms] "
                  "| lower bound [s] |", "|---|---:|---:|---:|---:|---:|---:|"]
        for name, sp in sweep["split"].items():
            python = sp["simulate_cpu"] - sp["engine_cpu"]
            bound = max(sp["simulate_cpu"] / threads, python)
            lines.append(f"| `{name}` | {sp['wall']:.2f} | {sp['simulate_cpu']:.2f} "
                         f"| {sp['engine_cpu']:.2f} | {python:.2f} | {_ms(python / runs)} "
                         f"| {bound:.2f} |")
        lines.append("")


def _scaling(durations: list[dict], batches: list[dict], threads: int, backend: str,
             figure: str | None, lines: list[str]) -> None:
    lines += ["## How cost grows", "",
              f"Against the simulated duration (tutorial robot, {backend} backend; after "
              "2 s the reference holds the goal). MuJoCo: the rollout of the PD in the "
              "model:", "",
              "| duration [s] | steps | runs | simulate PD [ms] | per step [us] "
              "| simulate feedforward [ms] | MuJoCo rollout [ms] | per step [us] "
              "| PD x MuJoCo | feedforward x MuJoCo |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in durations:
        n = row["steps"]
        lines.append(f"| {row['duration']:g} | {n} | {row['repeats']} "
                     f"| {_ms(row['simulate'])} | {_us(row['simulate'] / n)} "
                     f"| {_ms(row['feedforward'])} | {_ms(row['rollout'])} "
                     f"| {_us(row['rollout'] / n)} | {row['simulate'] / row['rollout']:.2f} "
                     f"| {row['feedforward'] / row['rollout']:.2f} |")
    lines += ["", f"Against the batch size (N PD runs of the tutorial reach over K in "
              f"[0.01, 0.12], k = 100): `simulate_batch(..., threads={threads})` against one "
              f"`mujoco.rollout.rollout` of N models with {threads} MjData:", "",
              "| runs N | timed runs | simulate_batch [s] | CPU [s] | per run [ms] "
              "| MuJoCo rollout [s] | CPU [s] | per run [ms] | x MuJoCo |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in batches:
        n = row["size"]
        lines.append(f"| {n} | {row['repeats']} | {row['simulate_batch']:.3f} "
                     f"| {row['simulate_batch cpu']:.3f} "
                     f"| {_ms(row['simulate_batch'] / n)} | {row['rollout']:.3f} "
                     f"| {row['rollout cpu']:.3f} | {_ms(row['rollout'] / n)} "
                     f"| {row['simulate_batch'] / row['rollout']:.2f} |")
    lines.append("")
    if figure:
        lines += [f"![Run time against duration and batch size]({figure})", ""]


def _per_call(calls: dict, pieces: dict, scenarios: list[dict], args, skipped: dict,
              lines: list[str]) -> None:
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
        lines += ["With the compiled backend a run of a built-in law is one call: the RK4 "
                  "stages, the sampled law, the closure watch and the recording run in C++ "
                  f"on Pinocchio's templates: {_us(per_step['a'])} us per step for the PD "
                  "in this run, whole-run overhead (reference IK, result arrays) included, "
                  f"against {_us(per_step['r'])} us for MuJoCo's rollout and "
                  f"{_us(per_step['b'])} us for `mj_step` from Python with the PD in Python "
                  f"(`mj_step` alone: {_us(step)} us at the start state)."]
    lines += ["On the Python backend a step needs at least 4 dynamics calls from Python, 12 "
              f"NumPy operations and one controller call: {_us(4 * fd + 12 * uf + tq)} us; "
              f"measured {_us(per_step[LAW_ROWS['pd']['python']])} us for the PD.", ""]


def _targets(judged: list[dict], overhead: list[dict], sweep: dict, calls: dict,
             skipped: dict, lines: list[str]) -> None:
    lines += ["## Targets", ""]
    if "compiled" in skipped:
        lines += ["The compiled backend was skipped (see Machine): the targets are judged "
                  "on the Python backend's rows.", ""]
    lines += ["Issue 13 (against MuJoCo's native rollout, the PD inside the model):", ""]
    for j in judged:
        for law in LAWS:
            t, _, _ = j["judged"][law]
            ratio, target = t / j["bar"], TARGET_RATIO[law]
            lines.append(f"- {j['name']}, {j['rows'][law]}: {_ms(t)} ms / MuJoCo rollout "
                         f"{_ms(j['bar'])} ms = {ratio:.3f} (target <= {target:g}): "
                         f"{_verdict(ratio <= target)} (CPU time ratio "
                         f"{j['cpu_ratio'][law]:.3f}).")
    bar = sweep["times"]["rollout"]
    for way in ("gain_sweep", "simulate_batch"):
        t = sweep["times"][way]
        lines.append(f"- 100-run gain sweep, `{way}`: {t:.2f} s "
                     f"/ MuJoCo rollout of 100 PD runs (nthread = {sweep['threads']}) "
                     f"{bar:.2f} s = {t / bar:.3f} (target <= {TARGET_SWEEP_RATIO:g}): "
                     f"{_verdict(t / bar <= TARGET_SWEEP_RATIO)}.")
    for row in overhead:
        out = row["median"]["outside"]
        lines.append(f"- overhead outside the integration loop, {row['law']}: "
                     f"{_ms(out)} ms per run (median; min {_ms(row['outside_min'])} ms, CPU "
                     f"{_ms(row['median']['outside cpu'])} ms; "
                     f"target <= {_ms(TARGET_OVERHEAD)} ms): "
                     f"{_verdict(out <= TARGET_OVERHEAD)}.")
    lines += ["", "Kept from the issue \"Performance\" (now against the rollout):", ""]
    for j in judged:
        t, err, clo = j["judged"]["pd"]
        _, mj_err, mj_clo = j["rollout"]
        factor = mj_clo / max(clo, 1e-300)
        tight = factor >= TARGET_CLOSURE_FACTOR and clo <= TARGET_CLOSURE
        lines.append(f"- {j['name']}, {j['rows']['pd']}: closure {_e(clo)} m vs MuJoCo "
                     f"{_e(mj_clo)} m, {factor:.0f}x tighter (target >= "
                     f"{TARGET_CLOSURE_FACTOR:g}x and <= {TARGET_CLOSURE:g} m): "
                     f"{_verdict(tight)}; motor error {_e(err)} rad vs MuJoCo {_e(mj_err)} "
                     f"rad, each against its own law's reference (target: as accurate): "
                     f"{_verdict(err <= mj_err)}.")
    for row in calls["rows"]:
        target = row["target"]
        if target is None or ("compiled", True) not in row:
            continue
        same, vary = row["compiled", False], row["compiled", True]
        lines.append(f"- Robot.{row['name']} <= {_us(target)} us: varying states "
                     f"{_us(vary)} us {_verdict(vary <= target)}, same state {_us(same)} us "
                     f"{_verdict(same <= target)} (pure Python: {_us(row['python', True])} / "
                     f"{_us(row['python', False])} us).")


def report(info: dict, loads: list[tuple[str, tuple]], results: dict, args, elapsed: float,
           skipped: dict[str, str]) -> str:
    """The whole report as markdown.

    ``results`` holds ``scenarios``, ``overhead``, ``sweep``, ``durations``, ``batches``,
    ``calls``, ``pieces`` and ``figure`` (the PNG's name relative to the report, or None).
    """
    scenarios = results["scenarios"]
    backend = scenarios[0]["scenario"].default_backend
    threads = results["sweep"]["threads"]
    lines = ["# pinfivebar performance benchmark", "",
             f"`python benchmarks/run.py{' --quick' if args.quick else ''}` "
             f"({args.repeats} timed runs per engine after one warm-up in the side-by-side "
             f"tables, run time median; the whole benchmark took {elapsed:.0f} s). Column "
             "meanings: benchmarks/README.md.", "", "## Machine", ""]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    lines += ["- load average (1 / 5 / 15 min), sampled as the run went: "
              + "; ".join(f"{where} {_load(x)}" for where, x in loads), ""]
    _pd_check(scenarios, lines)
    lines += ["## One reach, side by side", ""]
    judged = [scenario_table(res, lines, skipped) for res in scenarios]
    _overhead(results["overhead"], backend, lines)
    _sweep(results["sweep"], backend, lines)
    _scaling(results["durations"], results["batches"], threads, backend, results["figure"],
             lines)
    _per_call(results["calls"], results["pieces"], scenarios, args, skipped, lines)
    _targets(judged, results["overhead"], results["sweep"], results["calls"], skipped, lines)
    lines += ["", "Timings on a shared 2-core machine: other processes ran during the "
              "benchmark (see the load averages), so single numbers can move by tens of "
              "per cent between runs; the engines are timed interleaved so that a load "
              "change hits all of them, and ratios in one run are more stable than "
              "absolute times.", ""]
    return "\n".join(lines)
