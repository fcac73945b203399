# Cython declarations for context.py (read only when the runtime is compiled).

from .actor cimport Module
from .base cimport Runtime


cdef class Context:
    cdef public Runtime _rt
    cdef public Module _m
    cdef public list _pos
    cdef public dict _occ

    # ``send`` stays ``def``: it is handed around as a bound method.
    cpdef tell(self, int face, kind, body=*)
    cpdef bint touching(self, int face) except -1
