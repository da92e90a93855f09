"""What ``simulate`` spends outside the integration loop, and where (no profiler needed).

:func:`bench_overhead` runs ``pinfivebar.simulate`` on its own robot with timers around
the backend's one call (``run_model_law``, every built-in law; ``run_law`` for a user's
affine law)
and around the Python stages of a run: binding the controller (of which the reference's
inverse kinematics, ``reference_samples``) and assembling the result (of which the robot
record, the oscillation check and the assembly-mode check). The timers wrap the module
attributes ``simulate`` looks up at call time and are removed afterwards; they cost
about 1 us per wrapped call, a few per run.

:func:`profile_text` gives pyinstrument profiles of the same runs (``--profile``).
"""

from __future__ import annotations

import statistics
import time
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from scenarios import LAWS, Scenario

import pinfivebar as pf
from pinfivebar.control import controllers as controllers_module
from pinfivebar.control.planner import MinimumJerkPath
from pinfivebar.simulation import loop as loop_module

#: Target of issue 13: time outside the integration loop per run [s].
TARGET_OVERHEAD = 1e-3
#: The timed stages: label -> (owner, attribute, parent stage or None). ``owner`` is a
#: module or class, or "robot" for the benchmark robot's own method (an instance
#: attribute shadowing the class's); with several attribute names, every one that exists
#: is timed (a stage none of whose names exists, e.g. after a rename in the library, is
#: reported as missing). The top stages are "bind", "assemble" and "other"
#: (= outside - bind - assemble, not a function); a stage's parent is the label of the
#: stage it runs in.
STAGES = {
    "bind": (controllers_module.Controller, "bind", None),
    "reference_samples (the reference on the 2001-sample grid)":
        (controllers_module, "reference_samples", "bind"),
    "MinimumJerkPath.sample (task-space path)":
        (MinimumJerkPath, "sample", "reference_samples (the reference on the 2001-sample grid)"),
    "task_to_joint (closed-form inverse kinematics, speeds, accelerations, checks)":
        (controllers_module, "task_to_joint",
         "reference_samples (the reference on the 2001-sample grid)"),
    "assemble": (loop_module, "_assemble", None),
    "record_json (the robot record)": (loop_module, "record_json", "assemble"),
    "the oscillation check": (loop_module, ("command_oscillation", "first_oscillation"),
                              "assemble"),
    "_assembly_flip": (loop_module, "_assembly_flip", "assemble"),
    "SimulationResult(...)": (loop_module, "SimulationResult", "assemble"),
    "check_simulation_memory": (loop_module, "check_simulation_memory", "other"),
    "_schedule (time grid)": (loop_module, "_schedule", "other"),
    "_Run (the run's arrays)": (loop_module, "_Run", "other"),
    "initial state (Robot.full_configuration + full_velocity)":
        ("robot", ("full_configuration", "full_velocity"), "other"),
}
#: The backend calls that integrate a whole run of a built-in law.
RUN_CALLS = ("run_law", "run_model_law")


def _patch(owner: object, attr: str, wrap: Callable[[Callable], Callable],
           undo: list[Callable[[], None]]) -> None:
    """Replace ``owner.attr`` by ``wrap(owner.attr)``; ``undo`` gets the restoring step."""
    original = getattr(owner, attr)
    setattr(owner, attr, wrap(original))
    if isinstance(owner, (type, types.ModuleType)):
        undo.append(lambda: setattr(owner, attr, original))
    else:  # an instance: its own attribute shadowed the class's method
        undo.append(lambda: delattr(owner, attr))


def _accumulate(spent: dict[str, float], label: str) -> Callable[[Callable], Callable]:
    """A wrapper adding each call's wall time and thread CPU time to ``spent``.

    The wall time goes to ``spent[label]``, the CPU time to ``spent[label + " cpu"]``.
    """
    cpu_label = f"{label} cpu"

    def wrap(fn: Callable) -> Callable:
        def timed(*args, **kwargs):
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[label] += time.perf_counter() - t0
                spent[cpu_label] += time.thread_time() - c0
        return timed
    return wrap


