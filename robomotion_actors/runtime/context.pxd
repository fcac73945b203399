# Cython declarations for context.py (read only when the runtime is compiled).

cimport cython

from protocols.qr cimport Endpoint

from ..physics.world cimport World

from .actor cimport Module
from .base cimport Runtime


cdef bint COMPILED


cdef class Context:
    cdef public Runtime _rt
    cdef public Module _m
    cdef public list _pos
    cdef public dict _occ
    cdef public World _world

    # ``send`` stays ``def``: it is handed around as a bound method.
    cpdef tell(self, int face, kind, body=*)
    @cython.locals(ep=Endpoint)
    cpdef ask(self, face, kind, body=*)
    @cython.locals(ep=Endpoint)
    cpdef cancel(self, face, kind)
    @cython.locals(ep=Endpoint)
    cpdef bint asking(self, face, kind) except -1
    @cython.locals(c=cython.longlong, step=cython.longlong)
    cpdef bint touching(self, int face) except -1
    cpdef bint on_ground(self, int face) except -1
