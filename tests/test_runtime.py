"""The actor runtime under each execution model (SPEC 4), with tiny roles written here.

Every test builds its own world of two to a dozen modules, gives them roles of a few lines each
(a talker, a listener, a walker, a watcher) and drives the runtime step by step.
"""

from __future__ import annotations

import pytest

from protocols.messages import Kind
from robomotion_actors.physics.lattice import FACES, NX, PX, PY
from robomotion_actors.physics.rules import OCCUPIED, PULL, PUSH
from robomotion_actors.physics.world import World
from robomotion_actors.runtime import (
    DENIED,
    HOW,
    MODELS,
    MOVED,
    PULLED,
    PUSHED,
    AsynchronousRuntime,
    Context,
    Role,
    SerialRuntime,
    SynchronousRuntime,
    WallClockRuntime,
)

PING = int(Kind.PING)
Cell = tuple[int, int, int]


# -- tiny roles ---------------------------------------------------------------------------------


class Idle(Role):
    """Does nothing, ever."""

    name = "idle"


class Restless(Role):
    """Asks for a turn every turn."""

    name = "restless"

    def on_tick(self, ctx):
        ctx.stay_awake()


class Talker(Role):
    """Tells ``body`` on ``face`` at its first turn (``clock`` records when, for the test)."""

    name = "talker"

    def __init__(self, face: int, body: tuple = (1,), clock=None, times: int = 1):
        self.face, self.body, self.clock, self.times = face, body, clock, times
        self.sent_at: list[float] = []

    def on_tick(self, ctx):
        if not self.sent_at:
            for i in range(self.times):
                ctx.tell(self.face, PING, (*self.body, i))
            self.sent_at.append(self.clock() if self.clock else 0.0)


class Listener(Role):
    """Records every TELL it reads (``clock`` records when, for the test)."""

    name = "listener"

    def __init__(self, clock=None):
        self.clock = clock
        self.heard: list[tuple] = []
        self.heard_at: list[float] = []

    def on_tell(self, ctx, face, kind, body):
        self.heard.append((face, kind, body))
        self.heard_at.append(self.clock() if self.clock else 0.0)


class Asker(Role):
    """Asks PING on ``face`` once and records the replies."""

    name = "asker"

    def __init__(self, face: int):
        self.face = face
        self.replies: list[tuple] = []
        self.asked = False

    def on_tick(self, ctx):
        if not self.asked:
            ctx.ask(self.face, PING, (41,))
            self.asked = True

    def on_reply(self, ctx, face, kind, body):
        self.replies.append((face, kind, body))


class Answerer(Role):
    """Answers PING with the body plus one, and counts the questions its role code saw."""

    name = "answerer"

    def __init__(self):
        self.questions = 0

    def on_question(self, ctx, face, kind, body):
        self.questions += 1
        return (body[0] + 1,)


class Walker(Role):
    """Makes the given moves one after the other, one per turn, and records what happened."""

    name = "walker"

    def __init__(self, *plan: tuple[int, str]):
        self.plan = list(plan)
        self.news: list[str] = []
        self.answers: list[str | None] = []

    def on_moved(self, ctx, how):
        self.news.append(HOW[how])

    def on_tick(self, ctx):
        if self.plan and not ctx.requested:
            face, kind = self.plan.pop(0)
            why = ctx.move(face, kind)
            self.answers.append(why)
            if why is not None:
                ctx.stay_awake()  # a denial is heard at the next turn: make sure there is one


class Watcher(Role):
    """Records, at each turn, which faces' contacts changed and which faces touch."""

    name = "watcher"

    def __init__(self):
        self.seen: list[tuple[frozenset, frozenset]] = []

    def on_tick(self, ctx):
        changed = frozenset(f for f in FACES if ctx.contact_changed(f))
        touching = frozenset(f for f in FACES if ctx.touching(f))
        self.seen.append((changed, touching))


# -- helpers ------------------------------------------------------------------------------------


def started(model: str, cells: list[Cell], roles: list[Role], **options):
    """A runtime of ``model`` over ``cells``, started (each module has had ``on_start``)."""
    rt = MODELS[model](World(cells), roles, **options)
    rt.start()
    return rt


async def run(rt, steps: int) -> None:
    for _ in range(steps):
        await rt.advance()


def serial_seed(want_first: int, want_second: int) -> int:
    """A seed whose serial permutation puts module ``want_first`` before ``want_second``."""
    for seed in range(100):
        rt = SerialRuntime(World([(0, 0, 0), (1, 0, 0)]), [Idle(), Idle()], seed=seed)
        if rt.modules[want_first].rank < rt.modules[want_second].rank:
            return seed
    raise AssertionError("no such seed")  # pragma: no cover


