"""Compatibility path: the names of :mod:`pinfivebar.io.mjcf`.

``pinfivebar.mjcf`` keeps working for code written before the package had
subpackages; new code imports from the module named above.
"""

from .io.mjcf import (
    load_mjcf,
    mjcf_string,
    write_mjcf,
)

__all__ = [
    "load_mjcf",
    "mjcf_string",
    "write_mjcf",
]
