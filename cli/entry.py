"""The ``robomotion`` console script.

Starting up takes a moment (typer, rich, pydantic, the simulator): a Ctrl-C or a
SIGTERM in that moment ends the command with one line and exit ``128 + signal``,
never a traceback.  ``robomotion run`` and ``robomotion soak`` keep them held until
they take them over themselves, from then on stopping at the next step boundary
(``cli/interrupt.py``).
"""

from __future__ import annotations

import signal
import sys

from . import interrupt


def main() -> None:
    """Import the commands with the signals held, then run the command line."""
    interrupt.hold()
    from .app import app  # the slow part

    command = next((a for a in sys.argv[1:] if not a.startswith("-")), None)
    signum = interrupt.held() if command in ("run", "soak") else interrupt.release()
    if signum:
        interrupt.release()
        name = signal.Signals(signum).name
        sys.stderr.write(f"robomotion: interrupted ({name}) while starting; nothing was done\n")
        sys.exit(128 + signum)
    app()
