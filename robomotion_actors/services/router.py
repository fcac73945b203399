"""A Zenoh router, from Python (no zenohd binary needed), for machines that do
not see each other: every process of a run connects to it."""

from __future__ import annotations

import threading

from ..transport.zenoh import open_session, session_config


def serve_router(listen: list[str], *, config_file: str | None = None, stop=None) -> None:
    """Route until ``stop`` (a ``threading.Event``) is set, or until interrupted."""
    stop = stop or threading.Event()
    session = open_session(session_config(mode="router", listen=listen, config_file=config_file))
    try:
        while not stop.wait(0.2):  # short waits: Ctrl-C and SIGTERM are seen promptly
            pass
    finally:
        session.close()
