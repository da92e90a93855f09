"""The worked solution's replay against references written here.

- A transcription of ``worked-solution.md`` (the tutorial's folder) step by step, with the
  tutorial's handwritten H, V, J, J_dot and inverse kinematics (``TutorialModel``) and
  the minimum-jerk reach in closed form, each quirk switched as documented in
  :class:`pinfivebar.tutorial.Quirks`; the replay (Pinocchio) must match it to
  round-off.
- :func:`pinfivebar.simulate` with ``control_period = ts``: the replay without quirks on
  its RK4 plant is that zero-order-hold loop (with ``speed_lag`` alone, ``control_delay=1``).
- The onset bisection: just above the onset the replay is unstable, just below it is not.
- The feedforward observation: the replay's error is one Euler step of the reach's speed
  and hardly moves with K, while the accurate error falls as 1 / K.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinfivebar import FeedforwardPDController, InvalidInputError, PDController, simulate
from pinfivebar.tutorial import FAITHFUL, Quirks, instability_onset, replay, tutorial_reference
from pinfivebar.tutorial.onset import CRITERIA, instability
from pinfivebar.tutorial.worked_solution import QUIRK_NAMES

TS, STEPS = 0.01, 200
START, D, T = np.array([0.273, 0.273]), np.array([-0.2, -0.1]), 2.0


def reach(t):
    """x_d, xdot_d, xddot_d of the minimum-jerk reach at time t [s], in closed form."""
    w = min(max(t / T, 0.0), 1.0)
    s = 10 * w**3 - 15 * w**4 + 6 * w**5
    ds = (30 * w**2 - 60 * w**3 + 30 * w**4) / T
    dds = (60 * w - 180 * w**2 + 120 * w**3) / T**2
    return START + D * s, D * ds, D * dds


def desired(model, euler):
    """qd, wd: Euler-integrated (the solution's) or by the tutorial's IK at every sample."""
    qd, wd = np.zeros((STEPS + 1, 2)), np.zeros((STEPS + 1, 2))
    if euler:
        qd[0] = model.inverse_kinematics(reach(0.0)[0])
        for i in range(1, STEPS + 1):
            qd[i] = qd[i - 1] + TS * wd[i - 1]
            wd[i] = np.linalg.solve(model.jacobian(qd[i]), reach(i * TS)[1])
    else:
        for i in range(STEPS + 1):
            x, xd, _ = reach(i * TS)
            qd[i] = model.inverse_kinematics(x)
            wd[i] = np.linalg.solve(model.jacobian(qd[i]), xd)
    return qd, wd


def transcribed_feedback(model, K, k, quirks):
    """worked-solution.md, "Feedback run", with each quirk on or off: (q, w, tau)."""
    qd, wd = desired(model, quirks.euler_reference)
    q, w, a = np.zeros((STEPS + 1, 2)), np.zeros((STEPS + 1, 2)), np.zeros((STEPS + 1, 2))
    e, tau = np.zeros((STEPS + 1, 2)), np.zeros((STEPS + 1, 2))
    q[0] = qd[0]

    def V(qq, ww):
        return model.coriolis_forces(qq, 0.0 * ww if quirks.coriolis_at_zero_speed else ww)

    for i in range(1, STEPS + 1):
        q[i] = q[i - 1] + TS * w[i - 1]                              # 1.
        e[i] = qd[i] - q[i]                                          # 2.
        if quirks.derivative_one_step_back:                          # 3.
            tau[i - 1] = K * (e[i - 1] + k * (e[i] - e[i - 1]) / TS)
        else:
            tau[i - 1] = K * (e[i - 1] + k * (wd[i - 1] - w[i - 1]))
        if quirks.speed_lag:
            w[i] = w[i - 1] + TS * a[i - 1]                          # 5. (read before 4.)
            a[i] = np.linalg.solve(model.mass_matrix(q[i]), tau[i - 1] - V(q[i], w[i]))  # 4.
        else:  # the torque of [t_{i-1}, t_i) advances the speed of the same step
            a[i - 1] = np.linalg.solve(model.mass_matrix(q[i - 1]),
                                       tau[i - 1] - V(q[i - 1], w[i - 1]))
            w[i] = w[i - 1] + TS * a[i - 1]
    applied = np.vstack([np.zeros((1, 2)), tau[:-1]]) if quirks.speed_lag else tau
    return q, w, applied[:STEPS]


def transcribed_feedforward(model, K, k, quirks):
    """worked-solution.md, "Feedforward run", with each quirk on or off: (q, w, tau)."""
    qd, wd = desired(model, quirks.euler_reference)
    q, w, a = np.zeros((STEPS + 1, 2)), np.zeros((STEPS + 1, 2)), np.zeros((STEPS + 1, 2))
    tau = np.zeros((STEPS + 1, 2))
    q[0] = qd[0]
    for i in range(STEPS + 1):
        if i > 0:
            q[i] = q[i - 1] + TS * w[i - 1]                           # 1.
            w[i] = w[i - 1] + TS * a[i - 1]
        h, v = model.mass_matrix(q[i]), model.coriolis_forces(q[i], w[i])
        xdd = reach(i * TS)[2]
        a_ff = np.linalg.solve(model.jacobian(q[i]),                  # 2.
                               xdd - model.jacobian_derivative(q[i], w[i]) @ w[i])
        tau_ff = h @ a_ff + v                                         # 3.
        e = qd[i] - q[i]                                              # 4.
        fb = K * e
        if not quirks.feedforward_without_derivative and i < STEPS:
            if quirks.derivative_one_step_back:
                e_next = qd[i + 1] - (q[i] + TS * w[i])
                fb = K * (e + k * (e_next - e) / TS)
            else:
                fb = K * (e + k * (wd[i] - w[i]))
        tau[i] = tau_ff + fb
        a[i] = np.linalg.solve(h, tau[i] - v)                         # 5.
    return q, w, tau[:STEPS]


#: Quirk sets on the Euler plant: the solution, each ingredient removed, all removed.
EULER_SETS = {"faithful": FAITHFUL,
              **{f"no_{n}": FAITHFUL.without(n) for n in QUIRK_NAMES if n != "integrator"},
              "none_on_euler": Quirks(False, False, False, False, False, "euler"),
              "only_speed_lag": Quirks(False, False, True, False, False, "euler"),
              "feedforward_forward_difference": Quirks(feedforward_without_derivative=False)}


@pytest.mark.parametrize("name", sorted(EULER_SETS))
@pytest.mark.parametrize("controller", ["feedback", "feedforward"])
@pytest.mark.parametrize("K", [0.02, 0.05])
def test_replay_is_the_transcribed_recursion(tutorial_robot, tutorial_model, controller, name, K):
    """Pinocchio's replay equals the hand transcription with the tutorial's formulas."""
    quirks = EULER_SETS[name]
    transcribe = transcribed_feedback if controller == "feedback" else transcribed_feedforward
    q, w, tau = transcribe(tutorial_model, K, 100.0, quirks)
    res = replay(K, 100.0, controller, robot=tutorial_robot, quirks=quirks)
    # K = 0.05 is past the faithful feedback run's oscillation onset (0.0486): it may end
    # "unstable", but it runs to the end like the transcription
    assert res.status in ("ok", "unstable"), res.reason
    np.testing.assert_allclose(res.t, TS * np.arange(STEPS + 1), atol=1e-14)
    np.testing.assert_allclose(res.q, q, atol=1e-11, rtol=0)
    np.testing.assert_allclose(res.v, w, atol=1e-10, rtol=0)
    np.testing.assert_allclose(res.tau[:STEPS], tau, atol=1e-11, rtol=0)
    np.testing.assert_allclose(res.x, [tutorial_model.endpoint(qq) for qq in q], atol=1e-12)
    np.testing.assert_allclose(res.q_desired, desired(tutorial_model, quirks.euler_reference)[0],
                               atol=1e-11)
    np.testing.assert_allclose(res.x_desired, [reach(t)[0] for t in res.t], atol=1e-15)
    assert np.max(res.closure_residual) < 1e-12
    assert not np.any(res.saturated)


def test_the_quirks_change_the_numbers(tutorial_robot):
    """Every ingredient that acts on a run changes it (else the switch would be dead)."""
    for controller, names in (("feedback", ("euler_reference", "coriolis_at_zero_speed",
                                            "speed_lag", "integrator")),
                              ("feedforward", ("euler_reference",
                                               "feedforward_without_derivative", "integrator"))):
        base = replay(0.02, controller=controller, robot=tutorial_robot)
        for name in names:
            other = replay(0.02, controller=controller, robot=tutorial_robot,
                           quirks=FAITHFUL.without(name))
            assert np.max(np.abs(other.q - base.q)) > 1e-6, (controller, name)


@pytest.mark.parametrize("K", [0.02, 0.08])
@pytest.mark.parametrize("cls", [PDController, FeedforwardPDController])
def test_without_quirks_the_replay_meets_simulate(tutorial_robot, cls, K):
    """No quirk + RK4 plant = simulate's zero-order hold every ts, sample for sample."""
    res = replay(K, 100.0, cls.name, robot=tutorial_robot, quirks=Quirks.none())
    ref = simulate(tutorial_robot, cls.from_tutorial_gains(tutorial_reference(), K, 100.0),
                   control_period=TS, saturate=False)
    assert res.status == ref.status  # 0.05 is past the delayed loop's onset: both "unstable"
    np.testing.assert_allclose(res.q, ref.q[::10], atol=1e-12, rtol=0)
    np.testing.assert_allclose(res.v, ref.v[::10], atol=1e-11, rtol=0)
    np.testing.assert_allclose(res.tau[:-1], ref.tau[:-1:10], atol=1e-11, rtol=0)
    np.testing.assert_allclose(res.q_desired, ref.q_desired[::10], atol=1e-15)
    assert res.dt == 1e-3 and res.control_period == TS


def test_speed_lag_alone_is_a_one_sample_delay(tutorial_robot):
    """Only speed_lag + RK4 = simulate(control_delay=1): the lag is a sample of delay."""
    quirks = Quirks(False, False, True, False, False, "rk4")
    res = replay(0.05, robot=tutorial_robot, quirks=quirks)
    ref = simulate(tutorial_robot, PDController.from_tutorial_gains(tutorial_reference(), 0.05),
                   control_period=TS, control_delay=1, saturate=False)
    assert res.status == ref.status  # 0.05 is past the delayed loop's onset: both "unstable"
    np.testing.assert_allclose(res.q, ref.q[::10], atol=1e-12, rtol=0)
    np.testing.assert_allclose(res.tau[:-1], ref.tau[:-1:10], atol=1e-11, rtol=0)


@pytest.mark.parametrize("criterion", ["oscillation", "divergence"])
def test_onset_brackets(tutorial_robot, criterion):
    """Just above the replay's onset the run is unstable, just below it is stable."""
    onset = instability_onset("feedback", robot=tutorial_robot, low=0.03, high=0.2, rtol=2e-3,
                              criterion=criterion)
    assert onset.stable_gain < onset.gain <= onset.stable_gain * (1 + 2e-3)
    assert (onset.criterion, onset.criterion_text) == (criterion, CRITERIA[criterion])
    above = replay(1.02 * onset.gain, robot=tutorial_robot)
    below = replay(0.98 * onset.gain, robot=tutorial_robot)
    assert instability(above, criterion) and not instability(below, criterion)
    assert onset.reason == instability(replay(onset.gain, robot=tutorial_robot), criterion)
    if criterion == "divergence":
        assert above.status == "diverged" and below.status != "diverged"


def test_oscillation_criterion_sees_what_the_end_of_a_run_hides(tutorial_robot):
    """A run whose command oscillated and then calmed down is unstable by "oscillation".

    simulate's status judges the last quarter of a run only: with a one-sample delay at
    K = 0.07 the reach oscillates early (its command reaches hundreds of N m for 0.04 of
    a N m needed) and settles as the arm moves to poses of larger inertia.
    """
    res = simulate(tutorial_robot, PDController.from_tutorial_gains(tutorial_reference(), 0.07),
                   control_period=TS, control_delay=1, saturate=False)
    calm = simulate(tutorial_robot, PDController.from_tutorial_gains(tutorial_reference(), 0.04),
                    control_period=TS, control_delay=1, saturate=False)
    assert np.max(np.abs(res.tau)) > 100 * np.max(np.abs(calm.tau))
    assert "oscillates at the control rate" in instability(res)
    assert instability(res, "divergence") == ("" if res.status != "diverged" else res.reason)
    assert instability(calm) == instability(calm, "divergence") == ""


def test_onset_refuses_a_bracket_without_it(tutorial_robot):
    """A low end that is already unstable, or a high end that is stable, is an error."""
    with pytest.raises(InvalidInputError, match=r"low = 0\.15 N m/rad is already unstable by "
                                                r"the oscillation criterion"):
        instability_onset(robot=tutorial_robot, low=0.15, high=0.3)
    with pytest.raises(InvalidInputError, match=r"high = 0\.03 N m/rad is stable by the "
                                                r"divergence criterion"):
        instability_onset(robot=tutorial_robot, low=0.01, high=0.03, criterion="divergence")
    with pytest.raises(InvalidInputError, match=r"unknown criterion 'status'; valid: "
                                                r"\['oscillation', 'divergence'\]"):
        instability_onset(robot=tutorial_robot, criterion="status")


def test_feedforward_error_is_one_euler_step_of_the_reach(tutorial_robot):
    """The replay's feedforward error ~ ts * peak speed, whatever K; accurate ~ 1 / K."""
    t = np.linspace(0.0, T, 4001)
    peak = max(np.linalg.norm(reach(tt)[1]) for tt in t)
    ref = tutorial_reference()
    errors, accurate = [], []
    for K in (0.01, 0.08):
        errors.append(replay(K, controller="feedforward", robot=tutorial_robot)
                      .tracking_error().max)
        accurate.append(simulate(tutorial_robot, FeedforwardPDController.from_tutorial_gains(
            ref, K)).tracking_error().max)
    assert errors == pytest.approx([TS * peak] * 2, rel=0.1)
    assert errors[1] / errors[0] == pytest.approx(1.0, abs=0.1)
    assert accurate[0] / accurate[1] == pytest.approx(8.0, rel=0.2)
    assert max(accurate) < 0.01 * min(errors)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"controller": "pd"}, "unknown controller 'pd'; valid: ['feedback', 'feedforward']"),
    ({"K": -0.1}, "K [N m/rad] must be >= 0, got -0.1"),
    ({"K": float("nan")}, "K [N m/rad] must be finite, got nan"),
    ({"ts": 0.0}, "ts [s] must be > 0, got 0.0"),
    ({"ts": 3.0}, "ts = 3.0 s is longer than the run (2.0 s)"),
    ({"quirks": "faithful"}, "quirks must be a pinfivebar.tutorial.Quirks, got str"),
    ({"quirks": Quirks.none(), "dt": 0.003},
     "ts = 0.01 s must be a whole multiple of dt = 0.003 s for the RK4 plant"),
    ({"quirks": Quirks(speed_lag=False, integrator="rk4")},
     "derivative_one_step_back needs speed_lag or the Euler plant"),
])
def test_bad_arguments(tutorial_robot, kwargs, message):
    """Bad arguments raise InvalidInputError naming the value and the valid choices."""
    args = {"K": 0.02, **kwargs}
    with pytest.raises(InvalidInputError) as info:
        replay(args.pop("K"), robot=tutorial_robot, **args)
    assert str(info.value).startswith(message)


