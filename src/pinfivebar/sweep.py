"""Compatibility path: the names of :mod:`pinfivebar.simulation.sweep`.

``pinfivebar.sweep`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .simulation.sweep import (
    SerialExecutor,
    SweepResult,
    SweepRow,
    gain_sweep,
)

__all__ = [
    "SerialExecutor",
    "SweepResult",
    "SweepRow",
    "gain_sweep",
]
