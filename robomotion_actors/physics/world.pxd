# Cython declarations for world.py (read only when physics is compiled).

cimport cython

cdef long long _MASK, _YSHIFT, _ZSHIFT, GRID_CELLS_PER_MODULE, GRID_FLOOR
cdef bint COMPILED


cdef class World:
    cdef public dict occ
    cdef public list pos
    cdef public int[::1] grid
    cdef public bint _dense
    cdef public long long sum_x, version
    cdef public Py_ssize_t n
    cdef public long long _gx, _gy, _nx, _ny, _nz

    @cython.locals(src=cython.longlong, i=Py_ssize_t)
    cpdef relocate(self, Py_ssize_t mid, long long dest)
    @cython.locals(i=Py_ssize_t)
    cpdef Py_ssize_t at(self, long long c) except -2
    @cython.locals(x=cython.longlong, y=cython.longlong, z=cython.longlong)
    cdef inline Py_ssize_t _index(self, long long c) noexcept
    @cython.locals(mid=Py_ssize_t, grid="int[::1]", pos=list)
    cpdef _fit(self, long long extra)
