"""Oracles: independent reference models that the tests compare the package with.

The tutorial's handwritten alpha/beta/gamma model (:mod:`~pinfivebar.oracles.analytic`)
and its symbolic Lagrange derivation (:mod:`~pinfivebar.oracles.symbolic`). They are
written apart from Pinocchio on purpose, so they sit on top of the model only: an oracle
may import the model layer (and the private helpers) but nothing else, and model,
backends and robot must never import an oracle, or the check would compare the code with
itself. The apps may use them to print the tutorial's numbers beside the package's.
"""
