"""Roles for the benchmarks: plain modules, no Robomotion logic.

- :class:`Relay` forwards every token it receives on one fixed face (its only
  configuration), one hop less to go each time, until the token runs out.  Laid
  out on a ring, tokens circulate for ever; this measures the runtime's message
  path alone.
- :class:`Flood` is VisibleSim's ``distanceSC`` example: the source holds
  distance 0 and tells it to its neighbours; a module hearing ``d`` with
  ``d + 1`` below its own distance keeps ``d + 1`` and tells it to every
  neighbour but the sender.  At rest, the distances are the hop distances from
  the source.
"""

from __future__ import annotations

from protocols.messages import Kind

from ..runtime.actor import Role

PING = int(Kind.PING)
FLOOD = int(Kind.FLOOD)
UNKNOWN = 1 << 30  # a distance larger than any hop count (and inside the wire's int range)


class Relay(Role):
    """Forward each PING ``(hops,)`` on face ``out`` with one hop less, until 0.
    A relay built with ``hops > 0`` starts one token of that many hops."""

    __slots__ = ("out", "hops")
    name = "relay"

    def __init__(self, out: int, hops: int = 0) -> None:
        self.out = out
        self.hops = hops

    def on_start(self, ctx) -> None:
        if self.hops:
            ctx.tell(self.out, PING, (self.hops - 1,))
            self.hops = 0

    def on_tell(self, ctx, face, kind, body) -> None:
        left = body[0]
        if left:
            ctx.tell(self.out, PING, (left - 1,))


class Flood(Role):
    """A module of the distance flood; ``dist`` is its best known hop distance."""

    __slots__ = ("dist", "source", "updates")
    name = "flood"

    def __init__(self, source: bool = False) -> None:
        self.source = source
        self.dist = UNKNOWN
        self.updates = 0  # how many times ``dist`` improved (1 in a flood with no correction)

    def on_start(self, ctx) -> None:
        if self.source:
            self.dist = 0
            for f in range(6):
                if ctx.touching(f):
                    ctx.tell(f, FLOOD, (0,))

    def on_tell(self, ctx, face, kind, body) -> None:
        d = body[0] + 1
        if d < self.dist:
            self.dist = d
            self.updates += 1
            msg = (d,)
            for f in range(6):
                if f != face and ctx.touching(f):
                    ctx.tell(f, FLOOD, msg)
