"""How cost grows: duration, batch size, and the 100-run gain sweep against MuJoCo.

All on the tutorial robot and reach (after 2 s the reference holds the goal), pinfivebar
on ``sc.default_backend`` (the compiled one when it is benchmarked), MuJoCo with the PD
inside the model run by ``mujoco.rollout``:

- :func:`bench_durations`: one run of 1, 2, 10, 60 s;
- :func:`bench_batches`: N PD runs over the gain (1, 10, 100, 1000), ``simulate_batch``
  against one batched ``mujoco.rollout``, both on the same number of threads;
- :func:`bench_sweep`: the 100-run gain sweep of the tutorial (feedback and feedforward,
  50 gains each) by ``gain_sweep`` with its default executor and by ``simulate_batch``,
  against MuJoCo's batched rollout of 100 PD runs; anchors: the sweep on one thread
  (``SerialExecutor``) and on a process pool, MuJoCo's rollout on the calling thread.

Controls, initial states and the per-gain MuJoCo models are prepared outside the timed
regions; pinfivebar's time is the user's call, binding the references included.
"""

from __future__ import annotations

import concurrent.futures
import statistics
import time
from collections.abc import Callable

import mujoco
import mujoco.rollout
import numpy as np
from mjcf_bench import MujocoFiveBar
from overhead import thread_timers
from scenarios import TUTORIAL_REACH, Scenario

import pinfivebar as pf
from pinfivebar.simulation.sweep import SerialExecutor, SweepResult, gain_sweep

#: Gain range of the sweeps, K [N m/rad] (Kp = K, Kd = k K).
GAIN_RANGE = (0.01, 0.12)
#: The tutorial's ratio k = Kd / Kp [s].
K_RATIO = 100.0


