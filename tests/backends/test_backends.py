"""The two backends behind one protocol, against each other and against Pinocchio.

The Python backend is the reference; the compiled one must give the same motor terms
and the same simulation samples (<= 1e-12 rad), status, reason and stop index on every
path of the loop: ok, speed bound, non-finite state, failed projection, controller
failure, type-2 fold, saturation. The references here are independent of both: Pinocchio's
Python bindings on the model loaded from the URDF (``crba``, ``rnea``,
``constraintDynamics``). The rest of the suite runs once per backend (``backend``
fixture of conftest.py).
"""

from __future__ import annotations

import math
import pickle
import shutil
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pinfivebar
from pinfivebar import (
    BackendError,
    ClosureError,
    ComputedTorqueController,
    FeedforwardPDController,
    FiveBarGeometry,
    InvalidInputError,
    PDController,
    Settings,
    SingularityError,
    minimum_jerk,
    simulate,
)
from pinfivebar.backends import REGISTRY, Status, available_backends
from pinfivebar.backends.protocol import LawRun, ModelLaw

pytestmark = pytest.mark.skipif("compiled" not in available_backends(),
                                reason="the compiled backend was not built")

GEOMETRIES = {
    "tutorial": FiveBarGeometry.tutorial,
    "dextar": FiveBarGeometry.dextar,
    "pantograph": FiveBarGeometry.pantograph,
    "vertical": FiveBarGeometry.vertical,
}


def both(path: Path, **kwargs) -> tuple[pinfivebar.Robot, pinfivebar.Robot]:
    """The robot at ``path`` on the Python and on the compiled backend."""
    return (pinfivebar.load_robot(path, backend="python", **kwargs),
            pinfivebar.load_robot(path, backend="compiled", **kwargs))


@pytest.fixture(scope="module", params=sorted(GEOMETRIES))
def geometry(request, tmp_path_factory):
    """Each named geometry written to a URDF: (geometry, path)."""
    path = tmp_path_factory.mktemp(request.param) / "robot.urdf"
    geom = GEOMETRIES[request.param]()
    geom.write_urdf(path)
    return geom, path


def test_backend_names_and_choice(tutorial_urdf, monkeypatch):
    """available_backends(), Robot.backend, an unknown name listing the valid ones, and
    PINFIVEBAR_PURE_PYTHON=1 as the meaning of "auto"."""
    assert available_backends() == tuple(sorted(REGISTRY)) == ("compiled", "python")
    assert pinfivebar.load_robot(tutorial_urdf, backend="python").backend == "python"
    assert pinfivebar.load_robot(tutorial_urdf, backend="compiled").backend == "compiled"
    with pytest.raises(InvalidInputError, match=r"unknown backend 'fast'; valid: \['auto', "
                                                r"'compiled', 'python'\]"):
        pinfivebar.load_robot(tutorial_urdf, backend="fast")
    monkeypatch.delenv("PINFIVEBAR_BACKEND")
    assert pinfivebar.load_robot(tutorial_urdf).backend == "compiled"
    monkeypatch.setenv("PINFIVEBAR_PURE_PYTHON", "1")
    assert pinfivebar.load_robot(tutorial_urdf).backend == "python"


