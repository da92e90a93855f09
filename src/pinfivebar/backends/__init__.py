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
from .compiled import CompiledBackend
from .general import GeneralBackend
from .protocol import Backend, Status, Topology
from .python import PythonBackend

__all__ = ["BACKENDS", "Backend", "REGISTRY", "Status", "Topology", "available_backends",
           "make_backend"]

#: Every backend by name, the reference first: the one registry that
#: :func:`make_backend`, :func:`available_backends` and the tests read. A class's
#: ``available`` says whether this installation has it.
REGISTRY: dict[str, type[PythonBackend] | type[CompiledBackend]] = {
    PythonBackend.name: PythonBackend, CompiledBackend.name: CompiledBackend}
#: The names ``load_robot(..., backend=...)`` accepts: "auto" and the registry's.
BACKENDS = ("auto", *sorted(REGISTRY))


def available_backends() -> tuple[str, ...]:
    """Names of the backends this installation has, sorted (``"python"`` always)."""
    return tuple(sorted(name for name, cls in REGISTRY.items() if cls.available))


def _default() -> str | None:
    """What "auto" means from the environment (None: compiled if possible)."""
    if os.environ.get("PINFIVEBAR_PURE_PYTHON"):
        return "python"
    name = os.environ.get("PINFIVEBAR_BACKEND", "").strip().lower()
    if name and name not in REGISTRY:
        raise InvalidInputError(
            f"environment variable PINFIVEBAR_BACKEND={name!r} is not a backend; valid: "
            f"{sorted(REGISTRY)}")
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
    # The reference runs every robot (a general loop on its general form); the others
    # refuse what they cannot run (BackendError), and "auto" then falls back to it.
    python = GeneralBackend if topology.loop is not None else PythonBackend
    if name == PythonBackend.name:
        return python(model, topology, settings)
    cls = REGISTRY.get(name, CompiledBackend)  # "auto": the compiled one if it can
    if name != "auto" and (requested == name or topology.loop is None):
        return cls(model, topology, settings)
    try:
        return cls(model, topology, settings)
    except BackendError as exc:
        warnings.warn(f"pinfivebar: using the Python backend, the compiled one is not "
                      f"available: {exc}", RuntimeWarning, stacklevel=4)
        return python(model, topology, settings)
