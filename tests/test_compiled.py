"""The optional compiled build of the runtime core (``setup.py``: Cython, pure-Python
mode, declarations in the ``.pxd`` files beside the modules).

When it was built, the extension modules are what gets imported, and they are not
older than the sources they were compiled from.  Compiled or not, the classes that
users extend stay extendable: a Python subclass's override is what the runtime calls.
"""

from __future__ import annotations

import ast
import importlib
import importlib.machinery
from pathlib import Path

import pytest

from robomotion_actors.physics.world import World
from robomotion_actors.roles.bench_roles import Relay
from robomotion_actors.runs import bench
from robomotion_actors.runtime import Role, SerialRuntime

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("robomotion_actors", "protocols")


def built_extensions() -> dict[str, Path]:
    """Module name -> extension file, for every source module with one beside it."""
    found = {}
    for package in PACKAGES:
        for source in (ROOT / package).rglob("*.py"):
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                ext = source.with_name(source.stem + suffix)
                if ext.exists():
                    name = ".".join(source.relative_to(ROOT).with_suffix("").parts)
                    found[name] = ext
    return found


def test_the_compiled_modules_are_the_ones_imported_and_up_to_date():
    found = built_extensions()
    if not found:
        pytest.skip("pure-Python build (no compiled modules)")
    assert "robomotion_actors.runtime.base" in found
    for name, ext in found.items():
        module = importlib.import_module(name)
        assert Path(module.__file__).resolve() == ext.resolve(), name
        built = ext.stat().st_mtime
        for source in (ext.with_name(ext.name.split(".")[0] + ".py"),
                       ext.with_name(ext.name.split(".")[0] + ".pxd")):
            if source.exists():
                assert source.stat().st_mtime <= built, (
                    f"{ext.name} is older than {source.name}: rebuild with `pip install -e .`"
                )


def compiled_list() -> list[str]:
    """setup.py's ``COMPILED``, read from its source (importing it would run setup())."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "COMPILED" for t in node.targets
        ):
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no COMPILED list")


def test_no_extension_is_left_over_from_a_module_no_longer_compiled():
    """An extension beside a module that left ``COMPILED`` would still be imported in
    place of the source: delete it (a checkout that built it at an older commit)."""
    stray = sorted(set(built_extensions()) - set(compiled_list()))
    assert not stray, f"extensions of modules setup.py no longer compiles: {stray}"


def test_roles_stay_plain_python_classes():
    """Role subclasses are interpreted classes; only the runtime is compiled."""
    assert Relay.__module__ == "robomotion_actors.roles.bench_roles"
    assert Path(importlib.import_module(Relay.__module__).__file__).suffix == ".py"
    assert isinstance(Role, type) and Relay.__mro__[1] is Role


def test_a_python_subclass_of_a_runtime_overrides_what_the_runtime_calls():
    """The scheduler calls the subclass's ``wake`` and ``turn``, and the subclass
    can keep attributes of its own."""
    calls = {"wake": 0, "turn": 0}

    class Counting(SerialRuntime):
        def wake(self, m) -> None:
            calls["wake"] += 1
            super().wake(m)

        def turn(self, m) -> None:
            calls["turn"] += 1
            self.last = m.id
            super().turn(m)

    world = World([(0, 0, 0), (1, 0, 0)])
    rt = Counting(world, [Relay(0, hops=3), Relay(1)])
    rt.start()
    for _ in range(4):
        rt.step()
    assert calls["wake"] >= 2 and calls["turn"] >= 2
    assert rt.delivered == 3 and rt.last in (0, 1)


def test_the_benchmarks_say_which_build_they_measured():
    result = bench.flood_bench(3)
    assert result["compiled_runtime"] is bench.compiled_runtime() is bool(built_extensions())
