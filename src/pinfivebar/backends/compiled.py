"""The compiled backend: the robot's tree rebuilt in C++ (``pinfivebar._engine``).

:class:`CompiledBackend` copies every quantity of the Pinocchio model that the Python
backend reads -- joint kinds and axes, placements, inertias, armature, gravity, the
joints' friction (``damping``, ``friction``), the loop closure -- and the
:class:`~pinfivebar.model.settings.Settings` into the extension's ``Engine``, which runs
Pinocchio's C++ templates (``crba``, ``rnea``, frame Jacobians and their time variation)
on a joint collection of revolute and prismatic joints only, and steps the loop's
equations of motion by solving their KKT system exactly (the system
``pin.constraintDynamics`` solves in the Python backend; ``Settings.prox_*`` apply there
only). It checks the rebuilt tree against the Python model once, at construction, and refuses the
model (:class:`~pinfivebar.exceptions.BackendError`) when the engine is not built, the
model has other joints, or the check fails. The engine's typed exceptions are mapped to
the package's errors here, once.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import BackendError, InvalidInputError
from ..model.motors import coulomb_sign
from ..model.settings import Settings
from .protocol import (
    LawRun,
    Status,
    Topology,
    closure_failure,
    mass_matrix_error,
    type2_singularity,
)

try:
    from .. import _engine
except ImportError as exc:  # built without a compiler: only the Python backend exists
    _engine = None  # type: ignore[assignment]
    _IMPORT_ERROR = str(exc)
else:
    _IMPORT_ERROR = ""

__all__ = ["CompiledBackend", "built", "unavailable_reason"]

_KINDS = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2,
          "JointModelRevoluteUnaligned": 3, "JointModelPX": 4, "JointModelPY": 5,
          "JointModelPZ": 6, "JointModelPrismaticUnaligned": 7}
#: Engine outcome codes to the one Status enum, from the engine's own table (its names
#: are Status's; tests/backends/test_codes.py checks the codes).
_STATUS = {} if _engine is None else {
    code: Status[name] for name, code in _engine.STATUS.items()}


def built() -> bool:
    """True if the extension ``pinfivebar._engine`` was built and imports."""
    return _engine is not None


def unavailable_reason() -> str:
    """Why the extension is missing ("" if it is there)."""
    if _engine is None:
        return (f"the extension pinfivebar._engine was not built (no C++ compiler at install "
                f"time?): {_IMPORT_ERROR}")
    return ""


def _tree_arrays(model: pin.Model) -> tuple:
    """The engine's constructor arguments describing the tree (BackendError if it can't)."""
    kinds, axes = [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = jm.shortname()
        if name not in _KINDS:
            raise BackendError(
                f"the compiled backend handles revolute and prismatic joints only; joint "
                f"{model.names[j]!r} is a {name}")
        kinds.append(_KINDS[name])
        axes.append(np.array(jm.extract().axis, dtype=float) if name.endswith("Unaligned")
                    else np.zeros(3))
    inertias = [model.inertias[j] for j in range(1, model.njoints)]
    return ([int(model.parents[j]) for j in range(1, model.njoints)], kinds,
            np.array(axes).reshape(-1, 3),
            [model.jointPlacements[j].homogeneous for j in range(1, model.njoints)],
            [float(i.mass) for i in inertias], np.array([i.lever for i in inertias]),
            [np.array(i.inertia) for i in inertias], np.array(model.armature, dtype=float),
            np.array(model.gravity.linear, dtype=float))


class CompiledBackend:
    """The compiled backend (same operations and results as the Python one).

    Args:
        model: Pinocchio model of the tree.
        topology: Motors, passive joints and closure frames.
        settings: Tolerances and iteration counts.

    Raises:
        BackendError: If the engine is not built, cannot rebuild this tree, or its
            rebuilt tree differs from the model.
    """

    name = "compiled"
    available = _engine is not None  # the extension was built and imports (see built())

    def __init__(self, model: pin.Model, topology: Topology, settings: Settings) -> None:
        if _engine is None:
            raise BackendError(unavailable_reason())
        if topology.loop is not None:
            raise BackendError(
                f"the compiled engine runs planar five-bars (two passive joints, a 3d closure "
                f"in the x-y plane, motors on the base) and serial trees; this robot's loop "
                f"({topology.loop.contact} closure, {len(topology.passive_idx)} passive "
                f"joints) is a general loop: use the Python backend (backend='python')")
        self._topology = topology
        self._m = np.array(topology.motor_idx, dtype=int)
        self._motor_list = list(topology.motor_idx)
        try:
            engine_settings = _engine.Settings(**settings.engine_values())
            self._engine = _engine.Engine(*_tree_arrays(model), list(topology.motor_idx),
                                          engine_settings)
            if topology.frame_ids is not None:
                fa, fb = (model.frames[i] for i in topology.frame_ids)
                self._engine.set_closure(int(fa.parentJoint), fa.placement.homogeneous,
                                         int(fb.parentJoint), fb.placement.homogeneous,
                                         list(topology.passive_idx), topology.det_tolerance)
            damping, coulomb = (np.array(x, dtype=float) for x in (model.damping, model.friction))
            self._damping, self._coulomb = damping, coulomb
            if np.any(damping != 0.0) or np.any(coulomb != 0.0):
                self._engine.set_friction(damping, coulomb)
        except (ValueError, IndexError) as exc:
            raise BackendError(f"the compiled engine refused the model: {exc}") from exc
        except (AttributeError, TypeError) as exc:  # an extension of another version
            raise BackendError(f"the extension pinfivebar._engine does not match this "
                               f"pinfivebar (rebuild it: pip install .): {exc}") from exc
        _check_tree(model, self._engine, settings.engine_check_tolerance)
        self.key: tuple[float, ...] | None = None

    def _call(self, method, *args):
        """Call an engine method at the current configuration, mapping its errors."""
        try:
            return method(*args)
        except _engine.SingularFailure as exc:
            message, value = exc.args
            q = self._engine.configuration()[self._m]
            if "mass matrix" in message:
                raise mass_matrix_error(q) from None
            raise type2_singularity(q, value) from None
        except _engine.ClosureFailure as exc:
            raise closure_failure(self._engine.configuration()[self._m], exc.args[1]) from None

    def close(self, guess: np.ndarray) -> None:  # noqa: D102 - see protocol.Backend
        self.key = None
        try:
            self._engine.close(guess)
        except _engine.SingularFailure as exc:
            raise type2_singularity(np.asarray(guess)[self._m], exc.args[1]) from None
        except _engine.ClosureFailure as exc:
            raise closure_failure(np.asarray(guess)[self._m], exc.args[1]) from None
        self.key = tuple(np.asarray(guess, dtype=float)[self._m].tolist())

    def set_configuration(self, q_full: np.ndarray) -> None:  # noqa: D102
        self._engine.set_configuration(q_full)
        values = q_full.tolist()
        self.key = tuple([values[i] for i in self._motor_list])

    def set_velocity(self, v_tree: np.ndarray) -> None:
        """Nothing to take: the engine runs no loop with free joints (no general loop)."""

    def configuration(self) -> np.ndarray:  # noqa: D102
        return self._engine.configuration()

    def null_space(self) -> np.ndarray:  # noqa: D102
        return self._call(self._engine.null_space)

    def mass_matrix(self) -> np.ndarray:  # noqa: D102
        return self._call(self._engine.mass_matrix)

    def bias_forces(self, v: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._call(self._engine.bias_forces, v)

    def forward_dynamics(self, v: np.ndarray, tau: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._call(self._engine.forward_dynamics, v, tau)

    def inverse_dynamics(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:  # noqa: D102
        return self._call(self._engine.inverse_dynamics, v, a)

    def friction_torque(self, v: np.ndarray) -> np.ndarray:  # noqa: D102
        v_tree = self.null_space() @ v
        return self.null_space().T @ (self._damping * v_tree
                                      + self._coulomb * coulomb_sign(v_tree))

    def motor_dynamics(self, v: np.ndarray) -> tuple:  # noqa: D102
        try:  # the hot call of model-based controllers: _call inlined
            return self._engine.motor_dynamics(v)
        except (_engine.SingularFailure, _engine.ClosureFailure):
            return tuple(self._call(self._engine.motor_dynamics, v))

    def path_terms(self, guess: np.ndarray, q: np.ndarray, dq: np.ndarray,  # noqa: D102
                   ddq: np.ndarray) -> tuple:
        self.key = None
        trees, a, b, c, s = self._call(self._engine.path_terms, guess, q, dq, ddq)
        return trees, a, b, c, s.reshape(len(q), -1, q.shape[1])

    def hold(self, states, tips, start, n_steps, tau, h, max_speed2, method=0):  # noqa: D102
        self.key = None
        status, valid = self._engine.hold(states, tips, start, n_steps, tau, h, max_speed2,
                                          method)
        return _STATUS[status], valid

    def run_law(self, states, tips, start, stop, offsets, gain, lim, every, h,  # noqa: D102
                max_speed2, method=0):
        self.key = None
        status, valid = self._engine.run_law(states, tips, start, stop, offsets, gain, lim,
                                             every, h, max_speed2, method)
        return _STATUS[status], valid

    def run_model_law(self, states: np.ndarray, tips: np.ndarray,  # noqa: D102
                      commands: np.ndarray, start: int, stop: int, run: LawRun
                      ) -> tuple[Status, int]:
        self.key = None
        try:  # the engine reads the run's attributes (its binding names them)
            status, valid = self._engine.run_model_law(states, tips, commands, start, stop, run)
        except ValueError as exc:  # the shapes it refuses: the Python backend's error
            raise InvalidInputError(str(exc)) from None
        return _STATUS[status], valid


def _check_tree(model: pin.Model, engine, tolerance: float) -> None:
    """Check the rebuilt tree against Pinocchio's Python model at one random state."""
    rng = np.random.default_rng(1)
    q, v, a = (rng.uniform(-1.0, 1.0, model.nv) for _ in range(3))
    data = model.createData()
    m_py = pin.crba(model, data, q)
    m_py = np.triu(m_py) + np.triu(m_py, 1).T
    t_py = pin.rnea(model, data, q, v, a)
    scale = max(1.0, float(np.max(np.abs(m_py))), float(np.max(np.abs(t_py))))
    err = max(float(np.max(np.abs(engine.tree_mass_matrix(q) - m_py))),
              float(np.max(np.abs(engine.tree_rnea(q, v, a) - t_py))))
    if not err <= tolerance * scale:
        raise BackendError(
            f"the compiled engine's tree differs from the Pinocchio model by {err:.3g} "
            f"(tolerance {tolerance:g} x {scale:.3g}): a model quantity it does not read?")
