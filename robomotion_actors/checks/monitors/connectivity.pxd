# Cython declarations for connectivity.py (read only when the monitors are compiled).

cimport cython

cdef long long _MASK, _YSHIFT, _ZSHIFT, _PAD, _STAMPS


cdef class ConnectivityMonitor:
    cdef public object occ
    cdef public Py_ssize_t n
    cdef public bint connected
    cdef public list violations
    cdef public long long checks, full_checks
    cdef object _grid, _zone, _tag, _own, _val, _seen
    cdef long long _gx, _gy, _nx, _ny, _nz, _stamp

    @cython.locals(grid="unsigned char[::1]", mark="int[::1]", refit=bint, here=bint,
                   occupied=Py_ssize_t, i=Py_ssize_t, stamp=int)
    cpdef list check(self, step, changed)
    @cython.locals(grid="unsigned char[::1]", mark="int[::1]", tag="int[::1]",
                   strides="long long[::1]", cells=list, targets=list, k=Py_ssize_t,
                   f=int, u=cython.longlong, v=cython.longlong, anchor=cython.longlong)
    cdef bint _cluster_holds(self, Py_ssize_t start, int zone, int cluster) except -1
    @cython.locals(grid="unsigned char[::1]", own="int[::1]", val="int[::1]",
                   strides="long long[::1]", parent="int[::1]", groups=Py_ssize_t,
                   i=int, j=int, a=int, f=int, t=cython.longlong, u=cython.longlong, stamp=int)
    cdef bint _joined_nearby(self, list targets) except -1
    @cython.locals(nx=cython.longlong, ny=cython.longlong, nz=cython.longlong,
                   nxy=cython.longlong, k=Py_ssize_t, u=cython.longlong,
                   x=cython.longlong, y=cython.longlong, z=cython.longlong,
                   x0=cython.longlong, x1=cython.longlong, y0=cython.longlong,
                   y1=cython.longlong, z0=cython.longlong, z1=cython.longlong, margin=int)
    cdef bint _window_reaches(self, list cells, long long anchor, list targets) except -1
    @cython.locals(grid="unsigned char[::1]", tag="int[::1]", seen="int[::1]",
                   strides="long long[::1]", nx=cython.longlong, ny=cython.longlong,
                   nxy=cython.longlong, target=int, stamp=int, missing=Py_ssize_t,
                   queue=list, k=Py_ssize_t, f=int, u=cython.longlong, v=cython.longlong,
                   x=cython.longlong, y=cython.longlong, z=cython.longlong)
    cdef bint _search(self, long long start, Py_ssize_t wanted, long long x0, long long x1,
                      long long y0, long long y1, long long z0, long long z1) except -1
    @cython.locals(x=cython.longlong, y=cython.longlong, z=cython.longlong)
    cdef inline Py_ssize_t _index(self, long long c) noexcept
    @cython.locals(grid="unsigned char[::1]", x=cython.longlong, y=cython.longlong,
                   z=cython.longlong, x0=cython.longlong, x1=cython.longlong,
                   y0=cython.longlong, y1=cython.longlong, z1=cython.longlong,
                   mx=cython.longlong, my=cython.longlong, cells_in_box=Py_ssize_t)
    cpdef _fit(self, extra)
    cdef object _strides(self)
    cdef _reserve(self, long long k)


@cython.locals(part=set, stack=list, u=cython.longlong, v=cython.longlong, d=cython.longlong)
cpdef set _flood(long long start, set left)
