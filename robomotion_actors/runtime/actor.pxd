# Cython declarations for actor.py (read only when the runtime is compiled).

from protocols.qr cimport Endpoint


cdef class Module:
    cdef public long long id
    cdef public object role
    cdef public list mail
    cdef public Endpoint ep
    cdef public bint keep
    cdef public long long moved, moves, req, rank, ticks, until
