"""The compiled engine (``pinfivebar._engine``) against Pinocchio's Python API.

The engine rebuilds each robot's tree in C++ and runs Pinocchio's templates there. Its
references here are independent of it: Pinocchio's Python bindings on the model loaded
from the URDF (``crba``, ``rnea``, ``constraintDynamics``), the package's pure-Python
implementation of the same steps (``PINFIVEBAR_PURE_PYTHON=1``), and, through the other
test modules, the tutorial's alpha/beta/gamma and the energy checks.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import pinfivebar
from pinfivebar import (
    ClosureError,
    ComputedTorqueController,
    FeedforwardPDController,
    FiveBarGeometry,
    PDController,
    SingularityError,
    _compiled,
    minimum_jerk,
    simulate,
)

pytestmark = pytest.mark.skipif(not _compiled.available(),
                                reason="the compiled engine was not built here")

GEOMETRIES = {
    "tutorial": FiveBarGeometry.tutorial,
    "dextar": FiveBarGeometry.dextar,
    "pantograph": FiveBarGeometry.pantograph,
    "vertical": FiveBarGeometry.vertical,
}


def pure_python(robot: pinfivebar.Robot, monkeypatch) -> pinfivebar.Robot:
    """The same robot without the engine (the package's Python implementation)."""
    monkeypatch.setenv("PINFIVEBAR_PURE_PYTHON", "1")
    other = robot.with_modes()
    monkeypatch.delenv("PINFIVEBAR_PURE_PYTHON")
    assert other._engine is None
    return other


@pytest.fixture(scope="module", params=sorted(GEOMETRIES))
def geometry_robot(request, tmp_path_factory):
    """Each named geometry written to a URDF and loaded (with the engine)."""
    path = tmp_path_factory.mktemp(request.param) / "robot.urdf"
    GEOMETRIES[request.param]().write_urdf(path)
    robot = pinfivebar.load_robot(path)
    assert robot._engine is not None
    robot._test_geometry = GEOMETRIES[request.param]()
    return robot


def motor_samples(robot: pinfivebar.Robot, rng: np.random.Generator, n: int) -> np.ndarray:
    """Motor angles where the loop closes, well away from singularities (closed-form
    planar geometry of tests/conftest.py)."""
    from conftest import PlanarFiveBar

    return PlanarFiveBar(robot._test_geometry).sample(rng, n)


def test_rebuilt_tree_equals_pinocchio(geometry_robot, rng):
    """crba, rnea and constraintDynamics of the rebuilt tree equal the Python bindings'."""
    robot, engine = geometry_robot, geometry_robot._engine
    model = robot.model
    data = model.createData()
    cdata = model.createData()
    cms, cds = robot._constraint_models, robot._constraint_datas
    pin.initConstraintDynamics(model, cdata, cms, cds)
    prox = pin.ProximalSettings(1e-14, 1e-14, 1e-12, 20)
    for _ in range(20):
        q, v, a = (rng.uniform(-math.pi, math.pi, model.nv) for _ in range(3))
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        np.testing.assert_allclose(engine.tree_mass_matrix(q), m, rtol=0, atol=1e-15)
        np.testing.assert_allclose(engine.tree_rnea(q, v, a), pin.rnea(model, data, q, v, a),
                                   rtol=0, atol=1e-13)
        want = pin.constraintDynamics(model, cdata, q, v, a, cms, cds, prox)
        np.testing.assert_allclose(engine.constraint_dynamics(q, v, a), want, rtol=1e-11,
                                   atol=1e-11)


def test_motor_terms_equal_the_python_implementation(geometry_robot, monkeypatch, rng):
    """H, bias, forward and inverse dynamics at new motor angles each call, in both
    assembly modes, against the package's Python implementation (Pinocchio's bindings)."""
    for mode in ("+", "-"):
        robot = geometry_robot.with_modes(assembly_mode=mode)
        robot._test_geometry = geometry_robot._test_geometry
        ref = pure_python(robot, monkeypatch)
        for q in motor_samples(robot, rng, 15):
            v, tau, a = rng.normal(size=(3, 2))
            h = ref.mass_matrix(q)
            scale_b = 1.0 + float(np.max(np.abs(ref.bias_forces(q, v))))
            np.testing.assert_allclose(robot.mass_matrix(q), h, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(robot.bias_forces(q, v), ref.bias_forces(q, v),
                                       rtol=0, atol=1e-12 * scale_b)
            np.testing.assert_allclose(robot.inverse_dynamics(q, v, a),
                                       ref.inverse_dynamics(q, v, a), rtol=0,
                                       atol=1e-12 * scale_b)
            acc = ref.forward_dynamics(q, v, tau)
            np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), acc, rtol=1e-10,
                                       atol=1e-10 * (1.0 + float(np.max(np.abs(acc)))))
            np.testing.assert_allclose(robot._engine.full_configuration(*q),
                                       ref.full_configuration(q), rtol=0, atol=1e-12)
            got, want = robot.motor_dynamics(q, v), ref.motor_dynamics(q, v)
            for name in ("mass_matrix", "bias_forces", "jacobian", "jacobian_derivative"):
                w = getattr(want, name)
                np.testing.assert_allclose(getattr(got, name), w, rtol=0,
                                           atol=1e-12 * (1.0 + float(np.max(np.abs(w)))),
                                           err_msg=name)


