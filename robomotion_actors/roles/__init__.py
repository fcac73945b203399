"""Role logic: what a module does, seen only through its context."""

from .free import Free
from .lchild import LChild, LChild1, LChild2
from .lmain import LMain

__all__ = ["Free", "LChild", "LChild1", "LChild2", "LMain"]
