"""The actor runtime: modules, their narrow context, and the execution models
(serial, synchronous, asynchronous in virtual or wall-clock time).

May import: ``protocols``, ``transport``, ``random_streams``, ``heap`` and ``physics``
(the runtime asks the authority to move). Never roles, checks, runs, output or services.
"""

from .actor import ABORTED, DENIED, HOW, MOVED, PULLED, PUSHED, Module, Role
from .asynchronous import AsynchronousRuntime, WallClockRuntime
from .base import Runtime
from .context import Context
from .serial import SerialRuntime
from .synchronous import SynchronousRuntime

MODELS = {
    "serial": SerialRuntime,
    "synchronous": SynchronousRuntime,
    "asynchronous": AsynchronousRuntime,
    "wallclock": WallClockRuntime,
}

__all__ = [
    "ABORTED",
    "DENIED",
    "HOW",
    "MODELS",
    "MOVED",
    "PULLED",
    "PUSHED",
    "AsynchronousRuntime",
    "Context",
    "Module",
    "Role",
    "Runtime",
    "SerialRuntime",
    "SynchronousRuntime",
    "WallClockRuntime",
]
