# Cython declarations for base.py (read only when the runtime is compiled).

cimport cython

from protocols.qr cimport Endpoint

from ..physics.authority cimport Authority
from ..physics.world cimport World

from .actor cimport Module, Role
from .context cimport Context


cdef bint COMPILED


cdef class Runtime:
    # Like a plain class: other attributes can be set on a runtime, and weakly referenced.
    cdef dict __dict__
    cdef object __weakref__
    cdef public object world, seed, faults, policy, transport, _capacity, retry_every
    cdef public Authority authority
    cdef public list modules, _pos, role_changes, controller_inbox
    cdef public bytearray _sensed, _watch, _watch_gone, _remembered
    cdef public dict _occ
    cdef public bint _lossy, _direct, _instant
    cdef public Context ctx
    cdef public World _world
    cdef public long long t
    cdef public long long sent, delivered, dropped, unroutable, overflow, link_broken, stale, turns
    cdef public long long controller_delivered, controller_dropped

    @cython.locals(ctx=Context, m=Module)
    cpdef start(self)
    cpdef wake(self, Module m)
    cpdef request_move(self, Module m, int face, kind, b)
    @cython.locals(ep=Endpoint)
    cpdef endpoint(self, Module m)
    @cython.locals(face_in=int, c=cython.longlong, step=cython.longlong, dest=Py_ssize_t)
    cpdef send(self, Module m, int face, env)
    cpdef _post(self, src, stamp, dest, face_in, env, long long extra)
    cpdef deliver(self, src, stamp, dest, face, env)
    @cython.locals(pos=list, modules=list, sender=Module, m=Module)
    cpdef accept(self, Py_ssize_t src, long long stamp, Py_ssize_t dest, int face, env)
    @cython.locals(mail=list)
    cpdef bint _land(self, Module m, int face, env) except -1
    @cython.locals(ctx=Context, mail=list, how=cython.longlong, ep=Endpoint, i=Py_ssize_t,
                   face=int, env=tuple, role=Role, tick=cython.longlong, every=cython.longlong,
                   key=cython.longlong, entry=list)
    cpdef turn(self, Module m)
    @cython.locals(role=Role, ep=Endpoint)
    cdef int _read(self, Module m, Context ctx, int face, tuple env) except -1
    cpdef wake_later(self, Module m)
    cpdef pause(self, Module m, steps)
    cpdef switch_role(self, Module m, role)
    @cython.locals(m=Module)
    cpdef _notify(self, Py_ssize_t mid, int how)
    @cython.locals(modules=list, occ=dict, arrived=bint, bit=cython.longlong,
                   sensed=bytearray, remembered=bytearray, watch=bytearray,
                   ep=Endpoint, world=World, src=cython.longlong, dst=cython.longlong,
                   c0=cython.longlong, c1=cython.longlong, c2=cython.longlong, k=int, j=int,
                   c=cython.longlong, f=int, delta=cython.longlong, nb=Py_ssize_t, face=int)
    cpdef _on_move(self, move)
