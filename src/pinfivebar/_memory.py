"""Memory budget of large requests (private): refuse a request before allocating it.

A workspace grid of ``resolution = 10**5`` or a simulation at ``dt = 1e-8`` s asks for
more memory than most machines have; numpy would then raise a bare ``MemoryError`` deep
inside, or the system would swap or kill the process. :func:`check_memory` compares an
estimate of a request with the memory available to this process (:func:`available_bytes`)
and raises :class:`~pinfivebar.exceptions.MemoryLimitError` naming both. The estimates
per grid point and per simulation sample are peak allocations measured with
:mod:`tracemalloc` plus a margin (the tests check that they stay above the measured peak).
"""

from __future__ import annotations

import math
import os
import sys

from .exceptions import MemoryLimitError

#: Peak bytes per grid point of ``compute_workspace`` (measured: 243 B, about thirty
#: float64 arrays of the grid's size at once).
WORKSPACE_BYTES_PER_POINT = 320


#: Requests up to this size [bytes] are not checked (reading the limit costs ~0.1 ms).
ALWAYS_AVAILABLE = 16e6


def simulation_bytes_per_sample(nv: int, n_motors: int) -> int:
    """Peak bytes per time sample of ``simulate`` for a tree of ``nv`` and ``n_motors``.

    The run's state (2 nv), closure frames (6), commands (n), the reference on the grid
    (t, q, v, a and the endpoint terms), the result's arrays and the copies made when it
    is assembled: measured 540 B for a five-bar (nv = 4, n = 2), estimated 768 B.
    """
    return 8 * (6 * nv + 16 * n_motors + 40)


def available_bytes() -> float:
    """Memory this process can still allocate [bytes] (``inf`` if nothing tells).

    The smallest of: the system's available memory (psutil if installed, else
    ``MemAvailable`` of ``/proc/meminfo``, else ``os.sysconf("SC_AVPHYS_PAGES")``), the
    room left under the address-space limit (``ulimit -v``) and under a cgroup v2
    memory limit.
    """
    limits = [_system_available(), _rlimit_room(), _cgroup_room()]
    return min((x for x in limits if x is not None), default=math.inf)


def check_memory(needed: float, request: str, advice: str) -> None:
    """Raise if ``needed`` bytes exceed the memory available to this process.

    Args:
        needed: Estimated peak memory of the request [bytes].
        request: The request in words, with its arguments (for the message).
        advice: How to make the request smaller (for the message).

    Raises:
        MemoryLimitError: If ``needed`` exceeds :func:`available_bytes` (requests up to
            :data:`ALWAYS_AVAILABLE` are not checked).
    """
    if needed <= ALWAYS_AVAILABLE:
        return
    limit = available_bytes()
    if needed > limit:
        raise MemoryLimitError(
            f"{request} needs about {_size(needed)} of memory, but only {_size(limit)} is "
            f"available; {advice}", needed=float(needed), limit=float(limit))


def check_simulation_memory(robot, controller, duration, dt) -> None:
    """Refuse a simulation whose samples would not fit in memory.

    Arguments that are not valid yet are left to ``simulate``'s own checks (this returns
    without a word), so their messages stay the ones that name them.

    Args:
        robot: The loaded robot (``robot.model.nv``, ``robot.n_motors``).
        controller: The controller (its reference's start and end times [s]).
        duration: Length of the run [s], or None for the reference's.
        dt: Integration step [s].

    Raises:
        MemoryLimitError: If the run's samples need more than the available memory.
    """
    try:
        step = float(dt)
        start = float(controller.reference.start_time)
        length = float(controller.reference.end_time - start if duration is None
                       else duration)
        per_sample = simulation_bytes_per_sample(robot.model.nv, robot.n_motors)
    except (AttributeError, TypeError, ValueError, OverflowError):
        return
    if not (math.isfinite(step) and math.isfinite(length) and step > 0.0 and length > 0.0):
        return
    samples = length / step + 2.0
    check_memory(samples * per_sample,
                 f"simulate(duration = {length:g} s, dt = {step:g} s) with {samples:.4g} "
                 f"samples", "use a larger dt or a shorter duration")


def _size(n_bytes: float) -> str:
    if not math.isfinite(n_bytes):
        return "unlimited memory"
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} B"


def _system_available() -> float | None:
    try:
        import psutil
    except ImportError:
        pass
    else:
        return float(psutil.virtual_memory().available)
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return 1024.0 * float(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def _rlimit_room() -> float | None:
    if sys.platform == "win32":
        return None
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            used = float(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return float(soft)
    return max(0.0, soft - used)


def _cgroup_room() -> float | None:
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as f:
            limit = f.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current", encoding="ascii") as f:
            used = float(f.read().strip())
    except (OSError, ValueError):
        return None
    return max(0.0, float(limit) - used)
