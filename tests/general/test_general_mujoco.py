"""CAD-style general loops against MuJoCo: the same robot as an MJCF, a free fall.

The MJCF (:func:`cad_robots.mjcf_text`) is written from the same world data as the URDF,
with the closure as a ``<weld>`` (6d) or ``<connect>`` (3d) equality between sites at the
closure frames, contacts off and MuJoCo's RK4 at 0.1 ms. MuJoCo's equalities are stiff
springs (solref 0.5 ms) rather than exact constraints, so the two agree to its
constraint softness, far below the motion.
"""

from __future__ import annotations

import numpy as np
import pytest

import cad_robots
from cad_robots import load
from pinfivebar import PDController, minimum_jerk, simulate

mujoco = pytest.importorskip("mujoco")

DURATION = 0.5
#: Largest motor-angle difference [rad] allowed over the fall.
TOLERANCE = 1e-5


def test_free_fall_matches_mujoco(cad, backend):
    """Unactuated, from q = 0 with a motor speed: the motor angles agree along the run."""
    description, urdf = cad
    robot = load(urdf, backend)
    v0 = np.array([0.3, -0.2])
    hold = minimum_jerk(np.zeros(2), np.zeros(2), DURATION, space="joint")
    result = simulate(robot, PDController(hold, kp=0.0, kd=0.0), dt=1e-4, v0=v0,
                      max_error=10.0)
    assert result.status == "ok", result.reason
    model = mujoco.MjModel.from_xml_string(cad_robots.mjcf_text(description))
    data = mujoco.MjData(model)
    names = [robot.model.names[j] for j in range(1, robot.model.njoints)]
    qpos = [model.joint(n).qposadr[0] for n in names]
    qvel = [model.joint(n).dofadr[0] for n in names]
    data.qpos[qpos] = robot.full_configuration(np.zeros(2))
    data.qvel[qvel] = robot.full_velocity(np.zeros(2), v0)
    mujoco.mj_forward(model, data)
    motors = np.array(qpos)[robot.motor_v_idx]
    steps = int(round(DURATION / model.opt.timestep))
    worst = 0.0
    for k in range(1, steps + 1):
        mujoco.mj_step(model, data)
        if k % 500 == 0:
            worst = max(worst, float(np.abs(data.qpos[motors] - result.q[k]).max()))
    assert np.abs(result.q[-1]).max() > 0.3  # it moved
    assert worst <= TOLERANCE