def test_auto_falls_back_with_a_warning_that_says_why(monkeypatch):
    """A model the engine cannot rebuild (a helical joint): "auto" warns and runs Python
    with the reason, "compiled" refuses with the same reason."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelHZ(0.01), pin.SE3.Identity(), "screw")
    model.appendBodyToJoint(joint, pin.Inertia.FromBox(1.0, 0.1, 0.2, 0.3), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    reason = "revolute and prismatic joints only; joint 'screw' is a JointModelHZ"
    with pytest.raises(BackendError, match=reason):
        pinfivebar.Robot(model, ["screw"], backend="compiled")
    monkeypatch.delenv("PINFIVEBAR_BACKEND")
    with pytest.warns(RuntimeWarning, match="using the Python backend, the compiled one is "
                                            "not available: .*" + reason):
        robot = pinfivebar.Robot(model, ["screw"])
    assert robot.backend == "python"
    assert robot.mass_matrix([0.3]).shape == (1, 1)
    # A model both can run gives no warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert pinfivebar.load_robot().backend == "compiled"


def test_rebuilt_tree_equals_pinocchio(geometry, rng):
    """The compiled tree's crba, rnea and constraintDynamics equal the Python bindings'."""
    _, path = geometry
    robot = pinfivebar.load_robot(path, backend="compiled")
    model = robot.model
    data = model.createData()
    for _ in range(20):
        q, v, a = (rng.uniform(-math.pi, math.pi, model.nv) for _ in range(3))
        engine = robot.implementation._engine  # noqa: SLF001 - the test inspects the engine
        m = pin.crba(model, data, q)
        np.testing.assert_allclose(engine.tree_mass_matrix(q), m, rtol=0, atol=1e-13)
        np.testing.assert_allclose(engine.tree_rnea(q, v, a), pin.rnea(model, data, q, v, a),
                                   rtol=0, atol=1e-12)


def test_motor_terms_are_the_same_on_both_backends(geometry, planar_fivebar, rng):
    """H, bias, forward/inverse dynamics, S, J and J_dot agree to round-off."""
    geom, path = geometry
    python, compiled = both(path)
    for q in planar_fivebar(geom).sample(rng, 30):
        v, tau = rng.normal(size=2), rng.normal(size=2)
        for name, args in (("full_configuration", (q,)), ("null_space", (q,)),
                           ("mass_matrix", (q,)), ("bias_forces", (q, v)),
                           ("gravity_forces", (q,)), ("forward_dynamics", (q, v, tau)),
                           ("inverse_dynamics", (q, v, tau)), ("jacobian", (q,)),
                           ("jacobian_derivative", (q, v))):
            want = getattr(python, name)(*args)
            got = getattr(compiled, name)(*args)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=name)


def test_errors_are_the_same_on_both_backends(tutorial_urdf, general_urdf, general_reference,
                                              rng):
    """A type 2 singularity and a loop that cannot close raise the same package errors
    (type, message and data) on both backends, and the robot keeps working after."""
    coincident = np.array([0.5, 0.5])  # the tutorial's elbows coincide
    apart = next(q for q in rng.uniform(-math.pi, math.pi, (1000, 2))
                 if general_reference.endpoint(q) is None)
    outcomes = []
    for robot_pair, q, error in ((both(tutorial_urdf), coincident, SingularityError),
                                 (both(general_urdf), apart, ClosureError)):
        for robot in robot_pair:
            for call in (lambda: robot.mass_matrix(q),
                         lambda: robot.forward_dynamics(q, np.zeros(2), np.zeros(2)),
                         lambda: robot.bias_forces(q, np.ones(2))):
                with pytest.raises(error) as info:
                    call()
                outcomes.append((robot.backend, str(info.value)))
        python_messages = [m for b, m in outcomes if b == "python"]
        compiled_messages = [m for b, m in outcomes if b == "compiled"]
        assert python_messages == compiled_messages
        outcomes.clear()
    robot = pinfivebar.load_robot(tutorial_urdf, backend="compiled")
    with pytest.raises(SingularityError):
        robot.mass_matrix(coincident)
    q = np.array([1.0, 0.4])
    np.testing.assert_allclose(robot.mass_matrix(q), robot.motor_dynamics(q, [0, 0]).mass_matrix)


def test_a_changed_model_is_seen_by_both_backends(tutorial_urdf):
    """robot.model.armature changed after loading: both backends give the new H (an
    armature adds to the motor diagonal: H[0,0] 0.08 -> 0.09) and the same run."""
    q = np.array([math.pi / 2, 0.0])
    results = {}
    for robot in both(tutorial_urdf):
        before = robot.mass_matrix(q)
        robot.model.armature[:] = [0.01, 0.0, 0.01, 0.0]
        after = robot.mass_matrix(q)
        np.testing.assert_allclose(after - before, np.diag([0.01, 0.01]), atol=1e-14)
        ref = minimum_jerk([0.273, 0.273], [0.073, 0.173], 2.0)
        results[robot.backend] = simulate(robot, PDController.from_tutorial_gains(ref, 0.02, 100))
    np.testing.assert_allclose(results["compiled"].q, results["python"].q, rtol=0, atol=1e-12)
    err = results["python"].tracking_error().max
    bare = pinfivebar.load_robot(tutorial_urdf, backend="python")
    bare_err = simulate(bare, PDController.from_tutorial_gains(ref, 0.02, 100)
                        ).tracking_error().max
    assert err > bare_err  # heavier motors track worse than the bare robot


def test_bindings_check_their_indices(tutorial_urdf):
    """Out-of-range starts and stops and wrong shapes raise, they do not crash."""
    engine = pinfivebar.load_robot(tutorial_urdf, backend="compiled").implementation._engine  # noqa: SLF001
    states, tips = np.zeros((5, 8)), np.zeros((5, 6))
    states[0, :4] = [1.0, 0.0, 0.0, 0.0]
    for start, n in ((-1, 1), (10, 1), (3, 5), (0, -1)):
        with pytest.raises((IndexError, ValueError)):
            engine.hold(states, tips, start, n, np.zeros(4), 1e-3, 1e6)
    with pytest.raises((IndexError, ValueError)):
        engine.run_law(states, tips, 0, 9, np.zeros((5, 4)), np.zeros((4, 8)), np.ones(4), 1,
                       1e-3, 1e6)
    with pytest.raises(ValueError):
        engine.hold(np.zeros((5, 7)), tips, 0, 1, np.zeros(4), 1e-3, 1e6)


def reach(robot: pinfivebar.Robot, duration: float = 1.0):
    """A short minimum-jerk reach from a point inside every geometry's workspace."""
    start = robot.endpoint(robot.inverse_kinematics(np.array([0.1, 0.2])))
    return minimum_jerk(start, start + np.array([-0.05, 0.04]), duration)


