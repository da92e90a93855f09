"""The public names of pinfivebar.identification exist, and importing it stays light."""

from __future__ import annotations

import subprocess
import sys

import pinfivebar.identification as identification


def test_every_public_name_exists():
    assert identification.__all__ == sorted(identification.__all__)
    for name in identification.__all__:
        assert getattr(identification, name).__doc__, name


def test_import_does_not_load_scipy_signal_or_optimize():
    code = ("import sys, pinfivebar.identification; "
            "print([m for m in ('scipy.signal', 'scipy.optimize') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"
