"""The built-in laws defined once: ``law_torque`` against dynamics, and one run specification.

References independent of the law's code: ``H a + b`` is the robot's inverse dynamics
(:meth:`Robot.inverse_dynamics`), the task-space feedforward's acceleration gives the
endpoint acceleration asked for (``J a + J_dot v``, with J and J_dot checked by finite
differences of the forward kinematics), and the two backends refuse the same bad run
specifications with the same error.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pinfivebar
from pinfivebar import InvalidInputError, SingularityError
from pinfivebar.backends.compiled import built
from pinfivebar.backends.laws import law_torque
from pinfivebar.backends.protocol import LAWS, LawRun, ModelLaw


def at(robot: pinfivebar.Robot, q: np.ndarray):
    """The robot's backend with its current configuration closed at q."""
    impl = robot.implementation
    impl.close(robot.full_configuration(q))
    return impl


def test_unknown_kinds_raise_naming_the_valid_ones():
    """ModelLaw refuses an unknown kind, law_torque an unknown code, listing the valid."""
    with pytest.raises(InvalidInputError, match=r"unknown law kind 'pid'; valid: 'gravity-pd', "
                                                r"'feedforward-task', 'feedforward-joint', "
                                                r"'computed-torque', 'pd'"):
        ModelLaw("pid", np.zeros((3, 2)), np.zeros((3, 2)), np.ones(2), np.ones(2))
    with pytest.raises(InvalidInputError, match=r"unknown law code 9; valid: gravity-pd 1, "
                                                r"feedforward-task 2, feedforward-joint 3, "
                                                r"computed-torque 4, pd 5"):
        law_torque(9, None, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), 0.0)


