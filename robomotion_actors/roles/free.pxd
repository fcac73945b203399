# cython: auto_pickle=False
# Cython declarations for free.py (read only when the roles are compiled): the role's
# state as typed attributes, its hooks as C calls.  Every slot of ``Free.__slots__``
# must be declared here (and nothing else); tests/test_compiled.py checks it.
# (auto_pickle: roles are pickled by ``Role.__reduce__``, Python subclasses' slots too.)

cimport cython

from ..runtime.actor cimport Role
from . cimport orders_c as o


cdef class Free(Role):
    cdef public long long order, fwd, side, up, face, rev
    cdef public bint moving

    cpdef on_question(self, ctx, int face, int kind, body)
    cpdef on_moved(self, ctx, int how)
    @cython.locals(code=cython.longlong, fwd=cython.longlong, behind=cython.longlong)
    cpdef watched(self)
    @cython.locals(code=cython.longlong, fwd=cython.longlong, behind=cython.longlong, a=cython.longlong, b=cython.longlong, c=cython.longlong)
    cpdef on_tick(self, ctx)
    @cython.locals(fwd=cython.longlong)
    cpdef _clear_ahead(self, ctx)
    cpdef _go(self, ctx, int face, kind=*)
