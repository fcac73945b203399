# cython: auto_pickle=False
# Cython declarations for lmain.py (read only when the roles are compiled): the role's
# state as typed attributes, its hooks and helpers as C calls (a Python subclass's
# override, roles/turn.py's, is still what is called).  Every slot of ``LMain.__slots__``
# must be declared here (and nothing else); tests/test_compiled.py checks it.

cimport cython

from ..runtime.actor cimport Role
from . cimport orders_c as o


cdef class LMain(Role):
    cdef public long long fwd, side, up, status, flags, acks, phase, rev, turns
    cdef public bint dirty

    cpdef _init_children(self, ctx, present_only=*)
    cpdef _set_status(self, ctx, status)
    cpdef on_start(self, ctx)
    cpdef on_tell(self, ctx, int face, int kind, body)
    cpdef on_question(self, ctx, int face, int kind, body)
    cpdef on_reply(self, ctx, int face, int kind, body)
    cpdef on_moved(self, ctx, int how)
    cpdef _spreading(self, ctx)
    cpdef _reverse(self, ctx, count, came_from)
    cpdef _ask_below(self, ctx)
    cpdef _tell_behind(self, ctx)
    cpdef _is_back(self)
    @cython.locals(status=cython.longlong)
    cpdef watched(self)
    @cython.locals(status=cython.longlong, dirty=bint, complete=bint, flags=cython.longlong, nb=cython.longlong, behind=cython.longlong, left=cython.longlong)
    cpdef on_tick(self, ctx)
    @cython.locals(behind=cython.longlong, phase=cython.longlong, flags=cython.longlong)
    cpdef _backend(self, ctx, complete, dirty)