def test_forward_dynamics_equals_constraint_dynamics(geometry_robot, rng):
    """Motor accelerations from the engine's H and bias equal the motor rows of Pinocchio's
    own constrained dynamics of the tree (Python bindings) at the closed state."""
    robot = geometry_robot
    model = robot.model
    data = model.createData()
    cms, cds = robot._constraint_models, robot._constraint_datas
    pin.initConstraintDynamics(model, data, cms, cds)
    prox = pin.ProximalSettings(1e-14, 1e-14, 1e-12, 20)
    for q in motor_samples(robot, rng, 10):
        v, tau = rng.normal(size=(2, 2))
        tau_tree = np.zeros(model.nv)
        tau_tree[robot.motor_v_idx] = tau
        ddq = pin.constraintDynamics(model, data, robot.full_configuration(q),
                                     robot.null_space(q) @ v, tau_tree, cms, cds, prox)
        want = ddq[robot.motor_v_idx]
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), want, rtol=1e-9,
                                   atol=1e-9 * (1.0 + float(np.max(np.abs(want)))))


def test_failures_fall_back_to_the_package_errors(tutorial_robot, general_robot,
                                                  general_reference, rng):
    """Where the engine cannot close the loop, the Python path raises the package's error."""
    coincident = np.array([0.5, 0.5])  # the tutorial's elbows coincide: type 2 singular
    with pytest.raises(SingularityError, match="type 2"):
        tutorial_robot.mass_matrix(coincident)
    with pytest.raises(SingularityError, match="type 2"):
        tutorial_robot.forward_dynamics(coincident, np.zeros(2), np.zeros(2))
    # Motor angles of the general five-bar where the distal links cannot meet (closed form).
    apart = next(q for q in rng.uniform(-math.pi, math.pi, (1000, 2))
                 if general_reference.endpoint(q) is None)
    for call in (lambda: general_robot.mass_matrix(apart),
                 lambda: general_robot.bias_forces(apart, np.ones(2)),
                 lambda: general_robot.inverse_dynamics(apart, np.ones(2), np.ones(2))):
        with pytest.raises(ClosureError, match="cannot close"):
            call()
    # The engine keeps working afterwards.
    q = np.array([1.0, 0.4])
    np.testing.assert_allclose(tutorial_robot.mass_matrix(q),
                               tutorial_robot.motor_dynamics(q, np.zeros(2)).mass_matrix,
                               rtol=1e-13)


def reach(robot: pinfivebar.Robot, duration: float = 1.0):
    """A short minimum-jerk reach from a point inside every geometry's workspace."""
    start = robot.endpoint(robot.inverse_kinematics(np.array([0.1, 0.2])))
    return minimum_jerk(start, start + np.array([-0.05, 0.04]), duration)


