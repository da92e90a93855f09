"""The public API: every exported name exists, and every public name has one import path.

A public name is one listed in the ``__all__`` of a pinfivebar module. Its home is the
module that defines it; it may be re-exported by the subpackage that holds that module
(the subpackage's ``__init__``, its small summary of public names) and by the top-level
``pinfivebar`` (the names a user needs), and by nothing else: no other module, no other
subpackage, no compatibility module.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from types import ModuleType

import pytest

import pinfivebar


def public_modules() -> dict[str, ModuleType]:
    """Every public pinfivebar module, imported: dotted name -> module."""
    found: dict[str, ModuleType] = {"pinfivebar": pinfivebar}
    for info in pkgutil.walk_packages(pinfivebar.__path__, "pinfivebar."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            found[info.name] = importlib.import_module(info.name)
    return found


MODULES = public_modules()
#: The subpackages (a module with a ``__path__``) other than the top level.
SUBPACKAGES = sorted(name for name, module in MODULES.items()
                     if hasattr(module, "__path__") and name != "pinfivebar")


def exporters() -> dict[tuple[str, int], list[str]]:
    """(name, id of the object) -> the modules whose ``__all__`` lists it under that name."""
    found: dict[tuple[str, int], list[str]] = {}
    for module_name, module in MODULES.items():
        for name in getattr(module, "__all__", ()):
            if hasattr(module, name):
                found.setdefault((name, id(getattr(module, name))), []).append(module_name)
    return found


def _is_package(name: str) -> bool:
    return hasattr(MODULES[name], "__path__")


def extra_paths(name: str, where: list[str]) -> list[str]:
    """The modules in ``where`` beyond the name's home, the packages above it and the top.

    The home of a class or a function is the module that defines it; of another object (a
    constant), the first module of ``where`` that is not a package.
    """
    rest = sorted(w for w in where if w != "pinfivebar")
    if not rest:
        return []
    modules = [w for w in rest if not _is_package(w)] or rest
    home = modules[0]
    obj = getattr(MODULES[home], name)
    if inspect.isclass(obj) or inspect.isfunction(obj):
        home = obj.__module__
    allowed = {home} | {home.rsplit(".", n)[0] for n in range(1, home.count("."))}
    return [w for w in rest if w not in allowed]


def test_every_exported_name_exists():
    """pinfivebar.__all__ is sorted and every name in it is importable."""
    assert pinfivebar.__all__ == sorted(pinfivebar.__all__)
    missing = [name for name in pinfivebar.__all__ if not hasattr(pinfivebar, name)]
    assert not missing
    assert pinfivebar.__version__


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_name_in_all_exists(module):
    """Each module's ``__all__`` names objects that the module has, once each."""
    names = list(getattr(MODULES[module], "__all__", ()))
    assert len(names) == len(set(names)), f"{module}.__all__ has duplicates"
    missing = [name for name in names if not hasattr(MODULES[module], name)]
    assert not missing, f"{module}.__all__ names what it does not have: {missing}"


@pytest.mark.parametrize("package", SUBPACKAGES)
def test_every_subpackage_has_a_small_sorted_all(package):
    """Each subpackage lists its public names in a small, sorted ``__all__``."""
    names = getattr(MODULES[package], "__all__", None)
    assert names, f"{package} has no __all__"
    assert list(names) == sorted(names), f"{package}.__all__ is not sorted"
    assert len(names) <= 20, f"{package}.__all__ has {len(names)} names"


def test_no_name_has_two_import_paths():
    """No public object is exported by two modules beyond its home, its package, the top."""
    found = {f"{name}: {sorted(where)}" for (name, _), where in exporters().items()
             if extra_paths(name, where)}
    assert not found, "names with more than one import path:\n" + "\n".join(sorted(found))


def test_the_path_check_catches_a_second_path():
    """A name re-exported by another subpackage or by a sibling module is flagged."""
    assert extra_paths("simulate", ["pinfivebar", "pinfivebar.simulation",
                                    "pinfivebar.simulation.loop"]) == []
    assert extra_paths("simulate", ["pinfivebar.simulation.loop", "pinfivebar.tutorial"]) == [
        "pinfivebar.tutorial"]
    assert extra_paths("SimulationResult", ["pinfivebar.simulation.loop",
                                            "pinfivebar.simulation.result"]) == [
        "pinfivebar.simulation.loop"]
    assert extra_paths("TUTORIAL_K", ["pinfivebar.tutorial.app", "pinfivebar.tutorial.reach"])


@pytest.mark.parametrize("old", ["analytic", "cli", "controllers", "geometry", "kinematics",
                                 "loading", "mjcf", "modes", "oracles", "planner", "plotting",
                                 "singularities", "stability", "sweep", "symbolic",
                                 "visualization", "worked_solution", "workspace"])
def test_old_top_level_modules_are_gone(old):
    """The compatibility modules of before the subpackages are deleted, not kept."""
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(f"pinfivebar.{old}")
