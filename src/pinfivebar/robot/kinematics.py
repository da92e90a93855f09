"""The kinematics part of a robot: the motor chart onto its state, the endpoint, IK.

:class:`Kinematics` holds one robot's model data (the Pinocchio model and data, the
topology, the five-bar's legs), its :class:`~.state.State` and its backend, and is the
only code that moves the state from motor coordinates:

- :meth:`Kinematics.at` places the state at the loop closed at motor angles ``q`` (the
  chart: Newton on the passive angles from the closed-form assembly of the legs in the
  robot's assembly mode, or, for a general loop, from the state's own configuration),
  and hands the backend the state's configuration when it does not hold it;
- :func:`endpoint_position` and :func:`endpoint_jacobian` are free functions on
  ``(model, data, topology, q_tree)``;
- :meth:`Kinematics.inverse_kinematics` iterates Newton steps on those, from the
  closed-form start of :func:`~pinfivebar.model.kinematics.five_bar_ik_start` (a
  five-bar) or from the state's motor angles (a general loop), each step at most
  :data:`IK_STEP` [rad] for a general loop so that it stays on its assembly branch.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..backends import Backend, Topology
from ..exceptions import ClosureError, SingularityError, WorkspaceError
from ..model.kinematics import five_bar_ik_start, solve_jacobian, type1_tolerance
from ..model.legs import Legs
from ..model.settings import Settings
from .state import State

__all__ = ["IK_STEP", "Kinematics", "endpoint_jacobian", "endpoint_position"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Largest motor step [rad] of one inverse-kinematics iteration of a general loop.
IK_STEP = 0.2


def endpoint_position(model: pin.Model, data: pin.Data, topology: Topology,
                      q_tree: np.ndarray) -> np.ndarray:
    """Endpoint (x, y) [m] at a tree configuration (a general loop: in its plane)."""
    pin.forwardKinematics(model, data, q_tree)
    point = pin.updateFramePlacement(model, data, topology.endpoint_id).translation
    loop = topology.loop
    return point[:2].copy() if loop is None else loop.to_plane(point)


def endpoint_jacobian(model: pin.Model, data: pin.Data, topology: Topology,
                      q_tree: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Endpoint Jacobian in motor coordinates, ``J_tree S``, shape (2, n) [m/rad]."""
    pin.computeJointJacobians(model, data, q_tree)
    j = pin.getFrameJacobian(model, data, topology.endpoint_id, _LWA)
    loop = topology.loop
    return (j[:2] if loop is None else loop.plane.T @ j[:3]) @ s


