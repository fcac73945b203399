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


def test_a_python_role_subclasses_the_role_base_whatever_the_build():
    """Role subclasses outside ``roles/*.pxd`` (the benchmarks', the tests', Waterflow) stay
    interpreted classes, over a compiled ``Role`` or a plain one."""
    assert Relay.__module__ == "robomotion_actors.roles.bench_roles"
    assert Path(importlib.import_module(Relay.__module__).__file__).suffix == ".py"
    assert isinstance(Role, type) and Relay.__mro__[1] is Role


ROLE_MODULES = ("free", "lchild", "lmain")


def pxd_attributes(module: str) -> dict[str, set[str]]:
    """Class name -> the attributes ``roles/<module>.pxd`` declares for it."""
    declared: dict[str, set[str]] = {}
    cls = None
    for line in (ROOT / "robomotion_actors" / "roles" / f"{module}.pxd").read_text().splitlines():
        if line.startswith("cdef class "):
            cls = line.split()[2].split("(")[0].rstrip(":")
            declared[cls] = set()
        elif cls is not None and line.startswith("    cdef public "):
            names = line.removeprefix("    cdef public ").split(",")  # "type a, b, c"
            declared[cls] |= {names[0].split()[-1], *(n.strip() for n in names[1:])}
    return declared


@pytest.mark.parametrize("module", ROLE_MODULES)
def test_the_roles_pxd_declare_exactly_their_slots(module):
    """A compiled role keeps its state in the attributes its .pxd declares: a slot added to
    the .py must be declared there too (else the build fails and falls back to pure Python,
    or the attribute is missing), and a declaration without its slot would be state that
    ``state()`` and the checkpoints do not see."""
    roles = importlib.import_module(f"robomotion_actors.roles.{module}")
    declared = pxd_attributes(module)
    assert declared, module
    for name, attrs in declared.items():
        cls = getattr(roles, name)
        assert attrs == set(cls.__dict__.get("__slots__", ())), f"{module}.{name}"


def test_the_compiled_constants_of_the_orders_are_those_of_orders_py():
    """``roles/orders_c.pxd`` gives the compiled roles orders.py's constants as C values:
    each one must be orders.py's (a value changed there alone would change the compiled
    build's behaviour only)."""
    from robomotion_actors.roles import orders

    text = (ROOT / "robomotion_actors" / "roles" / "orders_c.pxd").read_text()
    values = {}
    for line in text.splitlines():
        parts = line.split("=")
        if line.startswith("    ") and len(parts) == 2 and not line.lstrip().startswith("#"):
            values[parts[0].strip()] = int(parts[1])
    assert len(values) > 40
    for name, value in values.items():
        assert getattr(orders, name) == value, name


class Loose(Role):
    """A role with no ``__slots__``: its state is a ``__dict__``."""

    def __init__(self) -> None:
        self.seen = [1, 2]


def test_the_roles_are_pickled_with_all_their_state():
    """Checkpoints pickle the roles: a compiled role, a Python subclass of one with slots
    of its own (roles/turn.py's), and a role with a ``__dict__`` come back the same."""
    import pickle

    from robomotion_actors.roles import orders as o
    from robomotion_actors.roles.free import Free
    from robomotion_actors.roles.lchild import LChild1
    from robomotion_actors.roles.lmain import LMain
    from robomotion_actors.roles.turn import Puller, TempChild

    main = LMain(0, 2, 4, o.TRUE_FRONT, o.HAS_ABOVE | o.ASM_TOLD, rev=3)
    main.pending = (2, o.LEFT)
    roles = [
        Free(o.GOTO, 1, 3, 4, 5, 2),
        LChild1(o.BACKEND, 1, 2, 4, 1),
        main,
        Puller(0, 2, 4, 1, 3, 2, 0),
        TempChild(o.MIDDLE, 0, 2, 4, 0, 1),
        Loose(),
    ]
    for role in roles:
        back = pickle.loads(pickle.dumps(role, protocol=pickle.HIGHEST_PROTOCOL))
        assert type(back) is type(role)
        assert back.state() == role.state()
        assert getattr(back, "__dict__", None) == getattr(role, "__dict__", None)
    assert main.state()[-1] == main.turns and pickle.loads(pickle.dumps(main)).pending == (2, 1)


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


# Runs the CLI with this checkout's extension modules hidden: the pure-Python sources of the
# very same code, in the same interpreter and environment.
PURE_RUN = """
import importlib.machinery as m, sys
root = sys.argv.pop(1)
ours = tuple(root + "/" + p for p in ("robomotion_actors", "protocols"))
def sources_only(path):
    if not path.startswith(ours):
        raise ImportError(path)
    return m.FileFinder(path, (m.SourceFileLoader, m.SOURCE_SUFFIXES),
                        (m.SourcelessFileLoader, m.BYTECODE_SUFFIXES))
sys.path_hooks.insert(0, sources_only)
sys.path_importer_cache.clear()
import robomotion_actors.roles.lmain as lmain, robomotion_actors.runtime.base as base
assert lmain.__file__.endswith(".py") and base.__file__.endswith(".py"), (lmain, base)
from cli.entry import main
sys.argv[0] = "robomotion"
main()
"""


@pytest.mark.slow
@pytest.mark.parametrize("config", ["lroute.toml", "reverse.toml"])
def test_the_compiled_and_the_pure_build_give_the_same_trace_with_a_turn(tmp_path, config):
    """The whole of a run with a turn (roles/turn.py's roles, Python subclasses of the
    compiled ones) and one with a reversal: byte for byte the same trace, compiled or not."""
    import subprocess
    import sys

    if not built_extensions():
        pytest.skip("pure-Python build (no compiled modules)")
    traces = []
    for name, prefix in (("compiled", []), ("pure", ["-c", PURE_RUN, str(ROOT)])):
        trace = tmp_path / f"{name}.jsonl"
        args = ["run", str(ROOT / "configs" / config), "--json", "--trace", str(trace)]
        if not prefix:
            prefix = ["-c", "import sys; from cli.entry import main; sys.argv[0] = 'r'; main()"]
        done = subprocess.run(
            [sys.executable, *prefix, *args], capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, done.stderr
        traces.append(trace.read_bytes())
    assert traces[0] == traces[1] and len(traces[0]) > 10_000