@contextmanager
def _timers(robot: pf.Robot) -> Iterator[dict[str, float]]:
    """Accumulate the time [s] in the robot's backend run calls ("inside") and each stage."""
    labels = ["inside", *STAGES]
    spent: dict[str, float] = dict.fromkeys(labels + [f"{k} cpu" for k in labels], 0.0)
    missing: set[str] = set()
    undo: list[Callable[[], None]] = []
    try:
        for label, (owner, attrs, _) in STAGES.items():
            target = robot if owner == "robot" else owner
            found = [a for a in ((attrs,) if isinstance(attrs, str) else attrs)
                     if hasattr(target, a)]
            if not found:
                missing.add(label)
            for attr in found:
                _patch(target, attr, _accumulate(spent, label), undo)
        for attr in RUN_CALLS:  # on this robot's backend object only
            _patch(robot.implementation, attr, _accumulate(spent, "inside"), undo)
        yield spent, missing
    finally:
        for step in reversed(undo):
            step()


@contextmanager
def thread_timers() -> Iterator[dict[str, list[tuple[float, float]]]]:
    """(wall [s], this thread's CPU [s]) of every simulate and backend run call, any thread.

    Class- and module-level timers, for batches on threads, whose robots are copies made
    inside the library: ``"simulate"`` wraps ``simulate`` as ``gain_sweep`` and
    ``simulate_batch`` call it, ``"engine"`` the compiled backend's run calls (during
    which the GIL is released). The thread CPU times exclude waiting for the GIL.
    """
    from pinfivebar.backends.compiled import CompiledBackend
    from pinfivebar.simulation import batch as batch_module

    calls: dict[str, list[tuple[float, float]]] = {"simulate": [], "engine": []}

    def wrap(label: str) -> Callable[[Callable], Callable]:
        def wrapper(fn: Callable) -> Callable:
            def timed(*args, **kwargs):
                t0, c0 = time.perf_counter(), time.thread_time()
                try:
                    return fn(*args, **kwargs)
                finally:  # list.append is atomic
                    calls[label].append((time.perf_counter() - t0, time.thread_time() - c0))
            return timed
        return wrapper

    undo: list[Callable[[], None]] = []
    try:
        for attr in RUN_CALLS:
            _patch(CompiledBackend, attr, wrap("engine"), undo)
        for module in (loop_module, batch_module):
            _patch(module, "simulate", wrap("simulate"), undo)
        yield calls
    finally:
        for step in reversed(undo):
            step()


def bench_overhead(sc: Scenario, runs: int) -> list[dict]:
    """Per law: median simulate time, time inside the backend call, and the stages [s].

    Runs on a robot loaded for this purpose on ``sc.default_backend``, ``runs`` times per
    law after one warm-up, laws interleaved.
    """
    robot = pf.load_robot(sc.urdf if sc.analytic is None else None,
                          backend=sc.default_backend)
    per_law: dict[str, list[dict[str, float]]] = {law: [] for law in LAWS}
    with _timers(robot) as (spent, missing):
        for law in LAWS:
            pf.simulate(robot, sc.controllers[law]())
        for _ in range(runs):
            for law in LAWS:
                before = dict(spent)
                t0, c0 = time.perf_counter(), time.thread_time()
                pf.simulate(robot, sc.controllers[law]())
                total, total_cpu = time.perf_counter() - t0, time.thread_time() - c0
                row = {k: spent[k] - before[k] for k in spent}
                row["total"], row["total cpu"] = total, total_cpu
                row["outside"] = total - row["inside"]
                row["outside cpu"] = total_cpu - row["inside cpu"]
                row["other"] = row["outside"] - row["bind"] - row["assemble"]
                per_law[law].append(row)
    out = []
    for law, rows in per_law.items():
        med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
        out.append({"law": law, "median": med, "missing": missing,
                    "outside_min": min(r["outside"] for r in rows), "runs": runs})
    return out


def profile_text(sc: Scenario, runs: int = 10, calls: int = 2000) -> str:
    """Profiles (pyinstrument) of simulate per law and of Robot's per-call dynamics.

    Profiled on ``sc.default_backend`` (the compiled one if benchmarked).
    """
    from pyinstrument import Profiler

    robot = sc.robots[sc.default_backend]
    result = pf.simulate(robot, sc.make_controller())
    q, v, tau = result.q, result.v, result.tau
    on = f"{robot.backend} backend"
    jobs = {f"{runs} x pinfivebar.simulate, {law} (tutorial reach, {on})":
            (lambda law=law: [pf.simulate(robot, sc.controllers[law]()) for _ in range(runs)])
            for law in LAWS}
    jobs |= {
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
