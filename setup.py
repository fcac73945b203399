"""Build the compiled runtime core (optional).

The modules listed in ``COMPILED`` are plain Python; when Cython and a C
compiler are available they are also compiled (pure-Python mode, with the
``.pxd`` declarations beside them) and the extension modules take precedence
at import.  Without a compiler, or with ``ROBOMOTION_PURE=1`` in the
environment, the package installs and runs as pure Python, with the same
behaviour.
"""

from __future__ import annotations

import os
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

COMPILED = [
    "robomotion_actors.runtime.actor",
    "robomotion_actors.runtime.context",
    "robomotion_actors.runtime.base",
    "robomotion_actors.runtime.serial",
    "robomotion_actors.runtime.synchronous",
    "robomotion_actors.runtime.asynchronous",
    "robomotion_actors.transport.inprocess",
    "robomotion_actors.transport.mail",
    "protocols.qr",
    "protocols.codec",
    # The world and its rules: the authority judges every move (declarations in .pxd).
    "robomotion_actors.physics.rules",
    "robomotion_actors.physics.world",
    "robomotion_actors.physics.authority",
    # The invariant monitors (plain Python classes, no .pxd; same code, compiled).
    "robomotion_actors.checks.monitors.conservation",
    "robomotion_actors.checks.monitors.connectivity",
    "robomotion_actors.checks.monitors.stability",
    "robomotion_actors.checks.monitors.skew",
    # The Robomotion roles (the paper's algorithm: declarations in .pxd, the code as it reads).
    "robomotion_actors.roles.orders",
    "robomotion_actors.roles.free",
    "robomotion_actors.roles.lchild",
    "robomotion_actors.roles.lmain",
    "robomotion_actors.roles.turn",
]

DIRECTIVES = {
    "language_level": "3",
    "annotation_typing": False,  # types come from the .pxd files only
    "embedsignature": True,
}


class OptionalBuildExt(build_ext):
    """Build the compiled modules, all or none (they import each other's
    types): if one fails, warn, remove the others and fall back to pure Python."""

    def run(self) -> None:
        self._failed = False
        try:
            super().run()
        except Exception as exc:  # e.g. no compiler at all
            self._fall_back(None if self._failed else f"{exc}")
        if self._failed:  # (the in-place copy may have put some back)
            self._fall_back(None)

    def build_extension(self, ext: Extension) -> None:
        if self._failed:
            return
        try:
            super().build_extension(ext)
        except Exception as exc:
            self._fall_back(f"{ext.name}: {exc}")

    def _fall_back(self, why: str | None) -> None:
        self._failed = True
        inplace = self.inplace
        for self.inplace in (0, 1):  # the build directory and the source tree
            for ext in self.extensions:
                path = self.get_ext_fullpath(ext.name)
                if os.path.exists(path):
                    os.remove(path)
        self.inplace = inplace
        if why is not None:
            print(f"warning: compiled runtime not built ({why}); pure Python", file=sys.stderr)


def _undeclared_slots() -> str | None:
    """The first compiled role class whose ``__slots__`` (in its .py) are not exactly the
    attributes its .pxd declares, or None.  Such a build would compile, but the class
    would lack the attribute at run time: build none, pure Python, instead."""
    import ast

    for name in COMPILED:
        path = name.replace(".", "/")
        if not os.path.exists(path + ".pxd") or ".roles." not in name:
            continue
        declared: dict[str, set[str]] = {}
        cls = None
        with open(path + ".pxd") as f:
            for line in f:
                if line.startswith("cdef class "):
                    cls = line.split()[2].split("(")[0].rstrip(":")
                    declared[cls] = set()
                elif cls is not None and line.startswith("    cdef public "):
                    names = line.removeprefix("    cdef public ").split(",")  # "type a, b"
                    declared[cls] |= {names[0].split()[-1], *(n.strip() for n in names[1:])}
        with open(path + ".py") as f:
            tree = ast.parse(f.read())
        for node in tree.body:
            if isinstance(node, ast.ClassDef) and node.name in declared:
                slots: set[str] = set()
                for item in node.body:
                    if isinstance(item, ast.Assign) and any(
                        isinstance(t, ast.Name) and t.id == "__slots__" for t in item.targets
                    ):
                        slots = set(ast.literal_eval(item.value))
                if slots != declared.pop(node.name):
                    return f"{path}.py: {node.name}.__slots__ differ from {path}.pxd"
        if declared:
            return f"{path}.pxd declares {sorted(declared)}, not in {path}.py"
    return None


def extensions() -> list[Extension]:
    if os.environ.get("ROBOMOTION_PURE"):
        return []
    undeclared = _undeclared_slots()
    if undeclared is not None:
        print(f"warning: compiled runtime not built ({undeclared}); pure Python", file=sys.stderr)
        return []
    try:
        from Cython.Build import cythonize
    except ImportError:
        print("warning: Cython not found; using pure Python", file=sys.stderr)
        return []
    # IEEE arithmetic exactly as CPython does it: no fused multiply-add.
    flags = [] if sys.platform == "win32" else ["-ffp-contract=off"]
    exts = [
        Extension(name, [name.replace(".", "/") + ".py"], extra_compile_args=flags)
        for name in COMPILED
    ]
    return cythonize(exts, compiler_directives=DIRECTIVES, build_dir="build/cython", quiet=True)


setup(ext_modules=extensions(), cmdclass={"build_ext": OptionalBuildExt})
