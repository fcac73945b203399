# Cython declarations for authority.py (read only when physics is compiled).

cimport cython

from .world cimport World


cdef bint COMPILED
cdef object _new_tuple


cdef class Authority:
    # Like a plain class: other attributes can be set on it, and weakly referenced.
    cdef dict __dict__
    cdef object __weakref__
    cdef public World world
    cdef public dict occ, _busy, _reserved, _due
    cdef public bint convex
    cdef public long long step, granted, aborted, actuations
    cdef public long long _ver, _ok_mid, _ok_face, _ok_ver, _ok_world
    cdef public object _ok_kind, _ok_b
    cdef public list _last, moves
    cdef public set changed
    cdef public object denied, kinds, on_move, on_abort, _space

    cpdef begin_step(self, long long t)
    cpdef end_step(self, long long t)
    cpdef set take_changed(self)
    cpdef check(self, Py_ssize_t mid, int face, kind=*, b=*)
    @cython.locals(c=cython.longlong, step=cython.longlong, partner=Py_ssize_t, busy=dict,
                   reserved=dict)
    cpdef _judge(self, Py_ssize_t mid, int face, kind, b)
    @cython.locals(c=cython.longlong, step=cython.longlong, partner=Py_ssize_t)
    cpdef request(self, Py_ssize_t mid, int face, kind=*, b=*, long long duration=*,
                  bint deferred=*)
    @cython.locals(c=cython.longlong, step=cython.longlong, partner=Py_ssize_t)
    cpdef _complete(self, p)
    @cython.locals(world=World, c=cython.longlong, step=cython.longlong, dst=cython.longlong,
                   t=cython.longlong, changed=set, partner=Py_ssize_t, occ=dict)
    cpdef _apply(self, Py_ssize_t mid, int face, kind, b)
