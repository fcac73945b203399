"""The external controller (SPEC 6; paper, sections 3.4, 6.2 and 7.2).

It stands outside the robot.  As the paper assumes, it knows the tunnels: when a
module answers, it can tell which tunnel that module is in (here, from the
module's position: the tunnel of the start layout whose cross-section holds it).
The modules know nothing of this.

A request is broadcast with a counter (REVERSE-DIRECTION carries the number of
the reversal, 1, 2, ...).  The first broadcast of a request reaches only a
fraction ``reach`` of the modules (drawn from the seed), every later one all of
them; each copy is lost with the ``controller_drop`` probability (the runtime's
broadcast applies it).  The broadcast is repeated every ``repeat_every`` steps
until at least one L-main of every tunnel has acknowledged it, and only then is
the next request sent: requests are queued and go out one at a time, in order.

``Controller.request(kind)`` is the whole of its public surface for a caller
(the scenario's ``[[control]]`` entries, ``robomotion control``, and later a
Zenoh service); ``step`` is called by the simulation once a time step.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from protocols.messages import Kind

from ..physics.lattice import unpack
from ..random_streams import stream

REVERSE = "reverse"
TURN_LEFT = "turn-left"
TURN_RIGHT = "turn-right"
REQUESTS = (REVERSE, TURN_LEFT, TURN_RIGHT)
IMPLEMENTED = REQUESTS

_ACK = int(Kind.ACK_REVERSE_DIRECTION)
_REVERSE = int(Kind.REVERSE_DIRECTION)
_TURN = int(Kind.CHANGE_DIRECTION)
_ACK_TURN = int(Kind.ACK_CHANGE_DIRECTION)
_TURNS = {TURN_LEFT: 1, TURN_RIGHT: -1}  # CHANGE-DIRECTION bodies: (count, turn)


class ControlError(ValueError):
    """A request the controller cannot send."""


@dataclass
class Sent:
    """One request and what became of it."""

    request: str
    count: int
    queued: int  # the step at which it was asked for
    first_sent: int | None = None
    acknowledged: int | None = None  # the step at which the last tunnel acknowledged
    broadcasts: int = 0
    tunnels_acknowledged: set = field(default_factory=set)

    def record(self) -> dict:
        return {
            "request": self.request,
            "count": self.count,
            "queued": self.queued,
            "first_sent": self.first_sent,
            "acknowledged": self.acknowledged,
            "broadcasts": self.broadcasts,
        }


def tunnel_of_cell(cell: int) -> tuple[int, int]:
    """The tunnel (of the start layout, along ``x``) whose cross-section holds ``cell``."""
    _, y, z = unpack(cell)
    return (y // 2, z // 2)


TURN_LANES = 128  # a turn: at most this many side by side (lane k's prep counts 2 k in 8 bits)
STEERED_TUNNELS = 6  # around a turn: any number stacked up to this many side by side ...
STEERED_WIDE_LEVELS = 2  # ... or any number side by side up to this many stacked


def turn_built(lanes: int, levels: int) -> bool:
    """Is a turn built for ``lanes`` tunnels side by side and ``levels`` stacked?  Any number
    stacked, and up to a hundred and twenty-eight side by side: lane ``k``'s prep across carries
    the count ``2 k``, which the roles keep in fields of eight bits (roles/turn.py ``_GTENT``,
    ``_GPA_KEY``: up to 254); no other part of the protocol depends on the size (J_SIDE's
    countdown is at most 3, J_GONE's 2, the levels agree top-down one by one).  Swept up to
    the cube of side 16 and lines of twelve (docs/turns.md, "Eight side by side and more")."""
    return 1 <= lanes <= TURN_LANES and levels >= 1


def steered_built(lanes: int, levels: int) -> bool:
    """Are requests around a turn built (any request after it, a turn after a reversal)?  Up
    to six tunnels side by side and any number stacked, the cubes of side 10 and 12 among
    them, or any number side by side that turns (:func:`turn_built`) one or two high: what the
    sweeps ran clean (docs/turns.md, "Requests around the turns of the larger robots",
    "Requests around the turn of six by two: the preps", "Seven or more side by side: the prep
    across handed on", "Swept again: stacked tunnels around a turn, and short robots").
    Nothing that depends on the levels is left: the levels agree one by one, top-down, with no
    count (J_LEVEL, as for a turn alone); a reversal goes along each tunnel, front assembly
    asks only below and left, disassembly above and right (swept up to twelve stacked, 24 by
    hand).  Nor on the lanes: a prep across that finds nobody of the lane inside at its slice
    is handed on along the lane (swept up to twelve side by side one and two high); but eight
    by four stopped once in 72 runs (box 8 x 16 x 8, not traced), so seven or more side by
    side three or more high are refused (seven by three ran clean, seeds 1 to 3)."""
    return lanes <= STEERED_TUNNELS or levels <= STEERED_WIDE_LEVELS


TURN_LANES_LONG = 4  # the soak draws its turning runs of this many tunnels side by side or more
TURN_LENGTH = 8  # ... at least this many slices long (the length the first sweeps of five or more
# side by side ran)


def turn_length(lanes: int, levels: int) -> int:
    """The fewest slices a robot of ``lanes`` tunnels side by side and ``levels`` stacked turns
    in, and takes any request around its turn in (0: any length; a box's sides are even, the
    shortest 4).  A line (one tunnel high): any length (up to sixteen side by side four and
    six slices long swept clean, a turn and every request around it: the second turns of
    4 x 12 x 2 and 6 x 16 x 2, which stopped before the prep across was handed on, ran clean
    after).  Two or more high: at least as long as its tunnels side by side (a right turn of
    box 4 x 24 x 4 stopped, twelve by two four slices long: two lanes of the bottom level never
    answered the prep across; and of 6 x 24 x 4; box 4 x 8 x 4 ran clean, a turn and every
    request around it: docs/turns.md, "Swept again: stacked tunnels around a turn, and short
    robots")."""
    return 0 if levels == 1 else lanes + lanes % 2


def steering_refusal(
    lanes: int, levels: int, kind: str, turns: int, reversals: int, length: int = 0
) -> str | None:
    """Why request ``kind`` cannot go to a robot of ``lanes`` tunnels side by side and ``levels``
    stacked after ``turns`` turns and ``reversals`` reversals (``None``: it can).  What the
    roles are built for: a reversal of any robot; a turn of a robot of any number of tunnels
    stacked and up to a hundred and twenty-eight side by side (:func:`turn_built`); any request
    after a turn, and a turn after a reversal, up to six side by side and any number stacked
    (the cube of side 12 among them), or any number side by side one or two high
    (:func:`steered_built`).  Beyond, a robot turns once, with no other request.  The scenario's
    check and the
    live controller's are both this one.  ``length``: the robot's slices (0: not known); a line
    (one tunnel high) turns at any length, a robot two or more high only in one at least as
    long as its tunnels side by side (:func:`turn_length`: boxes 4 x 24 x 4, 6 x 24 x 4 stopped
    at a turn; box 4 x 8 x 4 ran clean)."""
    if kind == REVERSE and not turns:
        return None
    if kind != REVERSE and not turn_built(lanes, levels):
        return (
            f"turns are built for a robot of up to {_word(TURN_LANES)} tunnels side by side, "
            "only (the roles count lane k's prep, 2 k, in eight bits)"
        )
    if 0 < length < turn_length(lanes, levels):
        what = "a request around a turn" if turns or reversals else "a turn"
        return (
            f"{what} of {_word(lanes)} tunnels side by side, {_word(levels)} high, is built for "
            f"a robot at least {_word(turn_length(lanes, levels))} slices long, only "
            f"(this one: {length})"
        )
    if not (turns or reversals) or steered_built(lanes, levels):
        return None
    return (
        ("a request after a turn" if turns else "a turn after a reversal")
        + f" is built for a robot of up to {_word(STEERED_TUNNELS)} tunnels side by side "
        f"(any number stacked), or any number side by side up to {_word(STEERED_WIDE_LEVELS)} "
        "high, only (the larger ones turn once, with no other request)"
    )


_WORDS = "zero one two three four five six seven eight nine ten".split()


def _word(n: int) -> str:
    return _WORDS[n] if 0 <= n < len(_WORDS) else str(n)


class TunnelOf:
    """``mid -> tunnel``: the tunnel a module is in now, read from the world's
    positions (a class, not a closure, so that a checkpoint can pickle it).
    :meth:`home` is the tunnel it was built in (read once, at the start): after a turn of
    tunnels side by side the cross-sections lie across another axis, but every module stays
    in its own tunnel (its flow goes through its own junction)."""

    __slots__ = ("pos", "start")

    def __init__(self, pos: Sequence[int]) -> None:
        self.pos = pos
        self.start = tuple(tunnel_of_cell(c) for c in pos)

    def __call__(self, mid: int) -> tuple[int, int]:
        return tunnel_of_cell(self.pos[mid])

    def home(self, mid: int) -> tuple[int, int]:
        return self.start[mid]

    def __getstate__(self):
        return self.pos, self.start

    def __setstate__(self, state) -> None:
        if isinstance(state, tuple) and len(state) == 2 and isinstance(state[1], tuple):
            self.pos, self.start = state
        else:  # a checkpoint of an earlier version: the positions only
            self.pos = state
            self.start = tuple(tunnel_of_cell(c) for c in state)


class Controller:
    """Broadcasts requests to a runtime's modules and waits for every tunnel.

    ``unbuilt``: send also the requests :func:`steering_refusal` refuses (the roles are not
    built for them): for the sweeps that try them (runs/steering.py ``--unbuilt``), never a
    scenario's."""

    unbuilt = False  # (a class default: a checkpoint of an earlier version has none)
    length = 0  # the robot's slices (0: not known; the same for an earlier checkpoint)

    def __init__(
        self,
        runtime,
        tunnels: Sequence[tuple[int, int]],
        *,
        tunnel_of: Callable[[int], tuple[int, int]],
        seed: int = 0,
        reach: float = 1.0,
        repeat_every: int = 1,
        unbuilt: bool = False,
        length: int = 0,
    ) -> None:
        if not 0.0 < reach <= 1.0:
            raise ControlError(f"broadcast reach must be above 0 and at most 1, got {reach}")
        if repeat_every < 1:
            raise ControlError(f"repeat_every must be at least 1, got {repeat_every}")
        self.runtime = runtime
        self.tunnels = frozenset(tunnels)
        self.tunnel_of = tunnel_of
        self.reach = reach
        self.repeat_every = repeat_every
        if unbuilt:
            self.unbuilt = True
        if length:
            self.length = length
        self._rng = stream(seed, "controller/reach")
        self._queue: deque[Sent] = deque()
        self.current: Sent | None = None
        self.done: list[Sent] = []
        self.reversals = 0  # counters handed out so far
        self.turns = 0  # the same for CHANGE-DIRECTION (counted apart)
        self.turned = 0  # CHANGE-DIRECTION requests acknowledged
        self._last = 0  # the step of the latest broadcast
        self.t = 0

    # -- the public surface ---------------------------------------------------------------
    def check(self, kind: str) -> None:
        """Refuse, with :class:`ControlError`, a request this controller cannot send."""
        if kind not in REQUESTS:
            raise ControlError(f"unknown request {kind!r}; choose from {', '.join(REQUESTS)}")
        lanes = len({t[0] for t in self.tunnels})
        levels = len({t[1] for t in self.tunnels})
        why = steering_refusal(lanes, levels, kind, self.turns, self.reversals, self.length)
        if why is not None and not self.unbuilt:
            raise ControlError(f"{kind}: {why} (this one has {len(self.tunnels)} tunnels)")

    def request(self, kind: str, t: int | None = None) -> Sent:
        """Queue a request: ``"reverse"``, ``"turn-left"`` or ``"turn-right"`` (REVERSE-DIRECTION
        and CHANGE-DIRECTION are numbered apart, 1, 2, ... each).  ``t``: the step it is
        asked at (default: the last step the controller saw); it goes out at the next
        :meth:`step`."""
        self.check(kind)
        if kind == REVERSE:
            self.reversals += 1
            count = self.reversals
        else:
            self.turns += 1
            count = self.turns
        sent = Sent(kind, count, self.t if t is None else t)
        self._queue.append(sent)
        return sent

    @property
    def idle(self) -> bool:
        """No request waiting or being repeated."""
        return self.current is None and not self._queue

    def records(self) -> list[dict]:
        """Every request so far, in order, with when it was sent and acknowledged."""
        out = [s.record() for s in self.done]
        if self.current is not None:
            out.append(self.current.record())
        out += [s.record() for s in self._queue]
        return out

    # -- once a step ----------------------------------------------------------------------
    def step(self, t: int) -> None:
        """Read the modules' answers, then send or repeat what is due."""
        self.t = t
        rt = self.runtime
        inbox = rt.controller_inbox
        cur = self.current
        if inbox:
            rt.controller_inbox = []
            if cur is not None:
                want = _ACK if cur.request == REVERSE else _ACK_TURN
                for mid, kind, body in inbox:
                    if kind == want and body and body[0] == cur.count:
                        cur.tunnels_acknowledged.add(self._tunnel(mid))
        if cur is not None and cur.tunnels_acknowledged >= self.tunnels:
            cur.acknowledged = t
            if cur.request != REVERSE:
                self.turned += 1
            self.done.append(cur)
            self.current = cur = None
        if cur is None:
            if not self._queue:
                return
            self.current = cur = self._queue.popleft()
            cur.first_sent = t
            n = len(rt.modules)
            if self.reach >= 1.0:
                targets: Sequence[int] = range(n)
            else:
                rnd = self._rng.random
                targets = [mid for mid in range(n) if rnd() < self.reach]
            self._send(cur, targets)
        elif t - self._last >= self.repeat_every:
            self._send(cur, range(len(rt.modules)))

    def _tunnel(self, mid: int) -> tuple[int, int]:
        """The tunnel of a module that answered.  A robot one tunnel wide is a column of
        tunnels: its level tells which, also after a turn (the cross-section then lies across
        another axis than the start layout's)."""
        lanes = {t[0] for t in self.tunnels}
        if len(lanes) > 1 and self.turned and hasattr(self.tunnel_of, "home"):
            # Tunnels side by side after a turn: the tunnel the module was built in (it
            # never leaves it), not the start layout's cross-section it stands in now.
            return self.tunnel_of.home(mid)
        tunnel = self.tunnel_of(mid)
        if len(lanes) == 1:
            return (next(iter(lanes)), tunnel[1])
        return tunnel

    def _send(self, cur: Sent, targets: Sequence[int]) -> None:
        if cur.request == REVERSE:
            # (After a turn, with the count of turns: L-mains of a junction not yet gone hold it.)
            body = (cur.count, self.turns) if self.turns else (cur.count,)
            self.runtime.broadcast(targets, _REVERSE, body)
        else:
            self.runtime.broadcast(targets, _TURN, (cur.count, _TURNS[cur.request]))
        cur.broadcasts += 1
        self._last = self.t
