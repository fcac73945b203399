# Cython declarations for serial.py (read only when the runtime is compiled).

cimport cython

from .actor cimport Module
from .base cimport Runtime


cdef bint COMPILED


cdef class SerialRuntime(Runtime):
    cdef public list by_rank
    cdef public bytearray _due, _due_next
    cdef public Py_ssize_t _rank
    cdef public dict _timers

    @cython.locals(r=Py_ssize_t)
    cpdef wake(self, Module m)
    cpdef pause(self, Module m, steps)
    cpdef request_move(self, Module m, int face, kind, b)
    @cython.locals(t=cython.longlong, due=bytearray, by_rank=list, r=Py_ssize_t,
                   flags="unsigned char[::1]", n=Py_ssize_t)
    cpdef step(self)
