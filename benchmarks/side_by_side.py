"""One reach, every engine: timed interleaved in one process and scored against DOP853.

Rows (timing order a, r, e, f, a', e', f', b, d, c, c'):

- (a) / (a') ``pinfivebar.simulate(robot, PDController(...))`` on the compiled / Python
  backend; (e) / (e') the same with ``FeedforwardPDController``; (f) / (f') with
  ``ComputedTorqueController``: everything a user's call does is timed;
- (r) MuJoCo's native rollout, the bar: the PD inside the model, ``mujoco.rollout`` runs
  the whole reach in C (the control sequence precomputed outside the timed region);
- (b) MuJoCo stepped from Python with the PD in Python; (d) ``pin.constraintDynamics``
  in a plain RK4 loop; (c) / (c') the analytic model's RK4 (tutorial robot only).

Every row is scored against a DOP853 solution of the law it integrates: the sampled law
held over each step (everything but (r)) or, for (r), the PD evaluated continuously
within each step with its reference sample held (MuJoCo evaluates actuators at each RK4
stage; see :mod:`mjcf_bench`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from baselines import (
    TreeRK4,
    analytic_rk4_floats,
    analytic_rk4_numpy,
    controller_law,
    pd_law,
    reference_analytic,
    reference_reduced,
)
from mjcf_bench import MujocoFiveBar, check_in_model_pd
from scenarios import LAWS, Scenario

import pinfivebar as pf

#: Label and row name of each (law, backend) pinfivebar.simulate row.
SIMULATE_ROWS = {
    ("pd", "compiled"): ("a", "(a) simulate, PDController, compiled backend"),
    ("pd", "python"): ("a'", "(a') simulate, PDController, Python backend"),
    ("feedforward", "compiled"): ("e", "(e) simulate, FeedforwardPDController, compiled"),
    ("feedforward", "python"): ("e'", "(e') simulate, FeedforwardPDController, Python"),
    ("computed-torque", "compiled"): ("f", "(f) simulate, ComputedTorqueController, compiled"),
    ("computed-torque", "python"): ("f'", "(f') simulate, ComputedTorqueController, Python"),
}
#: What each reference solution is (the "reference" column).
REFERENCES = {"pd": "PD, held", "pd-in-step": "PD, in-step",
              "feedforward": "feedforward, held", "computed-torque": "computed torque, held"}
#: Largest differences allowed by the in-model PD check [rad] (see check_in_model_pd).
IN_MODEL_PD_TOLERANCE = {"euler": 1e-9, "rollout_vs_step": 1e-12}


@dataclass
class Engine:
    """A way of simulating a scenario: ``run`` is timed, ``finish`` is not.

    ``reference`` names the reference solution the row is scored against
    (:data:`REFERENCES`).
    """

    key: str
    name: str
    run: Callable[[], object]
    finish: Callable[[object], tuple[np.ndarray, np.ndarray | None]]
    timed: str
    reference: str = "pd"
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    q: np.ndarray | None = None
    closure: np.ndarray | None = None


SIMULATE_TIMED = ("everything: controller binding (reference IK), the backend's run, result "
                  "arrays, endpoints and closure residuals")


def _simulate_row(sc: Scenario, law: str, backend: str) -> Engine:
    robot, make = sc.robots[backend], sc.controllers[law]
    key, name = SIMULATE_ROWS[law, backend]
    return Engine(key, name, lambda: pf.simulate(robot, make()),
                  lambda r: (r.q, r.closure_residual), SIMULATE_TIMED, law)


def engines_for(sc: Scenario) -> tuple[list[Engine], MujocoFiveBar]:
    """The engines of a scenario in timing order, and the torque-actuated MuJoCo model.

    The pinfivebar rows are those of the benchmarked backends (see ``sc.robots``).
    """
    mj = MujocoFiveBar(sc.geometry, sc.robot.model, sc.dt)
    mj_pd = MujocoFiveBar(sc.geometry, sc.robot.model, sc.dt, pd=(sc.kp, sc.kd))
    state0 = mj_pd.initial_state(sc.q0_tree, sc.v0_tree)
    ctrl = mj_pd.pd_control(sc.q_des, sc.v_des)
    tree = TreeRK4(sc.urdf, sc.geometry.gravity)
    args = (sc.q_des, sc.v_des, sc.kp, sc.kd)

    def mujoco_out(mjm: MujocoFiveBar, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return qpos[:, mjm.motor_index], mjm.closure_residuals(qpos)

    compiled = "compiled" in sc.robots
    out = [_simulate_row(sc, "pd", "compiled")] if compiled else []
    out.append(Engine(
        "r", "(r) MuJoCo rollout, PD in the model", lambda: mj_pd.rollout(state0, ctrl),
        lambda s: mujoco_out(mj_pd, mj_pd.qpos_history(state0, s)),
        "the mujoco.rollout call; control sequence precomputed, closure residual "
        "evaluated afterwards", "pd-in-step"))
    if compiled:
        out += [_simulate_row(sc, law, "compiled") for law in LAWS[1:]]
    out += [_simulate_row(sc, law, "python") for law in LAWS]
    out += [
        Engine("b", "(b) MuJoCo mj_step loop, PD in Python",
               lambda: mj.run_pd(sc.q0_tree, sc.v0_tree, *args),
               lambda r: mujoco_out(mj, r[0]),
               "the step loop with the PD in Python; reference precomputed, closure "
               "residual evaluated afterwards"),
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


def references_for(sc: Scenario, wanted: set[str]) -> tuple[dict[str, np.ndarray], str, float]:
    """Tight-tolerance reference motor angles per law, a description and their cost [s]."""
    t0 = time.perf_counter()
    q0, v0, n, h = sc.q_des[0], sc.v_des[0], len(sc.times), sc.dt
    pd = pd_law(sc.kp, sc.kd, sc.q_des, sc.v_des, sc.limit)
    laws: dict[str, tuple[Callable, bool]] = {"pd": (pd, False), "pd-in-step": (pd, True)}
    for law in LAWS[1:]:
        controller = sc.controllers[law]()
        controller.bind(sc.robot, sc.times)
        laws[law] = (controller_law(controller, sc.times, sc.limit), False)
    refs = {}
    for key, (law, continuous) in laws.items():
        if key not in wanted:
            continue
        if sc.analytic is not None:
            refs[key] = reference_analytic(sc.analytic, q0, v0, law, n, h,
                                           continuous=continuous)
        else:
            refs[key] = reference_reduced(sc.robot, q0, v0, law, n, h, continuous=continuous)
    where = ("the analytic alpha/beta/gamma model, rtol = atol = 1e-12" if sc.analytic
             is not None else "Robot.forward_dynamics (Pinocchio, motor coordinates), "
             "rtol = atol = 1e-11")
    what = (f"solve_ivp DOP853 on {where}, one call per 1 ms step; *held*: the law "
            "evaluated at the start of the step and held (the sampled-data system of "
            "simulate), *in-step*: evaluated at every state inside the step, its reference "
            "sample held (MuJoCo's in-model PD)")
    return refs, what, time.perf_counter() - t0


def bench_scenario(sc: Scenario, repeats: int) -> dict:
    """Check the MuJoCo models, time every engine (interleaved) and score its output."""
    engines, mj = engines_for(sc)
    rng = np.random.default_rng(42)
    dm, dg = mj.check_against(sc.robot.model, rng)
    if dm > 1e-12 or dg > 1e-10:
        raise RuntimeError(f"the MJCF does not match the URDF: |dM| = {dm:.3g}, |dg| = {dg:.3g}")
    pd_check = check_in_model_pd(sc.geometry, sc.robot.model, sc.q0_tree, sc.v0_tree,
                                 sc.q_des, sc.v_des, sc.kp, sc.kd, sc.dt)
    bad = {k: v for k, v in pd_check.items()
           if k in IN_MODEL_PD_TOLERANCE and not v <= IN_MODEL_PD_TOLERANCE[k]}
    if bad:
        raise RuntimeError(f"the in-model PD does not reproduce the Python PD: {bad} rad "
                           f"(tolerances {IN_MODEL_PD_TOLERANCE})")
    refs, ref_what, ref_cost = references_for(sc, {e.reference for e in engines})
    for e in engines:  # warm-up, and the output that is scored
        e.q, e.closure = e.finish(e.run())
    for _ in range(repeats):  # interleaved so that load changes hit every engine alike
        for e in engines:
            c0, t0 = time.process_time(), time.perf_counter()
            e.run()
            e.times.append(time.perf_counter() - t0)
            e.cpu.append(time.process_time() - c0)
    return {"scenario": sc, "engines": engines, "mujoco": mj, "refs": refs,
            "ref_what": ref_what, "ref_cost": ref_cost, "mjcf_check": (dm, dg),
            "pd_check": pd_check, "n_steps": len(sc.times) - 1}
