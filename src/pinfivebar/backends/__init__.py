"""Backends: one protocol, two implementations (Python reference, compiled C++).

``backend="auto"`` takes the compiled backend when it can run the robot and falls back
to Python with a :class:`RuntimeWarning` that says why. The environment variable
``PINFIVEBAR_BACKEND`` (``python`` or ``compiled``) sets what ``"auto"`` means, and
``PINFIVEBAR_PURE_PYTHON=1`` makes it ``python``. A general loop
(:mod:`pinfivebar.model.loop`) runs on the Python backend
(:class:`~.general.GeneralBackend`): asked for explicitly, the compiled backend refuses
it with a :class:`~pinfivebar.exceptions.BackendError`; ``"auto"`` (whatever the
environment variable says) falls back to Python with the warning.
"""

from __future__ import annotations

import os
import warnings

import pinocchio as pin

from ..exceptions import BackendError, InvalidInputError
from ..model.settings import Settings
from .compiled import CompiledBackend, built
from .general import GeneralBackend
from .protocol import Backend, Status, Topology
from .python import PythonBackend

__all__ = ["BACKENDS", "Backend", "Status", "Topology", "available_backends", "make_backend"]

#: The names ``load_robot(..., backend=...)`` accepts.
BACKENDS = ("auto", "compiled", "python")
_IMPLEMENTATIONS = {"python": PythonBackend, "compiled": CompiledBackend}


def available_backends() -> tuple[str, ...]:
    """Names of the backends this installation has (``"python"`` always)."""
    return ("compiled", "python") if built() else ("python",)


def _default() -> str | None:
    """What "auto" means from the environment (None: compiled if possible)."""
    if os.environ.get("PINFIVEBAR_PURE_PYTHON"):
        return "python"
    name = os.environ.get("PINFIVEBAR_BACKEND", "").strip().lower()
    if name and name not in _IMPLEMENTATIONS:
        raise InvalidInputError(
            f"environment variable PINFIVEBAR_BACKEND={name!r} is not a backend; valid: "
            f"{sorted(_IMPLEMENTATIONS)}")
    return name or None


def make_backend(name: str, model: pin.Model, topology: Topology, settings: Settings
                 ) -> Backend:
    """The backend ``name`` for a robot's tree.

    Args:
        name: One of :data:`BACKENDS`.
        model: Pinocchio model of the tree.
        topology: Motors, passive joints and closure frames.
        settings: Tolerances and iteration counts.

    Raises:
        InvalidInputError: On an unknown name.
        BackendError: If ``"compiled"`` was asked for and cannot run this robot.
    """
    if name not in BACKENDS:
        raise InvalidInputError(f"unknown backend {name!r}; valid: {list(BACKENDS)} "
                                f"(available here: {list(available_backends())})")
    requested = name
    if name == "auto":
        name = _default() or "auto"
    python = GeneralBackend if topology.loop is not None else PythonBackend
    if name == "python":
        return python(model, topology, settings)
    if name == "compiled" and (requested == "compiled" or topology.loop is None):
        return CompiledBackend(model, topology, settings)
    try:
        return CompiledBackend(model, topology, settings)
    except BackendError as exc:
        warnings.warn(f"pinfivebar: using the Python backend, the compiled one is not "
                      f"available: {exc}", RuntimeWarning, stacklevel=4)
        return python(model, topology, settings)
