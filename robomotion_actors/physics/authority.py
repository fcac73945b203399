"""The lattice authority: the only writer of positions.

Modules ask it to move; it grants or denies each request with a reason, applies
granted moves (at once, or after a movement delay with the target reserved
meanwhile), answers sensing queries, and counts grants and denials by reason.
"""

from __future__ import annotations

from collections import Counter
from typing import NamedTuple

from . import rules
from .lattice import DELTA
from .rules import CONVEX, PULL, PUSH, SLIDE
from .world import World

try:
    import cython

    COMPILED = cython.compiled
except ImportError:  # pure Python without Cython installed
    COMPILED = False

ALREADY_MOVED = "already moved this step"
BUSY = "module is in a move"
PARTNER_BUSY = "partner already moved or is in a move"
RESERVED = "target reserved"
ABORTED = "aborted: no longer legal on completion"


class Move(NamedTuple):
    """One applied move, as the trace records it (packed cells)."""

    mid: int
    src: int
    dst: int
    kind: str
    partner: int  # -1 when no module is carried


_new_tuple = tuple.__new__


class _Pending:
    __slots__ = ("mid", "face", "kind", "b", "due", "cells")

    def __init__(self, mid: int, face: int, kind: str, b: int | None, due: int, cells: tuple):
        self.mid = mid
        self.face = face
        self.kind = kind
        self.b = b
        self.due = due
        self.cells = cells


