"""The actor runtime: modules, their context, and the three execution models."""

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
