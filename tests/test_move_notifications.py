"""What a move tells the modules around it, in every model: which of their faces'
contacts changed, a turn only where they watch, and no remembered reply kept for a
neighbour that left.  The runtime keeps these per module in flat arrays (by module
id) beside the module objects; these tests pin the behaviour those arrays carry."""

from __future__ import annotations

from protocols.messages import Kind
from robomotion_actors.physics.lattice import NX, PX, PY
from robomotion_actors.physics.world import World
from robomotion_actors.runtime import MODELS, Role

PING = int(Kind.PING)


class Later(Role):
    """Waits ``delay`` turns, then slides along ``face`` once."""

    name = "later"

    def __init__(self, delay: int, face: int):
        self.delay = delay
        self.face = face
        self.done = False

    def on_tick(self, ctx):
        if self.delay > 0:
            self.delay -= 1
            ctx.stay_awake()
        elif not self.done:
            self.done = True
            ctx.move(self.face)


class WatchesMinusX(Role):
    """Watches only its -x face; records the changed faces at each of its turns."""

    name = "watches-nx"

    def __init__(self):
        self.seen: list[int] = []

    def on_start(self, ctx):
        ctx.watch(1 << NX)

    def on_tick(self, ctx):
        self.seen.append(ctx.changes)


class Answers(Role):
    """Answers every PING."""

    name = "answers"

    def on_question(self, ctx, face, kind, body):
        return (1,)


class AsksThenLeaves(Role):
    """Asks PING on -x; two turns after the reply, slides away along +y."""

    name = "asks-then-leaves"

    def __init__(self):
        self.wait = -1

    def on_start(self, ctx):
        ctx.ask(NX, PING)

    def on_reply(self, ctx, face, kind, body):
        self.wait = 2

    def on_tick(self, ctx):
        if self.wait > 0:
            self.wait -= 1
            ctx.stay_awake()
        elif self.wait == 0:
            self.wait = -1
            ctx.move(PY)


def started(model: str, cells, roles, **options):
    rt = MODELS[model](World(cells), roles, **options)
    rt.start()
    return rt


async def test_an_unwatched_arrival_gives_no_turn_but_shows_at_the_next_one(model):
    """A module arriving on the watcher's +x face (unwatched) gives it no turn; one
    arriving on -x (watched) does, and that turn sees both faces changed."""
    watcher = WatchesMinusX()
    rt = started(
        model,
        [(0, 0, 0), (2, 0, 0), (-2, 0, 0)],
        [watcher, Later(2, NX), Later(6, PX)],
        seed=4,
    )
    for _ in range(14):
        await rt.advance()
    assert [rt.world.position(i) for i in (1, 2)] == [(1, 0, 0), (-1, 0, 0)]
    # Its first turn (the start), then only the one the watched arrival gave it.
    assert watcher.seen == [0, 1 << PX | 1 << NX]


async def test_a_reply_remembered_for_a_neighbour_is_forgotten_when_it_leaves(model):
    """The answerer remembers its reply on +x while the asker is there, and forgets
    it when the asker slides away; the runtime's per-module mark of faces that may
    hold a remembered reply always covers the endpoint's own."""
    rt = started(model, [(0, 0, 0), (1, 0, 0)], [Answers(), AsksThenLeaves()], seed=2)
    held = []
    for _ in range(14):
        await rt.advance()
        ep = rt.modules[0].ep
        remembered = ep.remembered if ep is not None else 0
        assert remembered & ~rt._remembered[0] == 0
        held.append(bool(remembered >> PX & 1))
    assert rt.world.position(1) == (1, 1, 0)
    # Held from the answer on, until the asker left, and never again.
    assert True in held
    first, last = held.index(True), len(held) - 1 - held[::-1].index(True)
    assert all(held[first : last + 1]) and last < len(held) - 1
