"""Applications: the ``pinfivebar`` command line.

The top layer: it composes the others (loading, control, simulation, sweeps, figures,
the scene, the tutorial) into runs that write files, and it may import any layer (layers
import downward only: model -> backends -> robot -> io -> control -> planning ->
simulation -> viz -> tutorial -> apps). Nothing in the package imports apps. :func:`main`
is imported from :mod:`~pinfivebar.apps.cli` when first asked for, so that
``python -m pinfivebar.apps.cli`` runs the module once.
"""

from __future__ import annotations

from typing import Any

__all__ = ["main"]


def __getattr__(name: str) -> Any:
    """``main`` from :mod:`~pinfivebar.apps.cli`, imported on first use."""
    if name == "main":
        from .cli import main

        return main
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
