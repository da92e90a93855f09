"""What a call and a step cost: Robot's dynamics per call, and the pieces of one step.

- :func:`bench_calls`: ``Robot.mass_matrix`` / ``bias_forces`` / ``forward_dynamics`` /
  ``inverse_dynamics`` / ``full_configuration`` per call from Python on every benchmarked
  backend, at one state and at a new state every call;
- :func:`bench_pieces`: one ``pin.constraintDynamics`` call, one RK4 step of each
  backend through the backend protocol, a NumPy ufunc, a controller call, ``mj_step``.
"""

from __future__ import annotations

import timeit
from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin
from baselines import TreeRK4
from mjcf_bench import MujocoFiveBar
from scenarios import Scenario

import pinfivebar as pf
from pinfivebar.backends import Status

#: Per-call targets of the issue "Performance" [s].
TARGET_MASS_MATRIX = 3e-6
TARGET_FORWARD_DYNAMICS = 10e-6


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


