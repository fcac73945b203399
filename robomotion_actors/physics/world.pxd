# Cython declarations for world.py (read only when physics is compiled).

cimport cython


cdef class World:
    cdef public dict occ
    cdef public list pos
    cdef public long long sum_x
    cdef public Py_ssize_t n

    @cython.locals(src=cython.longlong)
    cpdef relocate(self, Py_ssize_t mid, long long dest)
