# Cython declarations for asynchronous.py (read only when the runtime is compiled).

cimport cython

from .actor cimport Module
from .base cimport Runtime


cdef class AsynchronousRuntime(Runtime):
    cdef public double lat_lo, lat_hi, now, last_event
    cdef public list _period, _next_ok, _heap
    cdef public bytearray _scheduled
    cdef public object _lat, _now_turns
    cdef public long long _seq

    @cython.locals(mid=Py_ssize_t, when=cython.double, now=cython.double, scheduled=bytearray)
    cpdef wake(self, Module m)
    cpdef wake_later(self, Module m)
    cpdef pause(self, Module m, steps)
    cpdef request_move(self, Module m, int face, kind, b)
    @cython.locals(lat=cython.double)
    cpdef _post(self, src, stamp, dest, face_in, env, long long extra)
    @cython.locals(heap=list, modules=list, scheduled=bytearray, next_ok=list, period=list,
                   mid=Py_ssize_t, realtime=bint)
    cpdef _run(self, limit)
    @cython.locals(mid=Py_ssize_t, m=Module)
    cpdef _handle(self, event)
