# Cython declarations for mail.py (read only when it is compiled).

import cython

@cython.locals(n=Py_ssize_t, i=Py_ssize_t, addressed=list, meta=list)
cpdef tuple pack_mail(object letters)

@cython.locals(n=Py_ssize_t, i=Py_ssize_t, items=list, ints=tuple, out=list)
cpdef list unpack_mail(object payload, object n_modules)

# HostTransport stays a Python class (its base, Transport, is one); its methods are compiled.
