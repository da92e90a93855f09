"""Requests larger than the machine's memory are refused before allocating, with the numbers.

The estimates are checked against the peak allocation measured by :mod:`tracemalloc`
(numpy reports its buffers to it), the limit against psutil or ``/proc/meminfo`` and,
for a small machine, against an address-space limit set in a child process.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
import tracemalloc

import pytest

import pinfivebar
from pinfivebar import _memory
from pinfivebar.control.controllers import FeedforwardPDController, PDController
from pinfivebar.control.planner import minimum_jerk
from pinfivebar.exceptions import InvalidInputError, MemoryLimitError
from pinfivebar.model.workspace import compute_workspace

START, GOAL = (0.273, 0.273), (0.073, 0.173)  # [m], the tutorial's reach


def peak_bytes(call) -> int:
    """Peak traced allocation of ``call()`` [bytes]."""
    tracemalloc.start()
    try:
        call()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def independent_available() -> float:
    """The system's available memory [bytes], read here from /proc/meminfo."""
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemAvailable:"):
                return 1024.0 * float(line.split()[1])
    pytest.skip("no /proc/meminfo")


def test_memory_limit_error_is_a_memory_error_and_an_invalid_input():
    assert issubclass(MemoryLimitError, MemoryError)
    assert issubclass(MemoryLimitError, InvalidInputError)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/meminfo")
def test_available_memory_agrees_with_proc_meminfo():
    assert _memory.available_bytes() == pytest.approx(independent_available(), rel=0.2)


@pytest.mark.parametrize("resolution", [101, 301])
def test_workspace_estimate_covers_the_measured_peak(tutorial_robot, resolution):
    ws = compute_workspace(tutorial_robot, resolution=resolution)
    points = len(ws.x) * len(ws.y)
    peak = peak_bytes(lambda: compute_workspace(tutorial_robot, resolution=resolution))
    estimate = points * _memory.WORKSPACE_BYTES_PER_POINT
    assert peak <= estimate <= 3 * peak


@pytest.mark.parametrize("controller", [PDController, FeedforwardPDController])
def test_simulation_estimate_covers_the_measured_peak(tutorial_robot, controller):
    ref = minimum_jerk(START, GOAL, 1.0)
    ctl = controller(ref, 0.02, 2.0)
    pinfivebar.simulate(tutorial_robot, ctl, dt=5e-4)  # warm caches outside the count
    peak = peak_bytes(lambda: pinfivebar.simulate(tutorial_robot, ctl, dt=5e-4))
    samples = 1.0 / 5e-4 + 1
    per_sample = _memory.simulation_bytes_per_sample(tutorial_robot.model.nv,
                                                     tutorial_robot.n_motors)
    assert peak <= samples * per_sample <= 3 * peak


def test_huge_workspace_is_refused_with_the_request_and_the_limit(tutorial_robot):
    with pytest.raises(MemoryLimitError) as info:
        compute_workspace(tutorial_robot, resolution=10**5)
    exc = info.value
    # At least one float64 per point of a 10^5 x 10^5 grid (the longer side has 10^5).
    assert exc.needed >= 8 * 10**5 * 10**5 * 0.5
    assert exc.limit < exc.needed
    assert str(exc).startswith("compute_workspace(resolution=100000) with ")
    assert "grid points needs about " in str(exc)
    assert str(exc).endswith(" is available; use a smaller resolution")


def test_huge_simulation_is_refused_with_the_request_and_the_limit(tutorial_robot):
    ctl = PDController(minimum_jerk(START, GOAL, 2.0), 0.02, 2.0)
    with pytest.raises(MemoryLimitError) as info:
        pinfivebar.simulate(tutorial_robot, ctl, dt=1e-8)
    exc = info.value
    # 2 s at 1e-8 s: 2e8 samples, each at least the state (2 nv float64).
    assert exc.needed >= 2e8 * 8 * 2 * tutorial_robot.model.nv
    assert str(exc).startswith("simulate(duration = 2 s, dt = 1e-08 s) with 2e+08 samples "
                               "needs about ")
    assert str(exc).endswith("use a larger dt or a shorter duration")
    assert ctl.samples is None  # refused before binding (no reference sampled)