class FailingController(PDController):
    """A PD law whose robot 'reaches a singularity' at t >= 0.3 s."""

    name = "failing"

    def torque(self, t, q, v):  # noqa: D102
        if t >= 0.3:
            raise SingularityError("the test's controller gave up", q=q, kind="type 1")
        return super().torque(t, q, v)


class NanController(PDController):
    """A PD law that returns 1e308 N m from t = 0.2 s (a list, not an array): finite, but
    the accelerations it gives overflow, so the state becomes infinite. (A NaN torque is
    stopped before the plant: tests/simulation/test_controller_output.py.)"""

    name = "nan"

    def torque(self, t, q, v):  # noqa: D102
        return [1e308, -1e308] if t >= 0.2 else list(super().torque(t, q, v))


CASES = {
    "ok: pd": (lambda ref: PDController.from_tutorial_gains(ref, 0.02, 100), {}, Status.OK),
    "ok: pd, 10 ms, delay": (lambda ref: PDController(ref, 0.02, 2.0),
                             {"control_period": 0.01, "control_delay": 1}, Status.OK),
    "ok: feedforward": (lambda ref: FeedforwardPDController(ref, 0.02, 2.0), {}, Status.OK),
    "ok: computed torque, 5 ms": (lambda ref: ComputedTorqueController(ref, 400.0, 40.0),
                                  {"control_period": 0.005}, Status.OK),
    "saturation": (lambda ref: FeedforwardPDController(ref, 0.02, 2.0), {}, Status.OK),
    "speed: pd, unstable": (lambda ref: PDController.from_tutorial_gains(ref, 0.3, 100),
                            {"control_period": 0.01, "saturate": False}, Status.SPEED),
    "tracking bound": (lambda ref: PDController.from_tutorial_gains(ref, 0.3, 100),
                       {"control_period": 0.01, "saturate": False, "max_speed": 1e6,
                        "max_error": 0.05}, Status.TRACKING),
    "speed bound": (lambda ref: PDController.from_tutorial_gains(ref, 0.3, 100),
                    {"control_period": 0.01, "saturate": False, "max_speed": 5.0,
                     "max_error": 100.0}, Status.SPEED),
    "non-finite": (lambda ref: NanController(ref, 0.02, 2.0), {"saturate": False},
                   Status.NON_FINITE),
    "controller failure": (lambda ref: FailingController(ref, 0.02, 2.0),
                           {"control_period": 0.01}, Status.CONTROLLER),
}


