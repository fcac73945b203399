# Cython declarations for connectivity.py (read only when the monitors are compiled):
# C integers for the union-find and the searches; the same sets, dicts and order.

cimport cython


@cython.locals(index=dict, parent=list, owner=dict, groups=Py_ssize_t, i=Py_ssize_t,
               j=Py_ssize_t, a=Py_ssize_t, t=cython.longlong, u=cython.longlong,
               d=cython.longlong)
cpdef bint _joined_nearby(occ, set targets) except -1
@cython.locals(lo_x=cython.longlong, hi_x=cython.longlong, lo_y=cython.longlong,
               hi_y=cython.longlong, lo_z=cython.longlong, hi_z=cython.longlong,
               missing=set, seen=set, u=cython.longlong, v=cython.longlong,
               d=cython.longlong, x=cython.longlong, y=cython.longlong, z=cython.longlong)
cpdef bint _search(occ, long long start, set targets, tuple box) except -1
@cython.locals(part=set, stack=list, u=cython.longlong, v=cython.longlong, d=cython.longlong)
cpdef set _flood(long long start, set left)
