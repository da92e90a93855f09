"""Settings: checked where written, and the same object reaches both backends."""

from __future__ import annotations

import numpy as np
import pytest

import pinfivebar
from pinfivebar import ClosureError, InvalidInputError, Settings


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"closure_tolerance": 0.0}, "Settings.closure_tolerance must be a finite number > 0, got 0.0"),
    ({"prox_mu": float("nan")}, "Settings.prox_mu must be a finite number > 0, got nan"),
    ({"closure_max_iterations": 0}, "Settings.closure_max_iterations must be an integer >= 1, "
                                    "got 0"),
    ({"ik_max_iterations": 2.5}, "Settings.ik_max_iterations must be an integer >= 1, got 2.5"),
    ({"projection_threshold": "tight"}, "Settings.projection_threshold must be a finite number "
                                        "> 0, got 'tight'"),
])
def test_bad_settings_are_refused(kwargs, message):
    """Each bad value names its field and the value."""
    with pytest.raises(InvalidInputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Settings(**kwargs)


def test_the_settings_reach_the_backend(tutorial_urdf, backend):
    """A tolerance of 1e-300 m no Newton iteration reaches (the closed-form guess is off by
    round-off) fails the closure solve on either backend; a loose one stops early."""
    settings = Settings(closure_tolerance=1e-300, closure_max_iterations=1)
    robot = pinfivebar.load_robot(tutorial_urdf, settings=settings)
    assert robot.backend == backend and robot.settings is settings
    with pytest.raises(ClosureError, match="did not converge at q = \\[1.0, 0.3\\] rad"):
        robot.mass_matrix(np.array([1.0, 0.3]))
    loose = pinfivebar.load_robot(tutorial_urdf, settings=Settings(closure_tolerance=1e-3))
    assert loose.closure_residual(loose.full_configuration([1.0, 0.3])) <= 1e-3
    with pytest.raises(InvalidInputError, match="settings must be a pinfivebar Settings"):
        pinfivebar.load_robot(tutorial_urdf, settings={"closure_tolerance": 1e-3})
