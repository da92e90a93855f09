"""The loop-closure part of :class:`~pinfivebar.Robot`'s API (a base class of it).

:class:`ClosureMethods` holds what a robot says about its loop: the general loop's model
(:mod:`pinfivebar.model.loop`), the degree of mobility, the size, the closure frames'
positions, residual and constraint Jacobian, and the endpoints of a batch of tree
configurations.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ._validation import as_vector
from .exceptions import InvalidInputError
from .model.loop import LoopModel, closure_terms

__all__ = ["ClosureMethods"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ClosureMethods:
    """Loop-closure methods of a robot (mixed into :class:`~pinfivebar.Robot`)."""

    @property
    def loop(self) -> LoopModel | None:
        """The general loop (:mod:`pinfivebar.model.loop`), or None (five-bar or tree)."""
        self._sync()
        return self._topology.loop

    @property
    def mobility(self) -> int:
        """Degree of mobility: the tree's joints minus the rank of the constraint Jacobian.

        It equals the number of motors (checked at load); for a tree, every joint.
        """
        loop = self._topology.loop
        return self.n_motors if loop is None else loop.mobility

    @property
    def length_scale(self) -> float:
        """The robot's size [m]: the legs' or the loop's longest span (1 for a tree)."""
        loop = self._topology.loop
        return (self._legs.length_scale if self._legs is not None
                else loop.length_scale if loop is not None else 1.0)

    def endpoints(self, q_full: np.ndarray) -> np.ndarray:
        """Endpoints [m] of a batch of tree configurations [rad], shape (N, nq) -> (N, 2).

        In the mechanism's plane for a general loop (:attr:`loop`), else x-y.
        """
        model, data, frame = self.model, self.data, self._topology.endpoint_id
        loop = self._topology.loop
        out = []
        for q in np.asarray(q_full, dtype=float):
            pin.forwardKinematics(model, data, q)
            point = pin.updateFramePlacement(model, data, frame).translation
            out.append(point[:2].copy() if loop is None else loop.to_plane(point))
        return np.array(out).reshape(-1, 2)

    @property
    def singular_tolerance(self) -> float:
        """|det J_p| [m^2] below which the loop is at a type 2 singularity.

        ``settings.singular_tolerance`` times the product of the distal lengths: the sine
        of the angle between the distal links is below ``settings.singular_tolerance``
        (0 for a serial tree, which has no loop).
        """
        return self._topology.det_tolerance

    # ----------------------------------------------------------------- closure
    def closure_jacobian(self, q_full: np.ndarray) -> np.ndarray:
        """Planar closure constraint Jacobian d(p_a - p_b)/dq_tree, shape (2, nv) [m/rad]."""
        self._require_closed("closure_jacobian")
        q_full = as_vector(q_full, self.model.nq, "q_full")
        model, data = self.model, self.data
        fa, fb = self._topology.frame_ids
        loop = self._topology.loop
        if loop is not None:
            return closure_terms(model, data, q_full, (fa, fb), loop.contact)[1]
        pin.computeJointJacobians(model, data, q_full)
        return (pin.getFrameJacobian(model, data, fa, _LWA)[:2]
                - pin.getFrameJacobian(model, data, fb, _LWA)[:2])

    def closure_frame_positions(self, q_full: np.ndarray) -> np.ndarray:
        """Positions [m] of the two closure frames at a tree configuration, shape (2, 3)."""
        self._require_closed("closure_frame_positions")
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, as_vector(q_full, model.nq, "q_full"))
        return np.array([pin.updateFramePlacement(model, data, f).translation
                         for f in self._topology.frame_ids])

    def closure_residual(self, q_full: np.ndarray) -> float:
        """Distance between the two closure frames at a tree configuration [m]."""
        if not self.is_closed:
            return 0.0
        pa, pb = self.closure_frame_positions(q_full)
        return float(np.linalg.norm(pa - pb))

    def closure_residuals(self, q_full: np.ndarray) -> np.ndarray:
        """Closure residuals [m] of a batch of tree configurations, shape (N, nq) -> (N,)."""
        q_full = np.asarray(q_full, dtype=float)
        return np.array([self.closure_residual(q) for q in q_full]) if self.is_closed \
            else np.zeros(len(q_full))

    def _require_closed(self, what: str) -> None:
        if not self.is_closed:
            raise InvalidInputError(
                f"{what} needs a robot with a loop closure; {self.model.name!r} is a serial tree")