@pytest.fixture(scope="module")
def weak_urdf(tmp_path_factory) -> Path:
    """The tutorial robot with 0.01 N m motors: the reach saturates them."""
    tut = FiveBarGeometry.tutorial()
    weak = FiveBarGeometry(tut.base_separation, tut.proximal_left, tut.distal_left,
                           tut.proximal_right, tut.distal_right, motor_effort_limit=0.01)
    return weak.write_urdf(tmp_path_factory.mktemp("weak") / "weak.urdf")


@pytest.mark.parametrize("case", sorted(CASES))
def test_simulation_is_the_same_on_both_backends(tutorial_urdf, weak_urdf, case):
    """The same samples (<= 1e-12 rad), status, reason and stop index on every path."""
    make, kwargs, expected = CASES[case]
    results = []
    for robot in both(weak_urdf if case == "saturation" else tutorial_urdf):
        results.append(simulate(robot, make(reach(robot)), **kwargs))
    want, got = results
    assert (got.status, got.reason, len(got.t)) == (want.status, want.reason, len(want.t))
    # The 0.01 N m motors cannot make the reach: clipped nearly throughout, 50 mm off.
    assert want.status == ("saturated" if case == "saturation" else
                           "ok" if expected == Status.OK else "diverged")
    if expected != Status.OK:
        assert want.reason.startswith(expected.reason(max_speed=1.0, max_error=1.0,
                                                      error="")[:16])
    if case == "saturation":
        assert np.any(want.saturated) and np.max(np.abs(want.tau)) <= 0.01
    np.testing.assert_allclose(got.q_full, want.q_full, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.tau, want.tau, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(got.saturated, want.saturated)
    np.testing.assert_allclose(got.x, want.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.closure_residual, want.closure_residual, rtol=0, atol=1e-13)


def test_failed_projection_is_the_same_on_both_backends(tutorial_urdf):
    """Settings that make every projection fail (one Newton iteration to an unreachable
    tolerance, triggered at any drift): both backends stop at the same sample."""
    settings = Settings(projection_threshold=1e-300, projection_tolerance=1e-300,
                        projection_max_iterations=1)
    results = []
    for robot in both(tutorial_urdf, settings=settings):
        results.append(simulate(robot, PDController(reach(robot, 0.2), 0.02, 2.0)))
    want, got = results
    assert want.status == "diverged" and want.reason == Status.PROJECTION.reason()
    assert (got.status, got.reason, len(got.t)) == (want.status, want.reason, len(want.t))
    np.testing.assert_allclose(got.q_full, want.q_full, rtol=0, atol=1e-12)


def test_type2_fold_is_the_same_on_both_backends(tmp_path):
    """A free fall of the vertical five-bar from near its type 2 singularity folds into
    the other assembly mode: both backends record the same crossings and the same run."""
    path = FiveBarGeometry.vertical().write_urdf(tmp_path / "v.urdf")
    results = []
    for robot in both(path):
        q0 = robot.inverse_kinematics(np.array([0.0, 0.2]))
        hold = minimum_jerk(q0, q0, 0.6, space="joint")  # two crossings, then it is chaotic
        results.append(simulate(robot, PDController(hold, 0.0, 0.0), max_error=100.0))
    want, got = results
    assert len(want.crossings) == 2
    assert (got.status, got.reason, len(got.t)) == (want.status, want.reason, len(want.t))
    assert want.crossings and [c[1:] for c in got.crossings] == [c[1:] for c in want.crossings]
    np.testing.assert_allclose([c.time for c in got.crossings],
                               [c.time for c in want.crossings], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.q_full, want.q_full, rtol=0, atol=1e-11)


def test_a_serial_robot_is_the_same_on_both_backends(tmp_path):
    """example-robot-data's double pendulum (no loop, gravity): the same swing."""
    from example_robot_data import getModelPath
    from example_robot_data.robots_loader import DoublePendulumLoader as Loader

    source = (Path(getModelPath(Loader.path)) / Loader.path / Loader.urdf_subpath
              / Loader.urdf_filename)
    path = shutil.copy(source, tmp_path / Loader.urdf_filename)
    python, compiled = both(path)
    assert not compiled.is_closed
    q0 = np.array([0.5, -0.3])
    hold = minimum_jerk(q0, q0 + 0.2, 1.0, space="joint")
    for make in (lambda: PDController(hold, 2.0, 0.2),
                 lambda: ComputedTorqueController(hold, 100.0, 20.0)):
        want = simulate(python, make(), v0=[1.0, 0.0], max_error=1e6)
        got = simulate(compiled, make(), v0=[1.0, 0.0], max_error=1e6)
        assert got.ok and want.ok
        np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.v, want.v, rtol=0, atol=1e-11)
    np.testing.assert_allclose(compiled.mass_matrix(q0), python.mass_matrix(q0), atol=1e-14)


