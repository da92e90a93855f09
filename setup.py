"""Build of the optional compiled engine ``pinfivebar._engine`` (the rest: pyproject.toml).

The engine is one C++ file on Pinocchio's header-only templates (``crba``, ``rnea``,
``constraintDynamics``), bound with pybind11. Its headers come from the build
requirements: Pinocchio and Boost from the ``pin`` wheel's cmeel prefix, Eigen from
``cmeel-eigen``. Without a C++ compiler the build skips the engine with a warning and the
package runs its Python implementation of the same steps.
"""

from __future__ import annotations

import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

# The compile definitions Pinocchio's CMake config exports to its users.
PINOCCHIO_DEFINES = [
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ("NDEBUG", None),
]


def _cmeel_include() -> list[str]:
    """Include directories of the cmeel prefix that holds Pinocchio's headers."""
    for entry in map(Path, sys.path):
        include = entry / "cmeel.prefix" / "include"
        if (include / "pinocchio" / "config.hpp").is_file():
            dirs = [str(include)]
            if (include / "eigen3" / "Eigen" / "Core").is_file():
                dirs.append(str(include / "eigen3"))
            return dirs
    return []


class BuildEngine(build_ext):
    """Find the headers at build time (inside pip's build environment) and set flags."""

    def build_extensions(self) -> None:  # noqa: D102
        import pybind11

        unix = self.compiler.compiler_type == "unix"
        for ext in self.extensions:
            ext.include_dirs += [pybind11.get_include(), *_cmeel_include()]
            ext.extra_compile_args += (["-std=c++17", "-O3", "-g0", "-fvisibility=hidden", "-w"]
                                       if unix else ["/std:c++17", "/O2", "/bigobj", "/EHsc"])
        super().build_extensions()


setup(
    ext_modules=[Extension("pinfivebar._engine", ["src/pinfivebar/_engine.cpp"],
                           define_macros=PINOCCHIO_DEFINES, language="c++", optional=True)],
    cmdclass={"build_ext": BuildEngine},
)
