# Cython declarations for rules.py (read only when physics is compiled).

cimport cython


@cython.locals(step=cython.longlong, de=cython.longlong, e=int)
cpdef bint has_surface(occ, long long c, int d) except -1
@cython.locals(step=cython.longlong, target=cython.longlong, z=cython.longlong)
cpdef legality(occ, long long c, int d, kind, b=*)
cpdef int _dz(int face)
