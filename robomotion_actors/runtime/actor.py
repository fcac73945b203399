"""Actors: a module is a plain object with a role, a mailbox and a protocol endpoint.

No asyncio Task per actor: one scheduler drives every module from a ready queue,
which costs about a microsecond a message and a hundred bytes an idle actor.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from protocols.qr import Endpoint

    from .context import Context

# What happened to a module's position since its last turn (``on_moved``).
MOVED, PUSHED, PULLED, DENIED, ABORTED = 1, 2, 3, 4, 5
HOW = {MOVED: "moved", PUSHED: "pushed", PULLED: "pulled", DENIED: "denied", ABORTED: "aborted"}


class Role:
    """What a module does.  A role reacts to messages and ticks through its
    :class:`Context` only: it never sees positions, the world, the clock or the
    transport.  Subclasses keep constant-size state in ``__slots__``.

    In the compiled build this is an extension type whose ``on_*`` methods the
    runtime calls as C calls (``actor.pxd``); the Robomotion roles are extension
    types too (their attributes declared in ``roles/*.pxd``), and a Python subclass
    of any of them works as with plain classes: its overrides are what is called."""

    __slots__ = ()
    name = "role"

    def on_start(self, ctx: Context) -> None:
        """The module has just taken this role."""

    def on_tell(self, ctx: Context, face: int, kind: int, body: tuple) -> None:
        """A one-way message arrived on ``face``."""

    def on_question(self, ctx: Context, face: int, kind: int, body: tuple) -> tuple | None:
        """A question arrived on ``face``: return the reply body, or ``None`` to
        stay silent for now (the asker keeps asking)."""
        return None

    def on_reply(self, ctx: Context, face: int, kind: int, body: tuple) -> None:
        """The reply to this module's question ``kind`` on ``face`` (exactly once)."""

    def on_moved(self, ctx: Context, how: int) -> None:
        """This module's position changed (``MOVED``, ``PUSHED``, ``PULLED``) or its
        move request failed (``DENIED``, ``ABORTED``)."""

    def on_tick(self, ctx: Context) -> None:
        """The module's turn, after its messages were read."""

    def state(self) -> tuple:
        """The role's whole state as a flat tuple (for tests and the viewer)."""
        return tuple(getattr(self, s) for s in _slot_names(type(self)))

    def __reduce__(self):
        # Pickled (checkpoints) by its slots, by name, and the ``__dict__`` of a subclass
        # that has one: the same for a plain class, a compiled one and a Python subclass of
        # a compiled one (Cython's own pickling would miss the subclass's slots).
        slots = {}
        for s in _slot_names(type(self)):
            try:
                slots[s] = getattr(self, s)
            except AttributeError:  # (a slot never set)
                pass
        return (_restore, (type(self), slots, getattr(self, "__dict__", None)))


def _slot_names(cls: type) -> list[str]:
    """The names in the ``__slots__`` of ``cls`` and its bases, the base's first."""
    return [s for c in reversed(cls.__mro__) for s in c.__dict__.get("__slots__", ())]


def _restore(cls: type, slots: dict, extra: dict | None) -> Role:
    """A pickled role back (see ``Role.__reduce__``)."""
    role = cls.__new__(cls)
    for name, value in slots.items():
        setattr(role, name, value)
    if extra:
        role.__dict__.update(extra)
    return role


class Module:
    """One actor.  Its mailbox, oldest first: the first waiting message in
    ``mail_face`` and ``mail_env`` (``None``: no mail), held in the module itself
    (no list to allocate, and no cold object to read, for a single message), and
    the later ones in ``mail``, ``None`` or a flat list ``[face, envelope, face,
    envelope, ...]`` (no pair tuple to allocate a message).

    What the move notifications write for the modules around a move (which faces
    changed, which faces wake it) is kept by the runtime in flat arrays by module
    id, not here: see :class:`~robomotion_actors.runtime.base.Runtime`."""

    __slots__ = (
        "id", "role", "mail_face", "mail_env", "mail", "ep", "keep", "moved", "moves", "req",
        "rank", "ticks", "until",
    )

    def __init__(self, mid: int, role: Role, rank: int = 0) -> None:
        self.id = mid
        self.role = role
        self.mail_face = 0
        self.mail_env: tuple | None = None
        self.mail: list | None = None
        self.ep: Endpoint | None = None
        self.keep = False  # the role asked for another turn
        self.moved = 0  # latest position event, delivered at the next turn
        self.moves = 0  # how many times it changed place (stamps the messages it sends)
        self.req = -1  # the turn (``ticks``) in which it last asked to move
        self.rank = rank  # place in the scheduling order
        self.ticks = 0  # turns taken (the module's own clock)
        self.until = 0  # inactive (paused) until this step

    def waiting(self) -> int:
        """How many messages wait in its mailbox."""
        if self.mail_env is None:
            return 0
        return 1 + (len(self.mail) // 2 if self.mail else 0)
