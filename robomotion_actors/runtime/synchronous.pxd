# Cython declarations for synchronous.py (read only when the runtime is compiled).

cimport cython

from .actor cimport Module
from .base cimport Runtime


cdef class SynchronousRuntime(Runtime):
    cdef public object _rng
    cdef public set _awake
    cdef public list _requests
    cdef public dict _timers

    cpdef wake(self, Module m)
    cpdef pause(self, Module m, steps)
    cpdef request_move(self, Module m, int face, kind, b)
    @cython.locals(t=cython.longlong, modules=list, m=Module, mid=Py_ssize_t)
    cpdef step(self)
    cpdef _resolve(self)
