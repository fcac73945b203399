# Cython declarations for serial.py (read only when the runtime is compiled).

cimport cython

from .actor cimport Module
from .base cimport Runtime


cdef class SerialRuntime(Runtime):
    cdef public list by_rank, _cur, _next
    cdef public long long _rank
    cdef public dict _timers

    @cython.locals(t=cython.longlong)
    cpdef wake(self, Module m)
    cpdef pause(self, Module m, steps)
    cpdef request_move(self, Module m, int face, kind, b)
    @cython.locals(t=cython.longlong, cur=list, by_rank=list, r=Py_ssize_t)
    cpdef step(self)
