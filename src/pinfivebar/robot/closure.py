"""The loop-closure part of a robot: free functions on ``(model, data, topology, q_tree)``.

What a robot says about its loop at a tree configuration: the closure frames'
positions, the residual ``|p_a - p_b|`` and the constraint Jacobian (planar for a
five-bar, that of :func:`~pinfivebar.model.loop.closure_terms` for a general loop).
:class:`~pinfivebar.robot.Robot` checks its arguments and calls these.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..backends import Topology
from ..model.loop import closure_terms

__all__ = ["closure_frame_positions", "closure_jacobian", "closure_residual",
           "endpoints"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def closure_jacobian(model: pin.Model, data: pin.Data, topology: Topology,
                     q_tree: np.ndarray) -> np.ndarray:
    """Closure constraint Jacobian d(p_a - p_b)/dq_tree [m/rad].

    Shape (2, nv) for a five-bar (its plane's rows), (3, nv) or (6, nv) for a general
    loop's 3d or 6d closure.
    """
    fa, fb = topology.frame_ids  # type: ignore[misc]  # a closed topology
    loop = topology.loop
    if loop is not None:
        return closure_terms(model, data, q_tree, (fa, fb), loop.contact)[1]
    pin.computeJointJacobians(model, data, q_tree)
    return (pin.getFrameJacobian(model, data, fa, _LWA)[:2]
            - pin.getFrameJacobian(model, data, fb, _LWA)[:2])


def closure_frame_positions(model: pin.Model, data: pin.Data, topology: Topology,
                            q_tree: np.ndarray) -> np.ndarray:
    """Positions [m] of the two closure frames at a tree configuration, shape (2, 3)."""
    pin.forwardKinematics(model, data, q_tree)
    return np.array([pin.updateFramePlacement(model, data, f).translation
                     for f in topology.frame_ids or ()])


def closure_residual(model: pin.Model, data: pin.Data, topology: Topology,
                     q_tree: np.ndarray) -> float:
    """Distance between the two closure frames at a tree configuration [m] (0: a tree)."""
    if not topology.closed:
        return 0.0
    pa, pb = closure_frame_positions(model, data, topology, q_tree)
    return float(np.linalg.norm(pa - pb))


def endpoints(model: pin.Model, data: pin.Data, topology: Topology, q_tree: np.ndarray
              ) -> np.ndarray:
    """Endpoints [m] of a batch of tree configurations, shape (N, nq) -> (N, 2).

    In the mechanism's plane for a general loop, else x-y.
    """
    frame, loop = topology.endpoint_id, topology.loop
    out = []
    for q in np.asarray(q_tree, dtype=float):
        pin.forwardKinematics(model, data, q)
        point = pin.updateFramePlacement(model, data, frame).translation
        out.append(point[:2].copy() if loop is None else loop.to_plane(point))
    return np.array(out).reshape(-1, 2)