class Authority:
    """Owns the world; grants, denies and applies moves.

    ``step`` is the current time step; a module takes part in at most one move per
    step.  ``moves`` collects the moves applied in the current step in order;
    ``changed`` the cells whose occupancy changed since the last ``take_changed``.
    """

    def __init__(self, world: World, *, convex_transitions: bool = False) -> None:
        self.world = world
        self.occ = world.occ
        # What the move rules read occupancy from: compiled, the world itself (its
        # grid answers ``in`` by index arithmetic); else the dict.
        self._space = world if COMPILED else world.occ
        self.convex = convex_transitions
        self.step = 0
        self._last = [-1] * world.n  # step of each module's latest move
        self._busy: dict[int, _Pending] = {}  # module id -> its delayed move
        self._reserved: dict[int, int] = {}  # cell -> module id holding it
        self._due: dict[int, list[_Pending]] = {}
        self.moves: list[Move] = []
        self.changed: set[int] = set()
        self.granted = 0
        self.aborted = 0
        self.actuations = 0
        self.denied: Counter[str] = Counter()
        self.kinds: Counter[str] = Counter()
        self.on_move = None  # optional callback(Move) for sensing notifications
        self.on_abort = None  # optional callback(module id) when a delayed move is aborted
        # The latest check that found a move possible, and the state it was judged in
        # (``_ver`` counts this authority's changes, ``World.version`` the world's): a
        # request for that very move in that same state needs no second judgement.
        self._ver = 0
        self._ok_mid = -1
        self._ok_face = -1
        self._ok_kind = None
        self._ok_b = None
        self._ok_ver = -1
        self._ok_world = -1

    # -- time ---------------------------------------------------------------------------
    def begin_step(self, t: int) -> None:
        """Start time step ``t``."""
        self.step = t
        self._ver += 1
        self.moves = []

    def end_step(self, t: int) -> None:
        """End time step ``t``: complete the delayed moves due in it."""
        due = self._due.pop(t, None)
        if due:
            for p in due:
                self._complete(p)

    def take_changed(self) -> set[int]:
        """The cells changed since the last call (for the monitors)."""
        changed, self.changed = self.changed, set()
        return changed

    @property
    def in_flight(self) -> int:
        """How many granted moves are still under way."""
        return sum(len(due) for due in self._due.values())

    # -- sensing ------------------------------------------------------------------------
    def touching(self, mid: int, face: int) -> bool:
        """Does module ``mid`` touch a module on ``face``?"""
        return self.world.pos[mid] + DELTA[face] in self.occ

    def check(self, mid: int, face: int, kind: str = SLIDE, b: int | None = None) -> str | None:
        """Why module ``mid`` could not make this move now, or ``None`` if it could."""
        if (
            mid == self._ok_mid
            and face == self._ok_face
            and kind is self._ok_kind
            and b is self._ok_b
            and self._ok_ver == self._ver
            and self._ok_world == self.world.version
        ):
            return None  # judged possible just now, and nothing changed since
        why = self._judge(mid, face, kind, b)
        if why is None and kind != CONVEX:
            self._ok_mid = mid
            self._ok_face = face
            self._ok_kind = kind
            self._ok_b = b
            self._ok_ver = self._ver
            self._ok_world = self.world.version
        return why

    def _judge(self, mid: int, face: int, kind: str, b: int | None) -> str | None:
        if self._last[mid] == self.step:
            return ALREADY_MOVED
        busy, reserved = self._busy, self._reserved  # (both empty unless moves are slow)
        if busy and mid in busy:
            return BUSY
        if kind == CONVEX and not self.convex:
            return rules.CONVEX_DISABLED
        c = self.world.pos[mid]
        why = rules.legality(self._space, c, face, kind, b)
        if why is not None:
            return why
        step = DELTA[face]
        if kind == CONVEX:
            target = c + step + DELTA[b]  # type: ignore[index]
            return RESERVED if reserved and target in reserved else None
        if kind == PUSH:
            partner = self.world.at(c + step)
            if self._last[partner] == self.step or (busy and partner in busy):
                return PARTNER_BUSY
            return RESERVED if reserved and c + 2 * step in reserved else None
        if reserved and c + step in reserved:
            return RESERVED
        if kind == PULL:
            partner = self.world.at(c - step)
            if self._last[partner] == self.step or (busy and partner in busy):
                return PARTNER_BUSY
        return None

    # -- requests -----------------------------------------------------------------------
    def request(
        self,
        mid: int,
        face: int,
        kind: str = SLIDE,
        b: int | None = None,
        duration: int = 1,
        deferred: bool = False,
    ) -> str | None:
        """Ask to move.  Returns ``None`` if granted, or the reason for denial.

        A granted move is applied at once when ``duration`` is 1 and it is not
        ``deferred``; otherwise it is applied at the end of step
        ``step + duration - 1``, its target reserved and its modules busy until then.
        """
        why = self.check(mid, face, kind, b)
        if why is not None:
            self.denied[why] += 1
            return why
        self.granted += 1
        self._ver += 1
        if duration <= 1 and not deferred:
            self._apply(mid, face, kind, b)
            return None
        c = self.world.pos[mid]
        step = DELTA[face]
        if kind == PUSH:
            cells: tuple = (c + 2 * step,)
            partner = self.occ[c + step]
        elif kind == CONVEX:
            cells = (c + step + DELTA[b],)  # type: ignore[index]
            partner = -1
        else:
            cells = (c + step,)
            partner = self.occ[c - step] if kind == PULL else -1
        p = _Pending(mid, face, kind, b, self.step + max(1, duration) - 1, cells)
        self._busy[mid] = p
        if partner >= 0:
            self._busy[partner] = p
        for cell in cells:
            self._reserved[cell] = mid
        self._due.setdefault(p.due, []).append(p)
        return None

    def _complete(self, p: _Pending) -> None:
        self._ver += 1
        for cell in p.cells:
            del self._reserved[cell]
        c = self.world.pos[p.mid]
        step = DELTA[p.face]
        partner = -1
        if p.kind == PUSH and c + step in self.occ:
            partner = self.occ[c + step]
        elif p.kind == PULL and c - step in self.occ:
            partner = self.occ[c - step]
        self._busy.pop(p.mid, None)
        if partner >= 0 and self._busy.get(partner) is p:
            del self._busy[partner]
        if rules.legality(self._space, c, p.face, p.kind, p.b) is not None:
            self.aborted += 1
            self.denied[ABORTED] += 1
            if self.on_abort is not None:
                self.on_abort(p.mid)
            return
        self._apply(p.mid, p.face, p.kind, p.b)

    def _apply(self, mid: int, face: int, kind: str, b: int | None) -> None:
        world = self.world
        c = world.pos[mid]
        step = DELTA[face]
        t = self.step
        changed = self.changed
        partner = -1
        if kind == SLIDE:
            dst = c + step
            world.relocate(mid, dst)
            changed.add(c)
            changed.add(dst)
            self.actuations += 1
        elif kind == PUSH:
            dst = c + step
            partner = world.at(dst)
            world.relocate(partner, dst + step)
            world.relocate(mid, dst)
            changed.add(c)
            changed.add(dst)
            changed.add(dst + step)
            self._last[partner] = t
            self.actuations += 2
        elif kind == PULL:
            dst = c + step
            partner = world.at(c - step)
            world.relocate(mid, dst)
            world.relocate(partner, c)
            changed.add(c - step)
            changed.add(c)
            changed.add(dst)
            self._last[partner] = t
            self.actuations += 2
        else:  # convex
            dst = c + step + DELTA[b]  # type: ignore[index]
            world.relocate(mid, dst)
            changed.add(c)
            changed.add(dst)
            self.actuations += 1
        self._last[mid] = t
        self._ver += 1
        self.kinds[kind] += 1
        # (The named tuple built by ``tuple.__new__``: what ``Move(...)`` does, without
        # the interpreted ``__new__`` that the named tuple's class carries.)
        move = _new_tuple(Move, (mid, c, dst, kind, partner))
        self.moves.append(move)
        if self.on_move is not None:
            self.on_move(move)
