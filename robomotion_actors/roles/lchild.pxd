# cython: auto_pickle=False
# Cython declarations for lchild.py (read only when the roles are compiled): the roles'
# state as typed attributes, their hooks and helpers as C calls (a Python subclass's
# override, roles/turn.py's, is still what is called).  Every slot of ``LChild.__slots__``
# must be declared here (and nothing else); tests/test_compiled.py checks it.

cimport cython

from ..runtime.actor cimport Role
from . cimport orders_c as o


cdef class LChild(Role):
    cdef public long long status, fwd, side, up, p_clear, dis_yes, asm_yes, relaying, rev
    cdef public bint dirty

    cpdef to_main(self)
    cpdef to_path(self)
    cpdef outward(self)
    cpdef on_start(self, ctx)
    @cython.locals(status=cython.longlong, mask=cython.longlong)
    cpdef watched(self)
    cpdef on_question(self, ctx, int face, int kind, body)
    cpdef _relay(self, ctx, int face, int kind, rev, shift)
    cpdef on_tell(self, ctx, int face, int kind, body)
    cpdef on_moved(self, ctx, int how)
    cpdef on_reply(self, ctx, int face, int kind, body)
    cpdef is_back(self)
    cpdef ready_to_dis(self, ctx, final=*)
    @cython.locals(dirty=bint, status=cython.longlong, fwd=cython.longlong, behind=cython.longlong)
    cpdef on_tick(self, ctx)
    cpdef behind_order(self)
    cpdef ahead_order(self)
    cpdef path_orders(self, ctx, dirty)
    cpdef acknowledge(self, ctx)


cdef class LChild1(LChild):
    cpdef to_main(self)
    cpdef to_path(self)
    cpdef outward(self)
    cpdef behind_order(self)
    cpdef ahead_order(self)
    @cython.locals(mask=cython.longlong)
    cpdef watched(self)
    @cython.locals(status=cython.longlong, code=cython.longlong)
    cpdef path_orders(self, ctx, dirty)
    cpdef acknowledge(self, ctx)
    cpdef ready_to_dis(self, ctx, final=*)


cdef class LChild2(LChild):
    cpdef to_main(self)
    cpdef to_path(self)
    cpdef outward(self)
    cpdef behind_order(self)
    cpdef ahead_order(self)


cpdef direct(ctx, int face, body, dirty)
