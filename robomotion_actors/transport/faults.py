"""Fault injection as a transport policy (SPEC section 5).

Every decision is drawn from seeded streams derived from the scenario seed, in
the deterministic order in which the runtime asks, so a faulty run replays
exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..random_streams import stream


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


class FaultPolicy:
    """Draws the fate of each message, turn and move from seeded streams."""

    __slots__ = ("faults", "_msg", "_cpu", "_move", "_ctl")

    def __init__(self, faults: Faults, seed: int) -> None:
        self.faults = faults
        self._msg = stream(seed, "faults/messages")
        self._cpu = stream(seed, "faults/computation")
        self._move = stream(seed, "faults/movement")
        self._ctl = stream(seed, "faults/controller")

    def message_delays(self) -> tuple[int, ...]:
        """Extra delays (in steps) of the copies of one message that arrive: ``()``
        when it is dropped, two entries when it is duplicated."""
        f = self.faults
        r = self._msg.random
        if f.drop and r() < f.drop:
            return ()
        dmax = f.delay_max
        first = int(r() * (dmax + 1)) if dmax else 0
        if f.duplicate and r() < f.duplicate:
            return (first, int(r() * (dmax + 1)) if dmax else 0)
        return (first,)

    def controller_delivers(self) -> bool:
        """Does one controller-to-module message get through?"""
        f = self.faults.controller_drop
        return not f or self._ctl.random() >= f

    def turn_lost(self) -> int:
        """0 if the module takes its turn; else how many steps it stays inactive
        (1 for a skipped turn, more for a pause)."""
        f = self.faults
        r = self._cpu.random
        if f.pause and r() < f.pause:
            return 1 + int(r() * max(1, f.pause_max))
        if f.skip_turn and r() < f.skip_turn:
            return 1
        return 0

    def move_duration(self) -> int:
        """How many steps one granted move takes."""
        m = self.faults.move_delay_max
        return 1 + int(self._move.random() * m) if m > 1 else 1
