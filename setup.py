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
]

DIRECTIVES = {
    "language_level": "3",
    "annotation_typing": False,  # types come from the .pxd files only
    "embedsignature": True,
}


class OptionalBuildExt(build_ext):
    """Build what compiles; warn and fall back to pure Python for the rest."""

    def run(self) -> None:
        try:
            super().run()
        except Exception as exc:  # no compiler at all
            self._warn(f"compiled runtime not built ({exc}); using pure Python")

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except Exception as exc:
            self._warn(f"{ext.name} not compiled ({exc}); using pure Python")

    @staticmethod
    def _warn(message: str) -> None:
        print(f"warning: {message}", file=sys.stderr)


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
        Extension(name, [name.replace(".", "/") + ".py"], extra_compile_args=flags, optional=True)
        for name in COMPILED
    ]
    return cythonize(exts, compiler_directives=DIRECTIVES, build_dir="build/cython", quiet=True)


setup(ext_modules=extensions(), cmdclass={"build_ext": OptionalBuildExt})