def test_each_law_against_the_dynamics(general_robot, general_reference, rng):
    """Every kind at random states: the torque that the dynamics says the law asks for."""
    robot = general_robot
    for q in general_reference.sample(rng, 5):
        v, pd, a = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        xdd = rng.normal(size=2)
        impl = at(robot, q)

        def law(kind, reference, impl=impl, q=q, v=v, pd=pd):
            return law_torque(LAWS[kind], impl, q, v, pd, reference, 0.0)

        np.testing.assert_array_equal(law("pd", a[:0]), pd)
        np.testing.assert_allclose(law("gravity-pd", a), pd + robot.gravity_forces(q),
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(law("feedforward-joint", a),
                                   robot.inverse_dynamics(q, v, a) + pd, rtol=0, atol=1e-12)
        np.testing.assert_allclose(law("computed-torque", a),
                                   robot.inverse_dynamics(q, v, a + pd), rtol=0, atol=1e-12)
        # The feedforward's acceleration, tau - pd through the forward dynamics, moves the
        # endpoint at xdd: J a + J_dot v with J, J_dot from finite differences of x(q).
        a_ff = robot.forward_dynamics(q, v, law("feedforward-task", xdd) - pd)
        eps = 1e-6
        jac = np.column_stack([(robot.endpoint(q + eps * e) - robot.endpoint(q - eps * e))
                               / (2 * eps) for e in np.eye(2)])
        step = 1e-4  # d^2 x(q + s v) / ds^2 at s = 0 is J_dot v
        x_s = [robot.endpoint(q + s * step * v) for s in (-1.0, 0.0, 1.0)]
        jdot_v = (x_s[2] - 2.0 * x_s[1] + x_s[0]) / step**2
        np.testing.assert_allclose(jac @ a_ff + jdot_v, xdd, rtol=0, atol=1e-6)


def test_task_feedforward_raises_below_the_jacobian_tolerance(general_robot):
    """|det J| (of Robot.jacobian) below the tolerance raises SingularityError (type 1).

    Just above it, the law runs.
    """
    robot = general_robot
    q = robot.inverse_kinematics(np.array([0.05, 0.25]))
    det = abs(np.linalg.det(robot.jacobian(q)))
    impl = at(robot, q)
    args = (LAWS["feedforward-task"], impl, q, np.zeros(2), np.zeros(2), np.zeros(2))
    assert np.all(np.isfinite(law_torque(*args, det * (1 - 1e-9))))
    with pytest.raises(SingularityError, match=r"serial \(type 1\) singularity at q = ") as info:
        law_torque(*args, det * (1 + 1e-9))
    assert info.value.kind == "type 1"


def bad_specs(nq: int):
    """(name, change of the (law, lim) keywords, change of the arrays) of one bad input."""
    return {
        "kp shape": ({"kp": np.ones(3)}, {}),
        "pd_offset rows": ({"pd_offset": np.zeros((2, 2))}, {}),
        "pd_offset cols": ({"pd_offset": np.zeros((6, 3))}, {}),
        "reference rows": ({"reference": np.zeros((2, 2))}, {}),
        "task reference cols": ({"kind": "feedforward-task", "reference": np.zeros((6, 3))}, {}),
        "lim shape": ({"lim": np.ones(nq + 1)}, {}),
        "commands cols": ({}, {"commands": np.zeros((6, 3))}),
        "commands int": ({}, {"commands": np.zeros((6, 2), dtype=int)}),
        "states cols": ({}, {"states": np.zeros((6, 2 * nq + 1))}),
        "steps": ({}, {"stop": 9}),
        "forged code": ({"code": 7}, {}),
    }


@pytest.mark.skipif(not built(), reason="the compiled backend was not built")
@pytest.mark.parametrize("case", sorted(bad_specs(4)))
def test_both_backends_refuse_a_bad_run_alike(tutorial_urdf, case):
    """The Python backend makes the engine's checks: the same error class and message."""
    errors = []
    for name in ("python", "compiled"):
        robot = pinfivebar.load_robot(tutorial_urdf, backend=name)
        nq = robot.model.nq
        law_change, array_change = bad_specs(nq)[case]
        law_change = dict(law_change)
        lim = law_change.pop("lim", np.full(nq, np.inf))
        code = law_change.pop("code", None)
        fields = {"kind": "computed-torque", "pd_offset": np.zeros((6, 2)),
                  "reference": np.zeros((6, 2)), "kp": np.ones(2), "kd": np.ones(2)}
        fields.update(law_change)
        law = ModelLaw(**fields)
        if code is not None:  # past the dataclass's own check
            object.__setattr__(law, "code", code)
        arrays = {"states": np.zeros((6, 2 * nq)), "tips": np.zeros((6, 6)),
                  "commands": np.zeros((6, 2)), "stop": 5}
        arrays.update(array_change)
        arrays["states"][0, :nq] = robot.full_configuration(np.array([1.0, 0.3]))[:nq] \
            if arrays["states"].shape[1] == 2 * nq else 0.0
        with pytest.raises((InvalidInputError, IndexError)) as info:
            robot.implementation.run_model_law(arrays["states"], arrays["tips"],
                                               arrays["commands"], 0, arrays["stop"],
                                               LawRun(law, lim, 1, 1e-3, 1e6))
        errors.append((type(info.value), str(info.value)))
    assert errors[0] == errors[1]


def test_a_run_specification_checks_its_values():
    """LawRun refuses what the engine would, with the engine's messages."""
    law = ModelLaw("pd", np.zeros((3, 2)), np.zeros((0, 2)), np.ones(2), np.ones(2))
    good = {"law": law, "lim": np.ones(4), "every": 1, "h": 1e-3, "max_speed2": 1.0}
    for change, message in (({"h": 0.0}, "h must be positive and finite"),
                            ({"max_speed2": -1.0}, "max_speed2 must be positive"),
                            ({"every": 0}, "every must be >= 1"),
                            ({"delay": -1}, "delay must be >= 0"),
                            ({"lim": -np.ones(4)}, r"lim must be >= 0 \(inf: no limit\)"),
                            ({"integrator": "rk45"}, "unknown integrator 'rk45'; valid: 'rk4', "
                                                     "'euler', 'semi-implicit-euler'")):
        with pytest.raises(InvalidInputError, match=message):
            LawRun(**{**good, **change})
    run = LawRun(**good, integrator="euler")
    assert run.method == 1 and dataclasses.replace(run, integrator="rk4").method == 0