class Kinematics:
    """The motor chart, endpoint and inverse kinematics of one robot.

    Args:
        model: Pinocchio model of the tree.
        data: Pinocchio data for the kinematics calls.
        topology: Motors, passive joints and closure frames.
        legs: The five-bar's legs (None: a tree or a general loop).
        backend: The robot's backend (closes the loop, computes S).
        state: The robot's state, which this part moves.
        settings: Tolerances and iteration counts.
        working_mode: Elbow signs for the closed-form IK start.
        assembly_mode: Side on which the distal links meet (the chart's branch).
    """

    def __init__(self, model: pin.Model, data: pin.Data, topology: Topology,
                 legs: Legs | None, backend: Backend, state: State, settings: Settings,
                 working_mode: str, assembly_mode: str) -> None:
        self.model, self.data, self.topology, self.legs = model, data, topology, legs
        self.backend, self.state, self.settings = backend, state, settings
        self.working_mode, self.assembly_mode = working_mode, assembly_mode
        self._sigma = 1.0 if assembly_mode == "+" else -1.0
        scale = legs.length_scale if legs is not None else (
            topology.loop.length_scale if topology.loop is not None else 1.0)
        self._coincidence = settings.coincidence_tolerance * scale
        self._loaded = -1  # the state version the backend holds (-1: none)
        # A general loop is closed by walking the motors from the configuration the
        # backend holds (its current assembly), not from a closed-form guess.
        self._walks = topology.loop is not None
        # A loop with free joints: the motor terms read their speeds off the state.
        self._free = list(topology.free_idx)

    # ----------------------------------------------------------------- the chart
    def at(self, q: np.ndarray) -> None:
        """Put the state, and the backend, at motor angles ``q`` [rad] (checked array).

        At the state's own motor angles the state is kept as it is (whatever branch it
        is on); elsewhere the loop is closed at ``q`` (the chart) and written to it: a
        five-bar from the closed-form assembly in the robot's assembly mode, a general
        loop by walking its motors from the state's configuration (its free joints, if
        any, held at the state's angles; the backend reads their speeds off the state).

        Raises:
            ClosureError: If the loop cannot close at ``q``.
            SingularityError: If the passive closure Jacobian is singular (type 2).
        """
        items = q.tolist()
        state, backend = self.state, self.backend
        if state.version == 0 or items != state.motor_values:
            if self._walks and self._loaded != state.version and state.version > 0:
                self.load()  # a general loop's closure walks from the state's assembly
            backend.close(self._guess(items))
            state.q_tree = backend.configuration()
            self._loaded = state.version
        elif self._loaded != state.version or backend.key is None:
            self.load()
        if self._free:  # the free joints' angles are the state's; so are their speeds
            backend.set_velocity(state.v_tree)

    def load(self) -> None:
        """Hand the backend the state's configuration (its terms are computed there)."""
        self.backend.set_configuration(self.state.q_tree)
        self._loaded = self.state.version

    def _guess(self, items: list[float]) -> np.ndarray:
        """Tree configuration at motor angles ``items`` from the closed-form assembly."""
        guess = [0.0] * self.model.nq
        for i, value in zip(self.topology.motor_idx, items, strict=True):
            guess[i] = value
        if self.legs is not None:
            p_left, p_right = self.topology.passive_idx
            guess[p_left], guess[p_right] = self.legs.passive_angles(
                items[0], items[1], self._sigma, self._coincidence)
        return np.array(guess)

    # ----------------------------------------------------------------- endpoint
    def endpoint(self, q: np.ndarray) -> np.ndarray:
        """Endpoint (x, y) [m] at motor angles q [rad] (checked array)."""
        self.at(q)
        return endpoint_position(self.model, self.data, self.topology, self.state.q_tree)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Endpoint Jacobian dx/dq [m/rad] at motor angles q [rad] (checked array)."""
        self.at(q)
        return endpoint_jacobian(self.model, self.data, self.topology, self.state.q_tree,
                                 self.backend.null_space())

    def type1_tolerance(self) -> float:
        """|det J| [m^2] below which a five-bar is at a type 1 singularity (0 otherwise)."""
        return type1_tolerance(self.legs, self.settings.singular_tolerance)

    # ----------------------------------------------------------------- inverse kinematics
    def inverse_kinematics(self, x: np.ndarray) -> np.ndarray:
        """Motor angles [rad] that put the endpoint at x [m] (checked, shape (2,)).

        Raises:
            WorkspaceError: If x is outside the workspace of this working and assembly
                mode, or (a general loop) not reachable from the state's assembly.
        """
        if self.legs is None:
            return self._loop_inverse_kinematics(x)
        modes = (f"working mode {self.working_mode!r} and assembly mode "
                 f"{self.assembly_mode!r}")
        q = five_bar_ik_start(self.legs, x, self.working_mode, self.assembly_mode,
                              margin=self._coincidence)
        s = self.settings
        tolerance = self.type1_tolerance()
        for _ in range(s.ik_max_iterations):
            try:
                err = x - self.endpoint(q)
            except ClosureError as exc:
                raise WorkspaceError(
                    f"endpoint {x.tolist()} m is outside the workspace of {modes}: {exc}",
                    point=x) from exc
            if float(np.linalg.norm(err)) <= s.ik_tolerance:
                return q
            q = q + solve_jacobian(self.jacobian(q), err, q, tolerance)
        raise WorkspaceError(
            f"inverse kinematics did not converge for endpoint {x.tolist()} m in {modes} "
            f"(error {float(np.linalg.norm(err)):.3g} m)", point=x)

    def _loop_inverse_kinematics(self, x: np.ndarray) -> np.ndarray:
        """Newton iterations from the state's motor angles (a general loop)."""
        s = self.settings
        q = self.state.motor_angles
        err = np.full(2, np.inf)
        for _ in range(5 * s.ik_max_iterations):
            try:
                err = x - self.endpoint(q)
                if float(np.linalg.norm(err)) <= s.ik_tolerance:
                    return q
                step = np.linalg.solve(self.jacobian(q), err)
            except (ClosureError, SingularityError, np.linalg.LinAlgError) as exc:
                raise WorkspaceError(
                    f"endpoint {x.tolist()} m is not reachable from the current assembly of "
                    f"the loop (inverse kinematics from q = {q.tolist()} rad): {exc}",
                    point=x) from exc
            largest = float(np.max(np.abs(step)))
            q = q + (step if largest <= IK_STEP else step * (IK_STEP / largest))
        raise WorkspaceError(
            f"inverse kinematics did not converge for endpoint {x.tolist()} m from the "
            f"current assembly of the loop (error {float(np.linalg.norm(err)):.3g} m)",
            point=x)
