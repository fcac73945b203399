# Cython declarations for actor.py (read only when the runtime is compiled).

from protocols.qr cimport Endpoint


# The base of every role: the runtime calls these as C calls (a Python subclass's
# override is still what is called).  Subclasses declared in a .pxd redeclare what
# they override, with the same signature.
cdef class Role:
    cpdef on_start(self, ctx)
    cpdef on_tell(self, ctx, int face, int kind, body)
    cpdef on_question(self, ctx, int face, int kind, body)
    cpdef on_reply(self, ctx, int face, int kind, body)
    cpdef on_moved(self, ctx, int how)
    cpdef on_tick(self, ctx)

cdef class Module:
    cdef public long long id
    cdef public object role
    cdef public int mail_face
    cdef public tuple mail_env
    cdef public list mail
    cdef public Endpoint ep
    cdef public bint keep
    cdef public long long moved, moves, req, rank, ticks, until
