"""One source of truth for the codes: the engine's exported tables equal Python's.

The Python backend runs without the engine, so Python keeps its tables
(:data:`~pinfivebar.backends.protocol.LAWS`, ``INTEGRATORS``, ``Status``); the engine
exports its own from its C++ enums (``_engine.LAWS``, ``_engine.INTEGRATORS``,
``_engine.STATUS``), and here they are compared. The backend registry is one dict.
"""

from __future__ import annotations

import pytest

import pinfivebar
from pinfivebar.backends import BACKENDS, REGISTRY, Status, available_backends
from pinfivebar.backends.compiled import built
from pinfivebar.backends.protocol import ENGINE_STATUSES, INTEGRATORS, LAWS

needs_engine = pytest.mark.skipif(not built(), reason="the compiled backend was not built")


@needs_engine
def test_engine_law_and_integrator_codes_are_pythons():
    """The same names with the same codes, in the same order."""
    from pinfivebar import _engine

    assert list(_engine.LAWS.items()) == list(LAWS.items())
    assert list(_engine.INTEGRATORS.items()) == list(INTEGRATORS.items())


@needs_engine
def test_engine_coulomb_deadband_is_pythons():
    """The laws' Coulomb compensation counts a joint as at rest below one speed."""
    from pinfivebar import _engine
    from pinfivebar.model.motors import COULOMB_DEADBAND

    assert _engine.COULOMB_DEADBAND == COULOMB_DEADBAND


@needs_engine
def test_engine_status_codes_are_pythons():
    """The engine's outcomes are Status members of the same names and values.

    The other (the tracking bound) is found by Python after a run.
    """
    from pinfivebar import _engine

    assert _engine.STATUS == {s.name: s.value for s in ENGINE_STATUSES}
    python_only = set(Status) - set(ENGINE_STATUSES)
    assert python_only == {Status.TRACKING}
    assert not {s.value for s in python_only} & set(_engine.STATUS.values())


def test_one_registry_names_every_backend(tutorial_urdf):
    """The registry's keys are the classes' names, and load_robot accepts them and "auto".

    Each one that is available loads the robot under that name.
    """
    assert all(cls.name == name for name, cls in REGISTRY.items())
    assert BACKENDS == ("auto", *sorted(REGISTRY))
    assert set(available_backends()) <= set(REGISTRY)
    assert "python" in available_backends()
    assert available_backends() == tuple(
        sorted(name for name, cls in REGISTRY.items() if cls.available))
    for name in available_backends():
        assert pinfivebar.load_robot(tutorial_urdf, backend=name).backend == name
