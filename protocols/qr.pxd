# Cython declarations for qr.py (read only when it is compiled).

cdef class Endpoint:
    cdef public object _corr
    cdef public dict _out, _answered
    cdef public long long remembered

    cpdef cancel_all(self)
    cpdef list due(self, tick, retry_every=*)
    cpdef match_reply(self, face, tuple env)
    cpdef cached_reply(self, face, tuple env)
    cpdef bint stale(self, face, tuple env) except -1
    cpdef answer(self, face, tuple env, body)
    cpdef forget(self, face=*)


cpdef dispatch(Endpoint ep, role, ctx, face, tuple env, send)