def test_robots_pickle_with_their_backend_and_settings(tutorial_urdf):
    """A pickled robot comes back on the same backend with the same settings."""
    settings = Settings(closure_tolerance=1e-12)
    for robot in both(tutorial_urdf, settings=settings):
        back = pickle.loads(pickle.dumps(robot))
        assert back.backend == robot.backend and back.settings == settings
        q = np.array([1.0, 0.3])
        np.testing.assert_array_equal(back.mass_matrix(q), robot.mass_matrix(q))


@pytest.mark.parametrize("call", ["hold", "run_law", "run_model_law"])
def test_a_run_to_the_last_sample_places_its_closure_frames_there(tutorial_urdf, backend, call):
    """Every backend call that reaches the last row of the states writes that row's closure
    frames (the kinematics of Robot.closure_frame_positions); one that stops short leaves
    the rows after it alone."""
    robot = pinfivebar.load_robot(tutorial_urdf, backend=backend)
    impl, nq = robot.implementation, robot.model.nq
    q0 = robot.inverse_kinematics(np.array([0.2, 0.25]))
    lim, pd_off = np.full(nq, np.inf), np.zeros((6, 2))
    kp, kd = np.array([0.02, 0.02]), np.array([2.0, 2.0])
    for stop, rows in ((5, 6), (3, 6)):
        states, tips = np.zeros((rows, 2 * nq)), np.full((rows, 6), -7.0)
        states[0, :nq] = robot.full_configuration(q0)
        if call == "hold":
            status, _ = impl.hold(states, tips, 0, stop, np.zeros(nq), 1e-3, 1e6)
        elif call == "run_law":
            status, _ = impl.run_law(states, tips, 0, stop, np.zeros((rows, nq)),
                                     np.zeros((nq, 2 * nq)), lim, 1, 1e-3, 1e6)
        else:
            law = ModelLaw("pd", pd_off, np.empty((0, 2)), kp, kd)
            status, _ = impl.run_model_law(states, tips, np.zeros((rows, 2)), 0, stop,
                                           LawRun(law, lim, 1, 1e-3, 1e6))
        assert status == Status.OK
        for i in range(stop + (stop == rows - 1)):
            np.testing.assert_allclose(tips[i].reshape(2, 3),
                                       robot.closure_frame_positions(states[i, :nq]),
                                       rtol=0, atol=1e-15)
        assert np.all(tips[stop + 1:] == -7.0)
        assert stop == rows - 1 or np.all(tips[stop] == -7.0)
