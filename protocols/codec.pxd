# Cython declarations for codec.py (read only when it is compiled).

cdef object _check_env(object env, Py_ssize_t i=*)
cdef object _check_addressed(object item, Py_ssize_t i)
