"""The narrow window through which role logic acts on the world.

A role may send on one of its faces, ask a neighbour a question (the protocol
layer retransmits and correlates), sense its faces (whether a module touches
one; whether its down face is on the ground), ask whether a move is possible,
and ask to move.  Nothing else: no positions, no ids of others, no
world, no clock.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from protocols.messages import TELL

from ..physics.lattice import DELTA, NZ, ZSTEP

try:
    import cython

    COMPILED = cython.compiled
except ImportError:  # pure Python without Cython installed
    COMPILED = False

if TYPE_CHECKING:
    from .actor import Module, Role
    from .base import Runtime


class Context:
    """Bound by the runtime to the module whose turn it is."""

    __slots__ = ("_rt", "_m", "_pos", "_occ", "_world")

    def __init__(self, runtime: Runtime) -> None:
        self._rt = runtime
        self._m: Module = None  # type: ignore[assignment]
        # The sensors' view: kept here only so that sensing is one lookup.
        self._pos = runtime.world.pos
        self._occ = runtime.world.occ
        self._world = runtime.world

    # -- messages -----------------------------------------------------------------------
    def send(self, face: int, env: tuple) -> None:
        """Send an envelope to whichever module touches ``face`` (lost if none)."""
        self._rt.send(self._m, face, env)

    def tell(self, face: int, kind: int, body: tuple = ()) -> None:
        """Send a one-way message on ``face``."""
        self._rt.send(self._m, face, (TELL, kind, 0, body))

    def ask(self, face: int, kind: int, body: tuple = ()) -> None:
        """Ask the neighbour on ``face``; repeated until ``on_reply`` or ``cancel``.
        Asking again on the same ``(face, kind)`` replaces the earlier question."""
        ep = self._rt.endpoint(self._m)
        ep.ask(face, kind, body)

    def cancel(self, face: int, kind: int) -> None:
        """Stop asking ``kind`` on ``face``."""
        ep = self._m.ep
        if ep is not None:
            ep.cancel(face, kind)

    def asking(self, face: int, kind: int) -> bool:
        """Is question ``kind`` on ``face`` still waiting for its reply?"""
        ep = self._m.ep
        return ep is not None and ep.asking(face, kind)

    def to_controller(self, kind: int, body: tuple = ()) -> None:
        """Send a one-way message to the external controller (SPEC 6)."""
        self._rt.controller_inbox.append((self._m.id, kind, tuple(body)))

    # -- sensing ------------------------------------------------------------------------
    def touching(self, face: int) -> bool:
        """Does a module touch this module's ``face``?"""
        if COMPILED:  # (the world's grid: index arithmetic, no hash probe)
            c = self._pos[self._m.id]
            step = DELTA[face]
            return self._world.at(c + step) >= 0
        return self._pos[self._m.id] + DELTA[face] in self._occ

    def on_ground(self, face: int) -> bool:
        """Is this module's ``face`` on the ground (its down face, at the lowest level)?  A
        physical sense, as :meth:`touching` is: the ground is the surface under ``z = 0``
        (SPEC 1), the only surface a module rests on besides other modules.  It says nothing
        of where the module is beyond that."""
        return face == NZ and self._pos[self._m.id] < ZSTEP

    def contact_changed(self, face: int) -> bool:
        """Did the contact on ``face`` change (a module came, left or was replaced)
        since this module's previous turn?"""
        return bool(self._rt._sensed[self._m.id] >> face & 1)

    @property
    def changes(self) -> int:
        """Bit mask of the faces whose contact changed since the previous turn."""
        return self._rt._sensed[self._m.id]

    def watch(self, faces: int, gone: int | None = None) -> None:
        """Only a module arriving on one of ``faces`` (a bit mask), or leaving one
        of ``gone`` (default: the same faces), gives this module a turn; the other
        changes are still seen in :attr:`changes` at its next turn."""
        # (Only the six face bits mean anything: one byte a module holds them.)
        mid = self._m.id
        self._rt._watch[mid] = faces & 0x3F
        self._rt._watch_gone[mid] = (faces if gone is None else gone) & 0x3F

    def can_move(self, face: int, kind: str = "slide", b: int | None = None) -> bool:
        """Is this move possible now?"""
        return self._rt.authority.check(self._m.id, face, kind, b) is None

    def why_not(self, face: int, kind: str = "slide", b: int | None = None) -> str | None:
        """Why this move is impossible now (``None`` if it is possible)."""
        return self._rt.authority.check(self._m.id, face, kind, b)

    @property
    def requested(self) -> bool:
        """Has this module already asked to move in this turn?"""
        return self._m.req == self._m.ticks

    # -- acting -------------------------------------------------------------------------
    def move(self, face: int, kind: str = "slide", b: int | None = None) -> str | None:
        """Ask the authority to move along ``face``.  ``None`` when granted (or,
        in the synchronous model, accepted for this round), else the reason.
        The outcome also reaches ``on_moved`` at the next turn."""
        m = self._m
        m.req = m.ticks
        return self._rt.request_move(m, face, kind, b)

    def become(self, role: Role) -> None:
        """Switch this module to another role (outstanding questions are dropped)."""
        self._rt.switch_role(self._m, role)

    def stay_awake(self) -> None:
        """Ask for another turn even if nothing arrives."""
        self._m.keep = True

    @property
    def role(self) -> Role:
        """The current role of this module."""
        return self._m.role