# -- serial -------------------------------------------------------------------------------------


def test_the_serial_permutation_is_fixed_from_the_seed():
    """The same seed gives the same order of turns; some other seed gives another one."""
    cells = [(x, 0, 0) for x in range(8)]

    def order(seed):
        rt = SerialRuntime(World(cells), [Idle() for _ in cells], seed=seed)
        return [m.id for m in rt.by_rank]

    assert order(3) == order(3)
    assert sorted(order(3)) == list(range(8))
    assert any(order(s) != order(3) for s in range(4, 10))


@pytest.mark.parametrize("talker", [0, 1])
def test_serial_delivers_to_a_recipient_later_in_the_order_within_the_same_step(talker):
    """A message lands in the mailbox when it is sent; a later module reads it in that step."""
    listener = 1 - talker
    seed = serial_seed(talker, listener)
    roles: list[Role] = [Idle(), Idle()]
    roles[talker] = Talker(PX if talker == 0 else NX)
    roles[listener] = ear = Listener()
    rt = started("serial", [(0, 0, 0), (1, 0, 0)], roles, seed=seed)
    rt.step()
    assert len(ear.heard) == 1


@pytest.mark.parametrize("talker", [0, 1])
def test_serial_delivers_to_a_recipient_earlier_in_the_order_in_the_next_step(talker):
    """A module that already had its turn reads the message in the next iteration."""
    listener = 1 - talker
    seed = serial_seed(listener, talker)
    roles: list[Role] = [Idle(), Idle()]
    roles[talker] = Talker(PX if talker == 0 else NX)
    roles[listener] = ear = Listener()
    rt = started("serial", [(0, 0, 0), (1, 0, 0)], roles, seed=seed)
    rt.step()
    assert ear.heard == []
    rt.step()
    assert ear.heard == [(NX if talker == 0 else PX, PING, (1, 0))]


def test_serial_applies_a_granted_move_at_once():
    """In the serial model the move happens during the mover's turn."""
    walker = Walker((PX, "slide"))
    rt = started("serial", [(0, 0, 0)], [walker])
    rt.step()
    assert rt.world.position(0) == (1, 0, 0)
    assert walker.answers == [None]


# -- synchronous --------------------------------------------------------------------------------


@pytest.mark.parametrize("talker", [0, 1])
def test_synchronous_delivers_in_the_next_round_whatever_the_order(talker):
    """In round t every module reads what was sent in round t - 1."""
    roles: list[Role] = [Idle(), Idle()]
    roles[talker] = Talker(PX if talker == 0 else NX)
    roles[1 - talker] = ear = Listener()
    rt = started("synchronous", [(0, 0, 0), (1, 0, 0)], roles)
    rt.step()
    assert ear.heard == []
    rt.step()
    assert len(ear.heard) == 1


def test_synchronous_grants_a_chain_of_modules_stepping_into_each_others_cells():
    """Four modules in a row each ask to slide forward: all four move in the same round."""
    cells = [(x, 0, 0) for x in range(4)]
    walkers = [Walker((PX, "slide")) for _ in cells]
    rt = started("synchronous", cells, walkers, seed=1)
    moves = rt.step()
    assert [rt.world.position(i) for i in range(4)] == [(x + 1, 0, 0) for x in range(4)]
    assert [m.mid for m in moves] == [3, 2, 1, 0]  # the order of application, front first


def test_a_module_pushed_in_the_round_its_own_move_is_denied_hears_that_it_was_pushed():
    """A pushes B along +x while B asks to slide along +y in the same round.  Whichever the
    seed lets go first, B's news is its change of place when it was pushed, never a
    denial that would hide it."""
    outcomes = set()
    for seed in range(16):
        a, b = Walker((PX, "push")), Walker((PY, "slide"))
        rt = started("synchronous", [(0, 0, 0), (1, 0, 0)], [a, b], seed=seed)
        moves = rt.step()
        rt.step()
        assert len(moves) == 1
        if moves[0].kind == PUSH:
            assert rt.world.position(1) == (2, 0, 0)
            assert b.news == ["pushed"]
        else:
            assert rt.world.position(1) == (1, 1, 0)
            assert b.news == ["moved"] and a.news == ["denied"]
        outcomes.add(moves[0].kind)
    assert outcomes == {PUSH, "slide"}


