"""Transports and the fault policy."""

from .base import Transport
from .faults import FaultPolicy, Faults
from .inprocess import InProcessTransport

__all__ = ["FaultPolicy", "Faults", "InProcessTransport", "Transport"]
