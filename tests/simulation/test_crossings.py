"""Runs through type 2 singularities: integrated in tree coordinates, crossings recorded.

The reference is written here: the tree's equations of motion with the closure as a
bilateral constraint, ``M a + b = tau + J^T lambda``, ``J a = -J_dot v``, solved by the
full KKT matrix with NumPy (``pin.crba`` for M, ``pin.rnea`` for b, the frames'
Jacobians and classical accelerations for J and J_dot v), stepped by classical RK4. It
stays regular at a type 2 singularity, where only the passive block of J is singular.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, PDController, minimum_jerk, simulate
from pinfivebar.simulation.result import Crossing, SimulationResult

pytestmark = pytest.mark.usefixtures("backend")

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
DT = 1e-3
DURATION = 0.8


@pytest.fixture(scope="module")
def bordalba_urdf(tmp_path_factory):
    return FiveBarGeometry.bordalba().write_urdf(tmp_path_factory.mktemp("b") / "b.urdf")


def kkt_acceleration(model, data, frames, q, v, tau):
    """The tree accelerations of the constrained dynamics, by the full KKT matrix."""
    fa, fb = frames
    m = pin.crba(model, data, q)
    m = np.triu(m) + np.triu(m, 1).T
    b = pin.rnea(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    jac = (pin.getFrameJacobian(model, data, fa, _LWA)[:2]
           - pin.getFrameJacobian(model, data, fb, _LWA)[:2])
    jdot_v = (pin.getFrameClassicalAcceleration(model, data, fa, _LWA).linear
              - pin.getFrameClassicalAcceleration(model, data, fb, _LWA).linear)[:2]
    nv = model.nv
    kkt = np.zeros((nv + 2, nv + 2))
    kkt[:nv, :nv], kkt[:nv, nv:], kkt[nv:, :nv] = m, -jac.T, jac
    rhs = np.concatenate([tau - b, -jdot_v])
    return np.linalg.solve(kkt, rhs)[:nv], m


def reference_coast(robot, y0, steps):
    """RK4 of the KKT dynamics at zero torque from y0 = (q, v), and the energies."""
    model = robot.model
    data = model.createData()
    frames = robot.topology.frame_ids
    nv = model.nv
    zero = np.zeros(nv)

    def f(y):
        a, _ = kkt_acceleration(model, data, frames, y[:nv], y[nv:], zero)
        return np.concatenate([y[nv:], a])

    ys = [np.array(y0, dtype=float)]
    for _ in range(steps):
        y = ys[-1]
        k1 = f(y)
        k2 = f(y + 0.5 * DT * k1)
        k3 = f(y + 0.5 * DT * k2)
        k4 = f(y + DT * k3)
        ys.append(y + DT / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
    return np.array(ys)


def kinetic_energy(robot, y):
    model = robot.model
    data = model.createData()
    nv = model.nv
    m = pin.crba(model, data, y[:nv])
    m = np.triu(m) + np.triu(m, 1).T
    return 0.5 * y[nv:] @ m @ y[nv:]


def coast(robot):
    """A zero-torque coast of the lying bordalba five-bar up through its type 2 singularity."""
    q0 = robot.inverse_kinematics(np.array([0.0, 0.22]))
    v0 = np.linalg.solve(robot.jacobian(q0), np.array([0.0, 0.5]))
    hold = minimum_jerk(q0, q0, DURATION, space="joint")
    return q0, v0, simulate(robot, PDController(hold, 0.0, 0.0), dt=DT, v0=v0,
                            max_error=100.0)


def test_a_coast_crosses_the_type_2_singularity_as_the_reference_does(bordalba_urdf):
    """The plant crosses into the other assembly mode, records it and goes on: the tree
    state equals the KKT reference's to 1e-9 rad, energy is conserved and the loop stays
    closed on both sides."""
    robot = pinfivebar.load_robot(bordalba_urdf)
    q0, v0, result = coast(robot)
    assert result.status == "ok", result.reason
    assert len(result.t) == round(DURATION / DT) + 1
    nq = robot.model.nq
    y0 = np.concatenate([robot.full_configuration(q0), robot.full_velocity(q0, v0)])
    want = reference_coast(robot, y0, len(result.t) - 1)
    np.testing.assert_allclose(result.q_full, want[:, :nq], rtol=0, atol=1e-9)
    assert result.closure_residual.max() <= 1e-9
    energy = np.array([kinetic_energy(robot, np.concatenate([q, v]))
                       for q, v in zip(result.q_full, want[:, nq:], strict=True)])
    assert np.ptp(energy) / energy[0] < 1e-7
    # Exactly one crossing, where the reference's distal links align.
    assert len(result.crossings) == 1
    crossing = result.crossings[0]
    assert (crossing.before, crossing.after) == ("+", "-")
    legs = robot.legs
    sine = legs.distal_cross(want[:, robot.motor_v_idx], want[:, robot.passive_v_idx],
                             pinfivebar.model.legs.ARRAYS)
    k = int(np.flatnonzero(np.diff(np.sign(sine)))[0])
    assert result.t[k] <= crossing.time <= result.t[k + 1]
    # Past it the endpoint is on the other side of the elbows' line.
    assert np.all(np.sign(sine[k + 1:]) == -1.0)


def test_the_same_crossing_on_both_backends(bordalba_urdf):
    """The Python and the compiled backend record the same crossing and the same run."""
    runs = [coast(pinfivebar.load_robot(bordalba_urdf, backend=b))[2]
            for b in ("python", "compiled")]
    want, got = runs
    assert len(got.crossings) == len(want.crossings) == 1
    assert got.crossings[0][1:] == want.crossings[0][1:] == ("+", "-")
    assert abs(got.crossings[0].time - want.crossings[0].time) < 1e-9
    np.testing.assert_allclose(got.q_full, want.q_full, rtol=0, atol=1e-11)


def test_crossings_are_saved_and_loaded(bordalba_urdf, tmp_path):
    """A saved run keeps its crossings (time and modes)."""
    result = coast(pinfivebar.load_robot(bordalba_urdf))[2]
    back = SimulationResult.load(result.save(tmp_path / "run.npz"))
    assert back.crossings == result.crossings
    assert isinstance(back.crossings[0], Crossing)


def test_a_drifted_state_at_the_singularity_is_projected_onto_the_loop(bordalba_urdf):
    """Next to a type 2 singularity the passive joints alone cannot close a drifted loop;
    the projection then takes the smallest step over every joint, and closes it (position
    and speed) instead of failing. (A wide singular tolerance puts the sample next to the
    crossing inside the band where that step is taken.)"""
    settings = pinfivebar.Settings(singular_tolerance=0.2)
    robot = pinfivebar.load_robot(bordalba_urdf, settings=settings)
    result = coast(pinfivebar.load_robot(bordalba_urdf))[2]
    sine = robot.legs.distal_cross(result.q_full[:, robot.motor_v_idx],
                                   result.q_full[:, robot.passive_v_idx],
                                   pinfivebar.model.legs.ARRAYS)
    k = int(np.argmin(np.abs(sine)))
    q_near = result.q_full[k]
    jp = robot.closure_jacobian(q_near)[:, robot.passive_v_idx]
    assert abs(np.linalg.det(jp)) < robot.topology.det_tolerance  # the band
    nv = robot.model.nv
    drifted = q_near.copy()
    drifted[robot.passive_v_idx] += 1e-6
    states = np.zeros((2, 2 * nv))
    states[0, :nv] = drifted
    states[0, nv:] = [0.3, -0.2, 0.1, 0.4]  # off the loop's speeds too
    tips = np.zeros((2, 6))
    status, _ = robot.implementation.hold(states, tips, 0, 1, np.zeros(nv), 1e-9, np.inf)
    assert status == pinfivebar.backends.Status.OK
    q_new, v_new = states[0, :nv], states[0, nv:]
    assert robot.closure_residual(q_new) <= robot.settings.projection_tolerance
    np.testing.assert_allclose(robot.closure_jacobian(q_new) @ v_new, 0.0, atol=1e-12)
    # The smallest step: within the drift of where it was, orthogonal to the loop's motions.
    assert np.linalg.norm(q_new - q_near) < 2e-6
    jac = robot.closure_jacobian(q_new)
    null = np.linalg.svd(jac)[2][2:].T
    assert np.linalg.norm(null.T @ (q_new - drifted)) < 1e-9
