"""The plant's integrators: their order against an independent reference, and energy.

Reference: the tutorial's analytic alpha/beta/gamma model under the same sampled PD
(zero-order hold every 10 ms), integrated interval by interval with scipy's DOP853 at
rtol = atol = 1e-12. A sampled loop is the same system for every dt that divides the
control period, so the error at the control ticks shrinks at the integrator's order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pinocchio as pin

import pinfivebar
from pinfivebar import InvalidInputError, PDController, minimum_jerk, simulate
from pinfivebar.tutorial import tutorial_reference

PERIOD = 0.01  # [s]
DURATION = 1.0  # [s]
GAIN = 0.02  # K [N m/rad], Kd = 100 K


@pytest.fixture(scope="module")
def reference_run(tutorial_model):
    """Motor angles at the ticks of the sampled PD on the analytic model (DOP853)."""
    ref = tutorial_reference()
    times = np.arange(0.0, DURATION + 1e-9, PERIOD)
    q_d, v_d = tutorial_ik(ref.sample(times), tutorial_model)
    y = np.concatenate([q_d[0], v_d[0]])
    out = [y[:2].copy()]
    for i in range(len(times) - 1):
        tau = GAIN * (q_d[i] - y[:2]) + 100.0 * GAIN * (v_d[i] - y[2:])

        def rhs(_t, s, tau=tau):
            return np.concatenate([s[2:], tutorial_model.forward_dynamics(s[:2], s[2:], tau)])

        y = solve_ivp(rhs, (times[i], times[i + 1]), y, method="DOP853", rtol=1e-12,
                      atol=1e-12).y[:, -1]
        out.append(y[:2].copy())
    return times, np.array(out)


def tutorial_ik(samples, model):
    """Desired motor angles and speeds of the reach by the analytic model's own Newton."""
    x, xd = samples.position, samples.velocity
    q = np.empty((len(x), 2))
    guess = np.array([math.pi / 2 + 0.6, math.pi / 2 - 0.6])
    for i, p in enumerate(x):
        for _ in range(50):
            r = model.endpoint(guess) - p
            if np.max(np.abs(r)) < 1e-15:
                break
            guess = guess - np.linalg.solve(model.jacobian(guess), r)
        q[i] = guess
    v = np.array([np.linalg.solve(model.jacobian(qi), vi) for qi, vi in zip(q, xd, strict=True)])
    return q, v


def tick_error(robot, integrator, dt, reference_run):
    times, q_ref = reference_run
    res = simulate(robot, PDController(tutorial_reference(), GAIN, 100.0 * GAIN), dt=dt,
                   control_period=PERIOD, duration=DURATION, integrator=integrator)
    assert res.ok, res.reason
    every = int(round(PERIOD / dt))
    return float(np.max(np.abs(res.q[::every] - q_ref)))


@pytest.mark.parametrize("integrator, order, dts", [
    ("euler", 1, (PERIOD / 4, PERIOD / 8, PERIOD / 16)),
    ("semi-implicit-euler", 1, (PERIOD / 4, PERIOD / 8, PERIOD / 16)),
    ("rk4", 4, (PERIOD / 1, PERIOD / 2, PERIOD / 4)),
])
def test_global_error_converges_at_the_order(tutorial_robot, reference_run, integrator,
                                             order, dts):
    """Halving dt divides the error at the ticks by 2**order (1, 1, 4)."""
    errors = [tick_error(tutorial_robot, integrator, dt, reference_run) for dt in dts]
    rates = [math.log2(a / b) for a, b in zip(errors, errors[1:], strict=False)]
    assert all(abs(r - order) < 0.25 for r in rates), (errors, rates)


def test_the_reference_agrees_with_rk4(tutorial_robot, reference_run):
    """The analytic reference and Pinocchio's RK4 at 1 ms meet to ~1e-12 rad."""
    assert tick_error(tutorial_robot, "rk4", 1e-3, reference_run) < 1e-11