def _time(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _interleaved(runs: dict[str, Callable[[], object]], repeats: int,
                 warm: bool = True) -> dict[str, float]:
    """Median wall time [s] of each run over ``repeats`` interleaved rounds.

    Also the median CPU time of the process (every thread) as ``"<name> cpu"``.
    """
    if warm:
        for fn in runs.values():
            fn()
    wall: dict[str, list[float]] = {name: [] for name in runs}
    cpu: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, fn in runs.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    return ({name: statistics.median(ts) for name, ts in wall.items()}
            | {f"{name} cpu": statistics.median(ts) for name, ts in cpu.items()})


def _rollout_pd(sc: Scenario, duration: float) -> tuple[MujocoFiveBar, np.ndarray, np.ndarray]:
    """The in-model PD MuJoCo five-bar, its start state and control for ``duration`` [s]."""
    mj = MujocoFiveBar(sc.geometry, sc.robot.model, sc.dt, pd=(sc.kp, sc.kd))
    n = int(round(duration / sc.dt))
    q_des, v_des = sc.joint_reference(sc.dt * np.arange(n + 1))
    return mj, mj.initial_state(sc.q0_tree, sc.v0_tree), mj.pd_control(q_des, v_des)[None]


def bench_durations(sc: Scenario, durations: tuple[float, ...],
                    repeats: Callable[[float], int]) -> list[dict]:
    """Wall time [s] of simulate (PD, feedforward) and MuJoCo's rollout against duration."""
    robot = sc.robots[sc.default_backend]
    rows = []
    for duration in durations:
        mj, state0, ctrl = _rollout_pd(sc, duration)
        runs = {
            "simulate": lambda d=duration: pf.simulate(robot, sc.controllers["pd"](),
                                                       duration=d),
            "feedforward": lambda d=duration: pf.simulate(
                robot, sc.controllers["feedforward"](), duration=d),
            "rollout": lambda mj=mj, s=state0, c=ctrl: mj.rollout(s, c),
        }
        row = _interleaved(runs, repeats(duration), warm=duration <= 10.0)
        rows.append({"duration": duration, "steps": ctrl.shape[1], **row,
                     "repeats": repeats(duration)})
    return rows


def bench_batches(sc: Scenario, sizes: tuple[int, ...], threads: int,
                  repeats: Callable[[int], int], warm: Callable[[int], bool]) -> list[dict]:
    """N PD runs over K: ``simulate_batch`` vs one ``mujoco.rollout``, ``threads`` each."""
    robot = sc.robots[sc.default_backend]
    reach = pf.minimum_jerk(*TUTORIAL_REACH)
    mj, state0, ctrl = _rollout_pd(sc, sc.duration)
    datas = [mujoco.MjData(mj.model) for _ in range(threads)]
    rows = []
    for size in sizes:
        gains = np.linspace(*GAIN_RANGE, size).tolist()
        models = mj.batch_models(gains, K_RATIO)
        runs = {
            "simulate_batch": lambda g=gains: pf.simulate_batch(
                robot, [pf.PDController.from_tutorial_gains(reach, k, K_RATIO) for k in g],
                threads=threads),
            "rollout": lambda m=models: mujoco.rollout.rollout(m, datas, state0, ctrl),
        }
        row = _interleaved(runs, repeats(size), warm=warm(size))
        rows.append({"size": size, **row, "repeats": repeats(size)})
    return rows


def bench_sweep(sc: Scenario, threads: int, repeats: int, details: bool = True) -> dict:
    """The 100-run gain sweep (50 gains x feedback, feedforward) against MuJoCo's 100 PD runs.

    Returns the median times [s] of each way and the settings, after checking that
    ``gain_sweep`` and ``simulate_batch`` give the same errors and that a batched rollout
    equals the single rollouts it is made of. With ``details``, also the anchors and where
    the threads' time goes (one more run of each way).
    """
    robot = sc.robots[sc.default_backend]
    reach = pf.minimum_jerk(*TUTORIAL_REACH)
    gains = np.linspace(*GAIN_RANGE, 50).tolist()
    mj, state0, ctrl = _rollout_pd(sc, sc.duration)
    mj_gains = np.linspace(*GAIN_RANGE, 100).tolist()
    models = mj.batch_models(mj_gains, K_RATIO)
    datas = [mujoco.MjData(mj.model) for _ in range(threads)]

    def sweep(executor: concurrent.futures.Executor | None = None) -> SweepResult:
        return gain_sweep(robot, reach, gains, k=K_RATIO,
                          controllers=("feedback", "feedforward"), control_periods=(None,),
                          executor=executor)

    def batch() -> list[pf.SimulationResult]:
        controllers = [cls.from_tutorial_gains(reach, k, K_RATIO)
                       for cls in (pf.PDController, pf.FeedforwardPDController) for k in gains]
        return pf.simulate_batch(robot, controllers, threads=threads)

    def pool_sweep() -> SweepResult:
        with concurrent.futures.ProcessPoolExecutor(threads) as pool:
            return sweep(pool)

    ways = {"gain_sweep": sweep, "simulate_batch": batch,
            "rollout": lambda: mujoco.rollout.rollout(models, datas, state0, ctrl)}
    wall: dict[str, list[float]] = {name: [] for name in ways}
    cpu: dict[str, list[float]] = {name: [] for name in ways}
    first: dict[str, object] = {}
    for _ in range(repeats):  # interleaved; the first round's outputs are checked
        for name, fn in ways.items():
            c0, t0 = time.process_time(), time.perf_counter()
            out = fn()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
            first.setdefault(name, out)
    rows, results = first["gain_sweep"].rows, first["simulate_batch"]
    worst = max(abs(row.rms_error - res.tracking_error().rms) for row, res in
                zip(rows, results, strict=True))
    if worst > 1e-15 or len(rows) != 100:
        raise RuntimeError(f"gain_sweep and simulate_batch disagree ({worst:.3g} m rms)")
    single = mujoco.rollout.rollout(models[37], datas[0], state0, ctrl)[0]
    if not np.array_equal(first["rollout"][0][37], single[0]):
        raise RuntimeError("a batched MuJoCo rollout differs from its single rollout")
    anchors = {}
    if details:  # one run each
        anchors = {
            "gain_sweep, SerialExecutor": _time(lambda: sweep(SerialExecutor())),
            f"gain_sweep, ProcessPoolExecutor({threads}) (pool start included)":
                _time(pool_sweep),
            "rollout, calling thread (one MjData)":
                _time(lambda: mujoco.rollout.rollout(models, datas[0], state0, ctrl)),
        }
    split = {}
    if details and robot.backend == "compiled":  # where the threads' time goes
        for name in ("gain_sweep", "simulate_batch"):
            with thread_timers() as calls:
                t0 = time.perf_counter()
                ways[name]()
                elapsed = time.perf_counter() - t0
            split[name] = {"wall": elapsed,
                           "simulate_cpu": sum(c for _, c in calls["simulate"]),
                           "engine_cpu": sum(c for _, c in calls["engine"]),
                           "engine_wall": sum(w for w, _ in calls["engine"])}
    statuses = sorted({row.status for row in rows})
    return {"times": {k: statistics.median(v) for k, v in wall.items()},
            "cpu": {k: statistics.median(v) for k, v in cpu.items()},
            "anchors": anchors, "split": split, "threads": threads, "repeats": repeats,
            "runs": len(rows), "gains": (gains[0], gains[-1], len(gains)),
            "mj_runs": len(models), "statuses": statuses}
