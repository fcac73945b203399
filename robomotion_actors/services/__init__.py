"""Services of a multi-host run over Eclipse Zenoh: the lattice authority as a
service, actor hosts and the router.

May import every part of the package and ``protocols``; never ``cli``.
"""
