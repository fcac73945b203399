"""Role logic: what a module does, seen only through its context.

May import: the actor base and constants of ``runtime.actor``, ``protocols``, and the
vocabulary of physics (``physics.lattice`` faces, ``physics.rules`` move kinds and
reasons). Never the world, the authority, checks, runs or services: a module sees no
global state.
"""

from .free import Free
from .lchild import LChild, LChild1, LChild2
from .lmain import LMain

__all__ = ["Free", "LChild", "LChild1", "LChild2", "LMain"]
