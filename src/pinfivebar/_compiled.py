"""The compiled engine: the robot's Pinocchio tree rebuilt in C++ (``pinfivebar._engine``).

:func:`make_engine` copies a :class:`~pinfivebar.robot.Robot`'s Pinocchio model -- joint
types, axes, placements, inertias, armature, gravity and the loop closure -- into the
extension's ``Engine``, which runs Pinocchio's C++ templates (``crba``, ``rnea``,
``constraintDynamics``, frame Jacobians) without a Python call in between. It returns
None when the extension was not built (no C++ compiler at install time), when the
environment variable ``PINFIVEBAR_PURE_PYTHON`` is set, or when the model has joints the
engine does not rebuild; the callers then use their Python implementation, which gives
the same numbers.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .robot import Robot

try:
    from . import _engine
except ImportError:  # built without a compiler: everything runs in Python
    _engine = None

__all__ = ["available", "make_engine"]

if _engine is not None:  # outcome codes of Engine.advance and Engine.run_affine
    OK, SPEED, NON_FINITE, PROJECTION = (_engine.OK, _engine.SPEED, _engine.NON_FINITE,
                                         _engine.PROJECTION)

_AXIS_KINDS = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
#: Largest difference [relative] between the engine's and Python's mass matrix at the check.
_CHECK_TOLERANCE = 1e-10


def available() -> bool:
    """True if the compiled engine is importable and not switched off."""
    return _engine is not None and not os.environ.get("PINFIVEBAR_PURE_PYTHON")


def make_engine(robot: Robot) -> Any | None:
    """The compiled engine of a robot, or None if it is unavailable for this robot."""
    if not available():
        return None
    model = robot.model
    kinds, axes = [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = jm.shortname()
        if name in _AXIS_KINDS:
            kinds.append(_AXIS_KINDS[name])
            axes.append(np.zeros(3))
        elif name == "JointModelRevoluteUnaligned":
            kinds.append(3)
            axes.append(np.array(jm.extract().axis, dtype=float))
        else:
            return None  # e.g. prismatic or free-flyer joints: the Python path handles them
    inertias = [model.inertias[j] for j in range(1, model.njoints)]
    engine = _engine.Engine(
        [int(model.parents[j]) for j in range(1, model.njoints)], kinds, np.array(axes),
        [model.jointPlacements[j].homogeneous for j in range(1, model.njoints)],
        [float(i.mass) for i in inertias], np.array([i.lever for i in inertias]),
        [np.array(i.inertia) for i in inertias], np.array(model.armature, dtype=float),
        np.array(model.gravity.linear, dtype=float), [int(i) for i in robot.motor_v_idx])
    if robot.is_closed:
        fa, fb = (model.frames[i] for i in robot._frame_ids)
        legs = np.array([[*leg.motor, leg.proximal, leg.distal, leg.motor_sign,
                          leg.passive_sign, leg.proximal_offset, leg.distal_offset]
                         for leg in robot._legs])
        from .modes import check_assembly_mode
        from .robot import CLOSURE_TOLERANCE
        engine.set_closure(int(fa.parentJoint), fa.placement.homogeneous, int(fb.parentJoint),
                           fb.placement.homogeneous, [int(i) for i in robot.passive_v_idx],
                           legs, float(check_assembly_mode(robot.assembly_mode)),
                           float(robot._length_scale), float(robot._det_tolerance),
                           CLOSURE_TOLERANCE)
    return engine if _same_tree(robot, engine) else None


def _same_tree(robot: Robot, engine: Any) -> bool:
    """Check the rebuilt tree against Pinocchio's Python model at one random state."""
    import pinocchio as pin

    model = robot.model
    rng = np.random.default_rng(1)
    q, v, a = (rng.uniform(-1.0, 1.0, model.nv) for _ in range(3))
    data = model.createData()
    m_py = pin.crba(model, data, q)
    m_py = np.triu(m_py) + np.triu(m_py, 1).T
    t_py = pin.rnea(model, data, q, v, a)
    scale = max(1.0, float(np.max(np.abs(m_py))), float(np.max(np.abs(t_py))))
    err = max(float(np.max(np.abs(engine.tree_mass_matrix(q) - m_py))),
              float(np.max(np.abs(engine.tree_rnea(q, v, a) - t_py))))
    return err <= _CHECK_TOLERANCE * scale