def test_bad_quirks():
    """Quirks are checked where they are written; unknown names list the valid ones."""
    with pytest.raises(InvalidInputError, match=r"Quirks\.speed_lag must be True or False, "
                                                r"got 'yes'"):
        Quirks(speed_lag="yes")
    with pytest.raises(InvalidInputError, match=r"Quirks\.integrator must be one of "
                                                r"\['euler', 'rk4'\], got 'rk2'"):
        Quirks(integrator="rk2")
    with pytest.raises(InvalidInputError, match=r"unknown quirk 'lag'; valid: \['euler_ref"):
        FAITHFUL.without("lag")
    assert Quirks(speed_lag=np.bool_(False)).speed_lag is False
    assert FAITHFUL.active() == QUIRK_NAMES and Quirks.none().active() == ()
    with pytest.raises(InvalidInputError, match=r"unknown controller 'pd'; valid"):
        instability_onset("pd")


def test_a_diverging_replay_stops_with_its_reason(tutorial_robot):
    """Far above the onset the replay stops early: finite arrays, a time and a reason."""
    res = replay(0.3, robot=tutorial_robot)
    assert res.status == "diverged" and res.t[-1] < 1.0
    assert res.diverged_at == res.t[-1]
    assert "exceeded" in res.reason
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.tau))
    assert math.isnan(replay(0.02, robot=tutorial_robot).diverged_at)