PENDULUM = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="bar">
    <inertial>
      <origin xyz="0 0 -0.25"/>
      <mass value="1.0"/>
      <inertia ixx="0.0208333" iyy="0.0208333" izz="1e-4" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="swing" type="revolute">
    <parent link="base"/>
    <child link="bar"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
</robot>
"""


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory, backend):
    """A 0.5 m bar of 1 kg swinging under gravity about a horizontal axis."""
    path = tmp_path_factory.mktemp("pendulum") / "pendulum.urdf"
    path.write_text(PENDULUM)
    return pinfivebar.load_robot(path)


def swing_energy(robot, integrator, dt=1e-2):
    """(T + U - E_0) / (the swing's potential range) along 20 s from 1 rad at rest."""
    q0 = np.array([1.0])
    hold = minimum_jerk(q0, q0, 20.0, space="joint")
    res = simulate(robot, PDController(hold, 0.0, 0.0), dt=dt, max_error=1e6,
                   integrator=integrator)
    assert res.ok, res.reason
    model = robot.model
    data = model.createData()
    potential = np.array([pin.computePotentialEnergy(model, data, q) for q in res.q])
    total = potential + np.array([pin.computeKineticEnergy(model, data, q, v)
                                  for q, v in zip(res.q, res.v, strict=True)])
    return (total - total[0]) / np.ptp(potential)


def test_semi_implicit_euler_keeps_the_energy_of_a_free_swing(pendulum):
    """A pendulum (a separable Hamiltonian): symplectic Euler's energy error stays in a
    band of O(dt) for ever, explicit Euler pumps energy in at every swing, RK4 keeps it."""
    semi = swing_energy(pendulum, "semi-implicit-euler")
    euler = swing_energy(pendulum, "euler")
    rk4 = swing_energy(pendulum, "rk4")
    assert np.max(np.abs(rk4)) < 1e-4
    band = np.max(np.abs(semi[:300]))  # the first 3 s: about two swings
    assert 1e-3 < band < 0.1
    assert np.max(np.abs(semi)) < 1.2 * band  # no drift over 20 s
    assert euler[-1] > 10 * band  # explicit Euler: steady growth
    per_swing = euler[::150]
    assert np.all(np.diff(per_swing) > 0)
    # halving dt halves the symplectic band (first order)
    finer = swing_energy(pendulum, "semi-implicit-euler", dt=5e-3)
    assert np.max(np.abs(finer)) / np.max(np.abs(semi)) == pytest.approx(0.5, abs=0.1)


def test_unknown_integrator_is_refused(tutorial_robot):
    with pytest.raises(InvalidInputError, match=r"unknown integrator 'rk45'; valid: 'rk4', "
                       r"'euler', 'semi-implicit-euler'"):
        simulate(tutorial_robot, PDController(tutorial_reference(), GAIN, 2.0),
                 integrator="rk45")


@pytest.mark.parametrize("integrator", ["rk4", "euler", "semi-implicit-euler"])
@pytest.mark.parametrize("law", ["feedback", "feedforward"])
def test_both_backends_give_the_same_samples(tutorial_urdf, integrator, law):
    """The Python reference and the compiled engine agree to 1e-12 rad with each
    integrator, through the one-call affine law (PD) and the per-tick path (feedforward)."""
    from pinfivebar import FeedforwardPDController

    cls = {"feedback": PDController, "feedforward": FeedforwardPDController}[law]
    runs = [simulate(pinfivebar.load_robot(tutorial_urdf, backend=b),
                     cls(tutorial_reference(), GAIN, 100.0 * GAIN), control_period=PERIOD,
                     duration=DURATION, integrator=integrator)
            for b in ("python", "compiled")]
    assert runs[0].status == runs[1].status == "ok"
    np.testing.assert_allclose(runs[1].q, runs[0].q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs[1].v, runs[0].v, rtol=0, atol=1e-11)
