"""Fault injection as a transport policy (SPEC section 5).

Every decision is keyed by who draws it: the seed, the kind of fault (a stream),
the module, and that module's own counter of messages sent, turns begun or move
durations drawn.  A draw is a counter-based hash of that key (SplitMix64's
finaliser over a 64-bit stream key from ``sha256``), never a value taken from a
shared stream in the order in which the runtime happens to ask.  So the module
that sends its 17th message meets the same fate whichever process, host or
execution model draws it, and a run spread over hosts injects exactly the faults
of the same run in one process.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

_M64 = (1 << 64) - 1
_GAMMA = 0x9E3779B97F4A7C15  # SplitMix64's increment: the j-th draw of one key
_UNIT = 1.0 / (1 << 53)


@dataclass(frozen=True)
class Faults:
    """The fault settings of one run (all off by default)."""

    drop: float = 0.0  # module-to-module drop probability
    controller_drop: float = 0.0  # controller-to-module drop probability
    duplicate: float = 0.0  # probability that a delivered message arrives twice
    delay_max: int = 0  # extra delay per message, uniform in [0, delay_max] steps
    mailbox_capacity: int = 0  # 0: unbounded; else overflow is dropped and counted
    skip_turn: float = 0.0  # probability that a module skips a turn
    pause: float = 0.0  # probability per turn that a module pauses
    pause_max: int = 0  # a pause lasts uniform [1, pause_max] steps
    move_delay_max: int = 1  # a granted move takes uniform [1, move_delay_max] steps

    @property
    def lossy(self) -> bool:
        return self.drop > 0 or self.duplicate > 0 or self.delay_max > 0

    @property
    def any(self) -> bool:
        return (
            self.lossy
            or self.mailbox_capacity > 0
            or self.skip_turn > 0
            or self.pause > 0
            or self.move_delay_max > 1
            or self.controller_drop > 0
        )


def _mix(x: int) -> int:
    """SplitMix64's finaliser: a bijection of 64-bit ints that scatters every bit."""
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _M64
    return x ^ (x >> 31)


def stream_key(seed: int, stream: str) -> int:
    """The 64-bit key of one fault stream of one seed."""
    digest = hashlib.sha256(f"robomotion:{seed}:faults/{stream}".encode()).digest()
    return int.from_bytes(digest[:8], "big")


def uniforms(key: int, module: int, counter: int, k: int) -> list[float]:
    """The first ``k`` uniform draws in [0, 1) of ``(stream key, module, counter)``."""
    state = _mix(key ^ (((module << 32) + counter) & _M64))
    return [(_mix((state + j * _GAMMA) & _M64) >> 11) * _UNIT for j in range(1, k + 1)]


class FaultPolicy:
    """Draws the fate of each message, turn and move of each module.

    Each kind of decision has its own stream key and, per module, its own
    counter; asking for one module's fate never changes another module's."""

    __slots__ = ("faults", "_keys", "_counts")

    STREAMS = ("messages", "computation", "movement", "controller")

    def __init__(self, faults: Faults, seed: int) -> None:
        self.faults = faults
        self._keys = tuple(stream_key(seed, s) for s in self.STREAMS)
        self._counts: tuple[dict[int, int], ...] = tuple({} for _ in self.STREAMS)

    def _next(self, which: int, module: int) -> int:
        counts = self._counts[which]
        c = counts.get(module, 0)
        counts[module] = c + 1
        return c

    def counter(self, stream: str, module: int) -> int:
        """How many decisions of ``stream`` were drawn for ``module`` so far."""
        return self._counts[self.STREAMS.index(stream)].get(module, 0)

    def message_delays(self, src: int) -> tuple[int, ...]:
        """Extra delays (in steps) of the copies of the next message that module
        ``src`` sends: ``()`` when it is dropped, two entries when it is duplicated."""
        f = self.faults
        drop, dup, dmax = f.drop, f.duplicate, f.delay_max
        u = uniforms(self._keys[0], src, self._next(0, src), 4)
        if drop and u[0] < drop:
            return ()
        first = int(u[1] * (dmax + 1)) if dmax else 0
        if dup and u[2] < dup:
            return (first, int(u[3] * (dmax + 1)) if dmax else 0)
        return (first,)

    def controller_delivers(self, dest: int) -> bool:
        """Does the next controller-to-module message to ``dest`` get through?"""
        f = self.faults.controller_drop
        if not f:
            return True
        return uniforms(self._keys[3], dest, self._next(3, dest), 1)[0] >= f

    def turn_lost(self, module: int) -> int:
        """0 if ``module`` takes the turn it begins now; else how many steps it
        stays inactive (1 for a skipped turn, more for a pause)."""
        f = self.faults
        if not (f.pause or f.skip_turn):
            return 0
        u = uniforms(self._keys[1], module, self._next(1, module), 3)
        if f.pause and u[0] < f.pause:
            return 1 + int(u[1] * max(1, f.pause_max))
        if f.skip_turn and u[2] < f.skip_turn:
            return 1
        return 0

    def move_duration(self, module: int) -> int:
        """How many steps the next granted move of ``module`` takes."""
        m = self.faults.move_delay_max
        if m <= 1:
            return 1
        return 1 + int(uniforms(self._keys[2], module, self._next(2, module), 1)[0] * m)
