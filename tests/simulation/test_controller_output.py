"""A controller's output is checked once, in the loop, the same way on both backends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinfivebar import InvalidInputError, PDController, simulate
from pinfivebar.tutorial import tutorial_reference


class Fixed(PDController):
    """A PD whose torque() returns a given object from t = 0.05 s on."""

    def __init__(self, out):
        super().__init__(tutorial_reference(), 0.02, 2.0)
        self.out = out

    def torque(self, t, q, v):  # noqa: D102
        return self.out if t >= 0.05 - 1e-12 else super().torque(t, q, v)


@pytest.mark.parametrize("out, shown", [
    (np.array([np.nan, 0.0]), "[nan, 0.0]"), ([0.0, math.inf], "[0.0, inf]"),
    ((-math.inf, 1.0), "[-inf, 1.0]")])
def test_non_finite_torque_ends_the_run_with_the_value(tutorial_robot, out, shown):
    """NaN or inf never reaches the plant: the run stops at that tick and says why."""
    res = simulate(tutorial_robot, Fixed(out), duration=0.2)
    assert res.status == "diverged"
    assert res.reason == (f"the controller failed: it returned the non-finite torque {shown} "
                          f"[N m] at t = 0.05 s")
    assert res.t[-1] == pytest.approx(0.05) and np.all(np.isfinite(res.q))


@pytest.mark.parametrize("out", [np.array([1.0]), np.zeros(3), 1.0, "ab", None,
                                 np.zeros((2, 1)), [1.0, "x"]])
def test_wrong_shapes_and_types_are_refused_with_the_value(tutorial_robot, out):
    """Shape (1,) is not broadcast, (3,), a float, a string or None are refused."""
    with pytest.raises(InvalidInputError, match=r"(?s)controller 'feedback' returned .* at "
                       r"t = 0.05 s; a controller must return 2 motor torques \[N m\]"):
        simulate(tutorial_robot, Fixed(out), duration=0.2)


def test_a_list_and_a_tuple_are_torques(tutorial_robot):
    """Sequences of two numbers work as arrays do."""
    runs = [simulate(tutorial_robot, Fixed(o), duration=0.2)
            for o in ([0.01, -0.01], (0.01, -0.01), np.array([0.01, -0.01]))]
    assert all(r.ok for r in runs)
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    np.testing.assert_array_equal(runs[0].q, runs[2].q)