CASES = {
    "pd": (lambda ref: PDController.from_tutorial_gains(ref, 0.02, 100), {}),
    "pd, 10 ms, delay": (lambda ref: PDController(ref, 0.02, 2.0),
                         {"control_period": 0.01, "control_delay": 1}),
    "feedforward": (lambda ref: FeedforwardPDController(ref, 0.02, 2.0), {}),
    "computed torque, 5 ms": (lambda ref: ComputedTorqueController(ref, 400.0, 40.0),
                              {"control_period": 0.005}),
    "pd, saturated": (lambda ref: PDController.from_tutorial_gains(ref, 0.02, 100), {}),
    "feedforward, saturated": (lambda ref: FeedforwardPDController(ref, 0.02, 2.0), {}),
    "pd, unstable": (lambda ref: PDController.from_tutorial_gains(ref, 0.3, 100),
                     {"control_period": 0.01, "saturate": False}),
    "pd, speed bound": (lambda ref: PDController.from_tutorial_gains(ref, 0.3, 100),
                        {"control_period": 0.01, "saturate": False, "max_speed": 5.0,
                         "max_error": 100.0}),
}


@pytest.fixture(scope="module")
def weak_robot(tmp_path_factory):
    """The tutorial robot with 0.01 N m motors: the reach saturates them."""
    tut = FiveBarGeometry.tutorial()
    weak = FiveBarGeometry(tut.base_separation, tut.proximal_left, tut.distal_left,
                           tut.proximal_right, tut.distal_right, motor_effort_limit=0.01)
    return pinfivebar.load_robot(weak.write_urdf(tmp_path_factory.mktemp("weak") / "w.urdf"))


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_simulation_equals_the_python_loop(tutorial_robot, weak_robot, monkeypatch,
                                                    case):
    """The compiled loop and the Python loop integrate the same run to round-off: the
    affine-law path (PD), the per-period path (other controllers, delays, ZOH), clipping
    and the divergence stop."""
    make, kwargs = CASES[case]
    robot = weak_robot if "saturated" in case else tutorial_robot
    ref = reach(robot)
    python = pure_python(robot, monkeypatch)
    got = simulate(robot, make(ref), **kwargs)
    want = simulate(python, make(ref), **kwargs)
    assert (got.status, len(got.t)) == (want.status, len(want.t))
    if "saturated" in case:
        assert np.any(got.saturated) and np.max(np.abs(got.tau)) <= 0.01
    if "unstable" in case or "bound" in case:
        assert got.status == "diverged" and got.reason == want.reason
        assert got.diverged_at == want.diverged_at
    scale = 1.0 + float(np.max(np.abs(want.q)))
    np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(got.q_full, want.q_full, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(got.tau, want.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.x, want.x, rtol=0, atol=1e-11)
    assert np.max(got.closure_residual) <= 1e-9


def test_compiled_simulation_of_a_general_five_bar(general_robot, monkeypatch):
    """Motors apart, gravity in the plane, gravity-compensating controller: same run."""
    ref = reach(general_robot, 0.5)
    python = pure_python(general_robot, monkeypatch)
    make = lambda: pinfivebar.GravityCompensatedPDController(ref, 5.0, 0.5)  # noqa: E731
    got, want = simulate(general_robot, make()), simulate(python, make())
    assert got.ok and want.ok
    np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(got.x, want.x, rtol=0, atol=1e-11)


def test_compiled_projection_keeps_the_loop_closed(tutorial_robot):
    """A start state off the loop by 1e-7 m is projected at the first step (Newton on the
    passive angles); the run then stays closed."""
    ref = reach(tutorial_robot, 0.2)
    ctrl = PDController(ref, 0.02, 2.0)
    res = simulate(tutorial_robot, ctrl)
    assert res.ok and float(np.max(res.closure_residual)) <= 1e-14
    robot = tutorial_robot
    engine = robot._engine
    q_full = robot.full_configuration(res.q[0]).copy()
    q_full[robot.passive_v_idx] += 1e-7
    states = np.zeros((11, 8))
    states[0, :4] = q_full
    tips = np.zeros((11, 6))
    status, index = engine.advance(states, tips, 0, 10, np.zeros(4), 1e-3, 1e6, 1e-12)
    assert (status, index) == (_compiled.OK, 10)
    assert robot.closure_residual(states[0, :4]) <= 1e-14
    np.testing.assert_allclose(states[0, :4], robot.full_configuration(res.q[0]), atol=1e-12)
    assert max(robot.closure_residual(s[:4]) for s in states) <= 1e-12


def test_compiled_simulation_of_a_serial_robot(tmp_path, monkeypatch):
    """example-robot-data's double pendulum (no loop, gravity): the same swing, and the
    engine's tree is the URDF's (its joints are Pinocchio RX joints)."""
    import shutil
    from pathlib import Path

    from example_robot_data import getModelPath
    from example_robot_data.robots_loader import DoublePendulumLoader as Loader

    source = (Path(getModelPath(Loader.path)) / Loader.path / Loader.urdf_subpath
              / Loader.urdf_filename)
    robot = pinfivebar.load_robot(shutil.copy(source, tmp_path / Loader.urdf_filename))
    assert robot._engine is not None and not robot.is_closed
    python = pure_python(robot, monkeypatch)
    q0 = np.array([0.5, -0.3])
    hold = minimum_jerk(q0, q0 + 0.2, 1.0, space="joint")
    for make in (lambda: PDController(hold, 2.0, 0.2),
                 lambda: ComputedTorqueController(hold, 100.0, 20.0)):
        got = simulate(robot, make(), v0=[1.0, 0.0], max_error=1e6)
        want = simulate(python, make(), v0=[1.0, 0.0], max_error=1e6)
        assert got.ok and want.ok
        np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-11)
        np.testing.assert_allclose(got.v, want.v, rtol=0, atol=1e-10)


