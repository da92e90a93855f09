"""Applications: the tutorial reproduced end to end and the ``pinfivebar`` command line.

The top layer: it composes the others (loading, control, simulation, sweeps, figures,
the scene) into runs that write files, and it may import any layer, including the
oracles (layers import downward only: model -> backends -> robot -> io -> control ->
simulation -> viz -> apps). Nothing in the package imports apps except the top-level
compatibility modules.
"""