def test_synchronous_resolves_a_conflict_for_one_cell_from_the_seed():
    """Two modules want the same cell: one gets it, the other hears DENIED; seeds pick either."""
    winners = set()
    for seed in range(12):
        a, b = Walker((PX, "slide")), Walker((NX, "slide"))
        rt = started("synchronous", [(0, 0, 0), (2, 0, 0)], [a, b], seed=seed)
        moves = rt.step()
        assert len(moves) == 1
        winner = moves[0].mid
        rt.step()
        loser = (a, b)[1 - winner]
        assert loser.news == ["denied"]
        assert (a, b)[winner].news == ["moved"]
        again = started(
            "synchronous",
            [(0, 0, 0), (2, 0, 0)],
            [Walker((PX, "slide")), Walker((NX, "slide"))],
            seed=seed,
        )
        assert again.step()[0].mid == winner  # deterministic for a seed
        winners.add(winner)
    assert winners == {0, 1}


# -- asynchronous -------------------------------------------------------------------------------


async def test_asynchronous_delivers_a_message_after_its_latency():
    """In virtual time a message is read at its send time plus its latency, not earlier."""
    holder: list = []

    def clock():
        return holder[0].now

    talker, ear = Talker(PX, clock=clock), Listener(clock=clock)
    rt = started("asynchronous", [(0, 0, 0), (1, 0, 0)], [talker, ear], seed=4, latency=(2.5, 2.5))
    holder.append(rt)
    await run(rt, 2)
    assert talker.sent_at and ear.heard == []  # sent in step 1, not arrived by step 2
    await run(rt, 3)
    assert len(ear.heard) == 1
    assert ear.heard_at[0] == pytest.approx(talker.sent_at[0] + 2.5)


async def test_asynchronous_moves_take_effect_at_the_end_of_the_step():
    """A granted move is deferred: the module is still in place until its step ends."""
    seen = []

    class Peek(Walker):
        def on_tick(self, ctx):
            super().on_tick(ctx)
            seen.append(rt.world.position(0))

    rt = AsynchronousRuntime(World([(0, 0, 0)]), [Peek((PX, "slide"))])
    rt.start()
    moves = await rt.advance()
    assert seen == [(0, 0, 0)]
    assert [m.mid for m in moves] == [0]
    assert rt.world.position(0) == (1, 0, 0)


async def test_each_asynchronous_module_keeps_its_own_clock():
    """Restless modules take about one turn per time unit each, at their own phases."""
    cells = [(x, 0, 0) for x in range(6)]
    rt = started("asynchronous", cells, [Restless() for _ in cells], seed=2)
    await run(rt, 20)
    assert 6 * 17 <= rt.turns <= 6 * 23


async def test_the_wall_clock_model_runs_the_same_roles_on_the_asyncio_loop():
    """Under wall-clock time a question still gets its one reply."""
    asker, answerer = Asker(PX), Answerer()
    rt = WallClockRuntime(World([(0, 0, 0), (1, 0, 0)]), [asker, answerer], seconds_per_step=0.001)
    rt.start()
    await run(rt, 5)
    assert asker.replies == [(PX, PING, (42,))]


# -- every model --------------------------------------------------------------------------------


async def test_a_question_gets_exactly_one_reply(model):
    """The asker repeats its question until answered; the answerer's role code runs once."""
    asker, answerer = Asker(PX), Answerer()
    rt = started(model, [(0, 0, 0), (1, 0, 0)], [asker, answerer], seed=5)
    await run(rt, 8)
    assert asker.replies == [(PX, PING, (42,))]
    assert answerer.questions == 1


async def test_a_message_on_a_face_that_touches_nothing_is_unroutable(model):
    """Sent into empty space, a message is counted as sent, dropped and unroutable."""
    rt = started(model, [(0, 0, 0)], [Talker(PY)])
    await run(rt, 3)
    c = rt.counters()
    assert (c["messages_sent"], c["messages_dropped"], c["messages_unroutable"]) == (1, 1, 1)
    assert c["messages_delivered"] == 0


async def test_idle_modules_are_not_given_turns(model):
    """After the first turn each, a world of idle modules costs no turns at all."""
    cells = [(x, y, 0) for x in range(3) for y in range(3)]
    rt = started(model, cells, [Idle() for _ in cells], seed=1)
    await run(rt, 10)
    assert rt.counters()["turns"] == len(cells)


async def test_a_module_that_asks_for_turns_gets_one_per_step(model):
    """The contrast to idleness: ``stay_awake`` buys a turn in (about) every step."""
    cells = [(x, 0, 0) for x in range(4)]
    rt = started(model, cells, [Restless() for _ in cells], seed=1)
    await run(rt, 10)
    assert 4 * 9 <= rt.counters()["turns"] <= 4 * 11


