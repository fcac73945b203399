"""Transports and the fault policy: how envelopes travel between modules (in one
process, or over the network) and the seeded faults in front of them.

May import: ``protocols``, ``random_streams``. Never physics, runtime, roles, checks,
runs or output.
"""

from .base import Transport
from .faults import FaultPolicy, Faults
from .inprocess import InProcessTransport

__all__ = ["FaultPolicy", "Faults", "InProcessTransport", "Transport"]