def test_engine_refused_when_the_rebuilt_tree_differs(tutorial_urdf):
    """The load-time check compares the rebuilt tree with Pinocchio's model: a model that
    differs (here one link's mass changed after loading) gets no engine."""
    robot = pinfivebar.load_robot(tutorial_urdf)
    engine = _compiled.make_engine(robot)
    assert engine is not None and _compiled._same_tree(robot, engine)
    inertia = robot.model.inertias[2]
    inertia.mass = inertia.mass * 1.5
    robot.model.inertias[2] = inertia
    assert not _compiled._same_tree(robot, engine)
    assert _compiled.make_engine(robot) is not None  # rebuilt from the changed model


def test_failed_projection_stops_before_the_bad_sample(general_robot, general_reference, rng):
    """A tree state whose motor angles cannot close the loop (closed form: the distal
    links do not meet) cannot be projected: the engine reports it at that sample, keeps
    the samples before it and writes nothing after."""
    apart = next(q for q in rng.uniform(-math.pi, math.pi, (1000, 2))
                 if general_reference.endpoint(q) is None)
    robot, engine = general_robot, general_robot._engine
    good = robot.full_configuration(general_reference.sample(rng, 1)[0])
    states = np.full((6, 8), -7.0)
    tips = np.full((6, 6), -7.0)
    states[0, :4] = good
    states[0, 4:] = 0.0
    status, index = engine.advance(states, tips, 0, 2, np.zeros(4), 1e-3, 1e6, 1e-12)
    assert (status, index) == (_compiled.OK, 2)
    states[2, :4] = 0.0
    states[2, robot.motor_v_idx] = apart
    status, index = engine.advance(states, tips, 2, 3, np.zeros(4), 1e-3, 1e6, 1e-12)
    assert (status, index) == (_compiled.PROJECTION, 2)
    np.testing.assert_array_equal(states[3:], -7.0)
    np.testing.assert_array_equal(tips[2:], -7.0)