@pytest.mark.parametrize(("kwargs", "start", "value"), [
    ({"dt": "fast"}, "dt [s] must be", "'fast'"),
    ({"dt": -1e-9}, "dt [s] must be", "-1e-09"),
    ({"duration": math.nan}, "duration [s] must be", "nan"),
])
def test_invalid_steps_keep_their_own_message(tutorial_robot, kwargs, start, value):
    """The memory check leaves arguments it cannot read to simulate's own checks."""
    ctl = PDController(minimum_jerk(START, GOAL, 2.0), 0.02, 2.0)
    with pytest.raises(InvalidInputError) as info:
        pinfivebar.simulate(tutorial_robot, ctl, **kwargs)
    assert not isinstance(info.value, MemoryLimitError)
    assert str(info.value).startswith(start) and str(info.value).endswith(f"got {value}")


def test_a_lower_limit_refuses_what_it_cannot_hold(tutorial_robot, monkeypatch):
    """With 100 MB available, ~10^6 grid points (at least 8 MB each float64 array) are
    refused, ~9 * 10^4 are computed."""
    monkeypatch.setattr(_memory, "available_bytes", lambda: 100e6)
    with pytest.raises(MemoryLimitError, match=r"but only 100 MB is available"):
        compute_workspace(tutorial_robot, resolution=1001)
    assert compute_workspace(tutorial_robot, resolution=301).reachable.any()


def test_small_requests_are_not_checked(tutorial_robot, monkeypatch):
    """Below ALWAYS_AVAILABLE the limit is not even read."""
    def unreadable():
        raise AssertionError("the limit was read")

    monkeypatch.setattr(_memory, "available_bytes", unreadable)
    assert compute_workspace(tutorial_robot, resolution=31).reachable.any()
    ctl = PDController(minimum_jerk(START, GOAL, 0.3), 0.02, 2.0)
    assert pinfivebar.simulate(tutorial_robot, ctl).status == "ok"


SMALL_MACHINE = textwrap.dedent("""
    import resource, sys
    import pinfivebar
    from pinfivebar.control.controllers import PDController
    from pinfivebar.control.planner import minimum_jerk
    from pinfivebar.exceptions import MemoryLimitError

    robot = pinfivebar.load_robot()
    ctl = PDController(minimum_jerk((0.273, 0.273), (0.073, 0.173), 2.0), 0.02, 2.0)
    with open("/proc/self/statm") as f:
        used = int(f.read().split()[0]) * resource.getpagesize()
    room = 300 * 10**6
    resource.setrlimit(resource.RLIMIT_AS, (used + room, resource.RLIM_INFINITY))
    for name, call in [
            ("simulate", lambda: pinfivebar.simulate(robot, ctl, dt=1e-6)),
            ("workspace", lambda: pinfivebar.compute_workspace(robot, resolution=3000))]:
        try:
            call()
        except MemoryLimitError as exc:
            assert exc.limit <= room, exc.limit
            print(name, "refused:", exc)
        else:
            print(name, "ran")
    result = pinfivebar.simulate(robot, ctl, dt=1e-3)
    print("small run", result.status)
""")


@pytest.mark.usefixtures("backend")
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ulimit -v and /proc")
def test_small_machine_refuses_large_requests_and_runs_small_ones():
    """Under a 300 MB address-space limit: 2e6 samples and 9e6 points are refused."""
    done = subprocess.run([sys.executable, "-c", SMALL_MACHINE], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("simulate refused: simulate(duration = 2 s, dt = 1e-06 s) "
                               "with 2e+06 samples needs about ")
    assert lines[1].startswith("workspace refused: compute_workspace(resolution=3000) with "
                               "3000 x ")
    assert lines[2] == "small run ok"
