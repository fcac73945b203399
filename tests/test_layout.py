"""The layout of the code: each part imports only the parts below it.

Read from the import statements themselves (``ast``), so the rule holds for the
code as written, not for whatever a test happened to load. The parts and what each
may import are the ones the package docstrings state (``robomotion_actors/__init__.py``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "robomotion_actors"

EVERYTHING = {
    "heap", "random_streams", "protocols", "physics", "transport", "output", "checks",
    "runtime", "roles", "runs", "services", "cli",
}
ALLOWED = {
    "heap": set(),
    "random_streams": set(),
    "protocols": set(),
    "physics": {"heap", "random_streams"},
    "transport": {"protocols", "random_streams"},
    "output": {"physics"},
    "checks": {"physics", "output"},
    "runtime": {"protocols", "transport", "physics", "random_streams", "heap"},
    "roles": {"runtime", "protocols", "physics"},
    "runs": EVERYTHING - {"services", "cli"},
    "services": EVERYTHING - {"cli"},
    "cli": EVERYTHING,
}
# Finer rules inside a permitted part: which of its modules may be named.
ONLY_MODULES = {
    # roles see the actor base and physics' vocabulary, never the world or the authority
    "roles": {"runtime": {"runtime.actor"}, "physics": {"physics.lattice", "physics.rules"}},
    # checks share no code with the authority's rules: the lattice's cell packing only
    "checks": {"physics": {"physics.lattice"}},
}


def source_files() -> list[Path]:
    files = []
    for top in (PACKAGE, "protocols", "cli"):
        files += sorted((ROOT / top).rglob("*.py"))
    return files


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def part_of(module: str) -> str | None:
    """The part a module belongs to, or None outside the project."""
    parts = module.split(".")
    if parts[0] in ("protocols", "cli"):
        return parts[0]
    if parts[0] != PACKAGE:
        return None
    return parts[1] if len(parts) > 1 else PACKAGE


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) for every import statement in the file, at any depth;
    ``from X import name`` yields ``X.name`` too, so a submodule imported by name counts."""
    tree = ast.parse(path.read_text(), str(path))
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.append((node.lineno, target))
            found += [(node.lineno, f"{target}.{a.name}") for a in node.names]
    return found


def within(module: str, part: str) -> str:
    """``robomotion_actors.physics.rules.SLIDE`` -> ``physics.rules`` (two levels)."""
    parts = module.split(".")
    if parts[0] == PACKAGE:
        parts = parts[1:]
    return ".".join(parts[:2])


def violations() -> list[str]:
    bad = []
    for path in source_files():
        me = part_of(module_name(path))
        if me == PACKAGE:  # the top-level __init__ only documents the parts
            continue
        for line, target in imports(path):
            part = part_of(target)
            if part is None or part == me:
                continue
            where = f"{path.relative_to(ROOT)}:{line}"
            if any(b.startswith(where + ":") for b in bad):
                continue  # one finding per import statement
            if part == PACKAGE:
                bad.append(f"{where}: imports the package root ({target})")
                continue
            if part not in ALLOWED[me]:
                bad.append(f"{where}: {me} may not import {part} ({target})")
                continue
            only = ONLY_MODULES.get(me, {}).get(part)
            name = within(target, part)
            if only is not None and "." in name and name not in only:
                bad.append(f"{where}: {me} may import only {sorted(only)} of {part} ({target})")
    return bad


def test_every_part_imports_only_the_parts_below_it():
    assert violations() == []


def test_the_checker_finds_an_import_running_back_up(tmp_path, monkeypatch):
    """The test above can fail: a physics module that imports the runtime is caught."""
    fake = ROOT / PACKAGE / "physics" / "_layout_probe.py"
    fake.write_text("from ..runtime import Module\nfrom ..roles.lmain import LMain\n")
    try:
        found = violations()
    finally:
        fake.unlink()
    assert any("physics may not import runtime" in v for v in found)
    assert any("physics may not import roles" in v for v in found)


def test_roles_see_only_the_vocabulary_of_physics():
    fake = ROOT / PACKAGE / "roles" / "_layout_probe.py"
    fake.write_text("from ..physics.world import World\nfrom ..physics.rules import SLIDE\n")
    try:
        found = violations()
    finally:
        fake.unlink()
    assert [v for v in found if "_layout_probe" in v] == [
        "robomotion_actors/roles/_layout_probe.py:1: roles may import only "
        "['physics.lattice', 'physics.rules'] of physics (robomotion_actors.physics.world)"
    ]


@pytest.mark.parametrize(
    "old",
    ["lattice", "rules", "world", "authority", "replay", "monitors", "sim", "scenario",
     "builders", "sweep", "bench", "trace", "render", "files"],
)
def test_no_module_is_left_at_its_old_place(old):
    assert not (ROOT / PACKAGE / f"{old}.py").exists()
    assert not (ROOT / PACKAGE / old).exists()


@pytest.mark.parametrize(
    "package", sorted(p.parent for p in (ROOT / PACKAGE).rglob("__init__.py")), ids=str
)
def test_every_part_says_what_it_is_and_what_it_may_import(package):
    doc = ast.get_docstring(ast.parse((package / "__init__.py").read_text()))
    assert doc, f"{package} has no docstring"
    if package.name != "monitors":  # a sub-package of checks, under its rule
        assert "import" in doc, f"{package}: the docstring should say what it may import"