async def test_movers_hear_how_they_moved(model):
    """The mover hears MOVED, the pushed module PUSHED, the pulled one PULLED, a loser DENIED."""
    pusher, pushed = Walker((PX, PUSH)), Walker()
    puller, pulled = Walker((PX, PULL)), Walker()
    blocked = Walker((PY, "slide"))
    cells = [(0, 0, 0), (1, 0, 0), (6, 0, 0), (5, 0, 0), (10, 0, 0), (10, 1, 0)]
    rt = started(model, cells, [pusher, pushed, puller, pulled, blocked, Idle()], seed=3)
    await run(rt, 4)
    assert pusher.news == ["moved"] and pushed.news == ["pushed"]
    assert puller.news == ["moved"] and pulled.news == ["pulled"]
    # The synchronous model judges requests at the end of the round, so the answer
    # to the request itself is only "accepted"; the denial comes as news.
    expected = [None] if model == "synchronous" else [OCCUPIED]
    assert blocked.news == ["denied"] and blocked.answers == expected
    assert [rt.world.position(i) for i in range(4)] == [(1, 0, 0), (2, 0, 0), (7, 0, 0), (6, 0, 0)]
    assert {MOVED, PUSHED, PULLED, DENIED} <= set(HOW)


async def test_contact_changed_reports_a_neighbour_arriving_and_leaving(model):
    """The watcher's +x contact changes twice (arrival, departure) and no other face ever."""
    watcher = Watcher()
    walker = Walker((NX, "slide"), (PX, "slide"))
    rt = started(model, [(0, 0, 0), (2, 0, 0)], [watcher, walker], seed=2)
    await run(rt, 8)
    changes = [(changed, touching) for changed, touching in watcher.seen if changed]
    assert changes == [(frozenset({PX}), frozenset({PX})), (frozenset({PX}), frozenset())]
    assert len(watcher.seen) <= 3  # its first turn, and one for each change at most


def test_the_context_is_the_only_window_and_it_is_narrow():
    """Roles get send, ask, sensing and move requests; no attribute gives positions or the world."""
    public = {name for name in dir(Context) if not name.startswith("_")}
    assert public == {
        "send", "tell", "ask", "cancel", "asking",
        "touching", "on_ground", "contact_changed", "can_move", "why_not",
        "changes", "watch",
        "move", "requested", "become", "stay_awake", "role",
        "to_controller",  # one-way, to the external controller (SPEC 6)
    }  # fmt: skip
    rt = SerialRuntime(World([(0, 0, 0)]), [Idle()])
    assert not hasattr(rt.ctx, "__dict__")  # __slots__ only: nothing can be hung on it
    for name in ("world", "authority", "pos", "position", "occ", "runtime", "now", "t", "id"):
        assert not hasattr(rt.ctx, name)


@pytest.mark.parametrize("model", ["synchronous", "asynchronous"])  # serial mail is never in flight
async def test_a_message_whose_link_broke_in_flight_is_dropped(model):
    """If the receiver moves away before the message arrives, the message is lost and counted."""
    talker, runner = Talker(PX), Walker((PX, "slide"))
    options = {"latency": (2.5, 2.5)} if model == "asynchronous" else {}
    rt = started(model, [(0, 0, 0), (1, 0, 0)], [talker, runner], seed=1, **options)
    await run(rt, 5)
    c = rt.counters()
    assert rt.world.position(1) == (2, 0, 0)
    assert (c["messages_link_broken"], c["messages_dropped"], c["messages_delivered"]) == (1, 1, 0)


def test_a_module_that_moves_loses_its_unread_mail():
    """Mail read by nobody: the recipient is pushed before its turn, its mailbox is emptied."""

    class TellThenPush(Role):
        name = "tell-then-push"

        done = False

        def on_tick(self, ctx):
            if not self.done:
                self.done = True
                ctx.tell(PX, PING, (7,))
                assert ctx.move(PX, PUSH) is None

    for seed in range(4):  # whichever of the two goes first
        ear = Listener()
        rt = started("serial", [(0, 0, 0), (1, 0, 0)], [TellThenPush(), ear], seed=seed)
        rt.step()
        rt.step()
        assert ear.heard == []
        c = rt.counters()
        assert (c["messages_delivered"], c["messages_stale"]) == (1, 1)


def test_a_role_can_become_another_role():
    """``become`` switches the role, starts it, and the change is recorded for the trace."""
    started_roles = []

    class Second(Role):
        name = "second"

        def on_start(self, ctx):
            started_roles.append(ctx.role)

    class First(Role):
        name = "first"

        def on_tick(self, ctx):
            ctx.become(Second())

    rt = started("serial", [(0, 0, 0)], [First()])
    rt.step()
    assert isinstance(rt.modules[0].role, Second)
    assert started_roles == [rt.modules[0].role]
    assert rt.role_changes == [(0, "second")]


def test_a_runtime_needs_one_role_per_module():
    """A role list of the wrong length is refused up front."""
    with pytest.raises(ValueError):
        SynchronousRuntime(World([(0, 0, 0), (1, 0, 0)]), [Idle()])
