# Cython declarations for qr.py (read only when it is compiled).

cimport cython


cdef class Endpoint:
    cdef public object _corr
    cdef public dict _out, _answered
    cdef public long long remembered

    @cython.locals(out=dict)
    cpdef ask(self, face, kind, body=*)
    @cython.locals(out=dict)
    cpdef bint keep_asking(self, face, kind, body=*) except -1
    @cython.locals(out=dict)
    cpdef bint cancel(self, face, kind) except -1
    cpdef cancel_all(self)
    @cython.locals(out=dict)
    cpdef bint asking(self, face, kind) except -1
    cpdef list due(self, tick, retry_every=*)
    @cython.locals(out=dict, entry=list, question=tuple)
    cpdef match_reply(self, face, tuple env)
    cpdef cached_reply(self, face, tuple env)
    cpdef bint stale(self, face, tuple env) except -1
    cpdef answer(self, face, tuple env, body)
    cpdef forget(self, face=*)


cpdef dispatch(Endpoint ep, role, ctx, face, tuple env, send)
