"""Applications: the ``pinfivebar`` command line.

The top layer: it composes the others (loading, control, simulation, sweeps, figures,
the scene, the tutorial) into runs that write files, and it may import any layer (layers
import downward only: model -> backends -> robot -> io -> control -> simulation -> viz ->
tutorial -> apps). Nothing in the package imports apps.
"""

from .cli import main

__all__ = ["main"]
