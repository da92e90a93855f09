"""Build of the optional compiled engine ``pinfivebar._engine`` (the rest: pyproject.toml).

The engine is one C++ file on Pinocchio's header-only templates (``crba``, ``rnea``, frame
Jacobians), bound with pybind11. Its headers come from the build
requirements: Pinocchio and Boost from the ``libpinocchio`` wheel's cmeel prefix, Eigen from
``cmeel-eigen``. Without a C++ compiler the build skips the engine with a warning and the
package runs its Python implementation of the same steps.

With a Unix compiler the file is compiled in parts (``-DPINFIVEBAR_PART=1..4``, see the
head of the file), in parallel, and the objects are linked into one extension: each part
needs at most ~1.45 GB of compiler memory.
``PINFIVEBAR_BUILD_JOBS`` sets the number of parallel compilations (default: the CPU
count; 1 for the least memory).
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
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
# Parts of _engine.cpp, the longest to compile first (2 workers finish together).
ENGINE_PARTS = (4, 3, 2, 1)
# -O3: the RK4 loop runs ~12% faster than with -O2, which saves no measurable build time
# (the compiler's front end dominates) and ~0.1 GB of memory in the largest part.
UNIX_FLAGS = ["-std=c++17", "-O3", "-g0", "-fvisibility=hidden", "-w"]
# The bindings (part 1, off the hot path) at -O1: 13 -> 10 s of compiling, no measurable
# run-time cost. Part 2 (construction, and the Coulomb-friction step with Eigen's SVD, moved
# there to keep part 3 under 1.5 GB) at -O2: 1.40 GB, against 1.45 GB at -O3.
PART_FLAGS = {1: ["-O1"], 2: ["-O2"]}
# GCC collects its garbage sooner: the largest part peaks at 1.33 GB instead of 1.46 GB
# (kbytes of /usr/bin/time), for ~1.5 s more compiling. Not given to clang.
GCC_MEMORY_FLAGS = ["--param", "ggc-min-expand=30", "--param", "ggc-min-heapsize=262144"]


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
    """Find the headers at build time (inside pip's build environment), set flags, and
    compile the engine's parts in parallel."""

    def build_extensions(self) -> None:  # noqa: D102
        import pybind11

        unix = self.compiler.compiler_type == "unix"
        gcc = unix and "clang" not in " ".join(getattr(self.compiler, "compiler_so", []))
        for ext in self.extensions:
            ext.include_dirs += [pybind11.get_include(), *_cmeel_include()]
            ext.extra_compile_args += (UNIX_FLAGS + (GCC_MEMORY_FLAGS if gcc else []) if unix
                                       else ["/std:c++17", "/O2", "/bigobj", "/EHsc"])
        super().build_extensions()

    def build_extension(self, ext: Extension) -> None:  # noqa: D102
        if self.compiler.compiler_type != "unix":  # one translation unit
            super().build_extension(ext)
            return
        jobs = int(os.environ.get("PINFIVEBAR_BUILD_JOBS", os.cpu_count() or 1))

        def compile_part(part: int) -> list[str]:
            return self.compiler.compile(
                ext.sources, output_dir=os.path.join(self.build_temp, f"part{part}"),
                macros=[*ext.define_macros, ("PINFIVEBAR_PART", str(part))],
                include_dirs=ext.include_dirs,
                extra_postargs=[*ext.extra_compile_args, *PART_FLAGS.get(part, [])],
                depends=ext.depends)

        with ThreadPoolExecutor(max(1, min(jobs, len(ENGINE_PARTS)))) as pool:
            objects = [obj for objs in pool.map(compile_part, ENGINE_PARTS) for obj in objs]
        self.compiler.link_shared_object(
            objects, self.get_ext_fullpath(ext.name), libraries=self.get_libraries(ext),
            library_dirs=ext.library_dirs, runtime_library_dirs=ext.runtime_library_dirs,
            extra_postargs=ext.extra_link_args, export_symbols=self.get_export_symbols(ext),
            build_temp=self.build_temp, target_lang="c++")


setup(
    ext_modules=[Extension("pinfivebar._engine", ["src/pinfivebar/_engine.cpp"],
                           define_macros=PINOCCHIO_DEFINES, language="c++", optional=True)],
    cmdclass={"build_ext": BuildEngine},
)
