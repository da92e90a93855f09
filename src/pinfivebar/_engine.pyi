"""Type stub of the compiled engine (``_engine.cpp``, built by ``setup.py``).

The engine's bindings are described in ``pinfivebar.backends.compiled``, which is their one
user; to type checkers its attributes are ``Any``.
"""

from typing import Any

def __getattr__(name: str) -> Any: ...
