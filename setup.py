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


def extensions() -> list[Extension]:
    if os.environ.get("ROBOMOTION_PURE"):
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
