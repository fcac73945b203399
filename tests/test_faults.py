"""Fault injection (SPEC 5): each kind of fault has its effect and is counted, and a faulty run
replays exactly from its seed.

The small worlds here are two to four modules with a talker, a listener, an asker or a strider;
the end-to-end runs use a cube of side 4.
"""

from __future__ import annotations

import pytest

from protocols.messages import Kind
from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.trace import trace_hash
from robomotion_actors.physics.authority import RESERVED
from robomotion_actors.physics.lattice import NX, PX
from robomotion_actors.physics.rules import OCCUPIED
from robomotion_actors.physics.world import World
from robomotion_actors.runs.builders import cube
from robomotion_actors.runtime import MODELS, Role
from robomotion_actors.transport import FaultPolicy, Faults

PING = int(Kind.PING)
EVERY_FAULT = Faults(drop=0.3, duplicate=0.1, delay_max=3, skip_turn=0.2, move_delay_max=3)


class Talker(Role):
    """Tells ``count`` numbered messages on ``face`` in its first turn."""

    name = "talker"

    def __init__(self, face: int, count: int):
        self.face, self.count, self.done = face, count, False

    def on_tick(self, ctx):
        if not self.done:
            self.done = True
            for i in range(self.count):
                ctx.tell(self.face, PING, (i,))


class Listener(Role):
    """Records the numbers it hears, in the order it reads them."""

    name = "listener"

    def __init__(self):
        self.heard: list[int] = []

    def on_tell(self, ctx, face, kind, body):
        self.heard.append(body[0])


class Asker(Role):
    name = "asker"

    def __init__(self):
        self.replies: list[tuple] = []
        self.asked = False

    def on_tick(self, ctx):
        if not self.asked:
            self.asked = True
            ctx.ask(PX, PING, (1,))

    def on_reply(self, ctx, face, kind, body):
        self.replies.append(body)


class Answerer(Role):
    name = "answerer"

    def on_question(self, ctx, face, kind, body):
        return (body[0] + 1,)


class Restless(Role):
    name = "restless"

    def on_tick(self, ctx):
        ctx.stay_awake()


class Strider(Role):
    """Slides along ``face`` whenever it can, and asks for a turn every turn."""

    name = "strider"

    def __init__(self, face: int = PX):
        self.face = face
        self.answers: list[str | None] = []

    def on_tick(self, ctx):
        ctx.stay_awake()
        if ctx.can_move(self.face):
            self.answers.append(ctx.move(self.face))


class OneTry(Role):
    """Asks once to slide along ``face``, whatever it senses, and keeps the answer."""

    name = "one-try"

    def __init__(self, face: int):
        self.face, self.answer, self.tried = face, "not yet", False

    def on_tick(self, ctx):
        if not self.tried:
            self.tried = True
            self.answer = ctx.move(self.face)


def started(model, cells, roles, faults, seed=0, **options):
    rt = MODELS[model](World(cells), roles, seed=seed, faults=faults, **options)
    rt.start()
    return rt


async def run(rt, steps: int) -> None:
    for _ in range(steps):
        await rt.advance()


# -- the policy on its own ----------------------------------------------------------------------


def test_no_faults_means_no_policy():
    """By default nothing is faulty, and the runtime draws no fault at all."""
    assert not Faults().any and not Faults().lossy
    rt = MODELS["serial"](World([(0, 0, 0)]), [Restless()])
    assert rt.policy is None


def test_the_policy_draws_the_same_fates_from_the_same_seed():
    """Two policies of one seed agree draw for draw; another seed disagrees somewhere."""
    faults = Faults(drop=0.3, duplicate=0.2, delay_max=4, skip_turn=0.2, pause=0.1, pause_max=3,
                    move_delay_max=4, controller_drop=0.5)  # fmt: skip

    def fates(seed):
        p = FaultPolicy(faults, seed)
        return [
            (p.message_delays(i % 7), p.turn_lost(i % 5), p.move_duration(i % 3),
             p.controller_delivers(i % 2))
            for i in range(200)
        ]  # fmt: skip

    assert fates(11) == fates(11)
    assert fates(11) != fates(12)


def test_a_fate_is_keyed_by_the_module_and_its_own_counter_not_by_the_order_of_asking():
    """Module 3's n-th message, turn and move meet the same fate whether the other
    modules' fates were drawn before, after or not at all (as on another host)."""
    faults = Faults(drop=0.3, duplicate=0.3, delay_max=3, skip_turn=0.2, pause=0.1, pause_max=3,
                    move_delay_max=4, controller_drop=0.4)  # fmt: skip

    def of_module_3(p):
        return [
            (p.message_delays(3), p.turn_lost(3), p.move_duration(3), p.controller_delivers(3))
            for _ in range(100)
        ]

    alone = of_module_3(FaultPolicy(faults, 5))
    busy = FaultPolicy(faults, 5)
    for mid in (1, 2, 4, 3000):  # other modules draw first, in any order
        for _ in range(37):
            busy.message_delays(mid), busy.turn_lost(mid), busy.move_duration(mid)
    assert of_module_3(busy) == alone
    assert busy.counter("messages", 3) == 100 and busy.counter("messages", 4) == 37
    other = FaultPolicy(faults, 5)
    assert [(other.message_delays(4), other.turn_lost(4)) for _ in range(100)] != [
        a[:2] for a in alone
    ]


def test_the_policy_keeps_each_fate_within_its_bounds():
    """Delays in [0, delay_max], a duplicate is two copies, pauses in [1, pause_max],
    move durations in [1, move_delay_max]."""
    p = FaultPolicy(Faults(duplicate=0.5, delay_max=3, pause=0.5, pause_max=4, move_delay_max=3), 1)
    delays = [p.message_delays(i % 9) for i in range(500)]
    assert {len(d) for d in delays} == {1, 2}
    assert {x for d in delays for x in d} == {0, 1, 2, 3}
    assert {p.turn_lost(i % 9) for i in range(500)} == {0, 1, 2, 3, 4}
    assert {p.move_duration(i % 9) for i in range(500)} == {1, 2, 3}
    assert FaultPolicy(Faults(drop=1.0), 1).message_delays(0) == ()
    assert not FaultPolicy(Faults(controller_drop=1.0), 1).controller_delivers(0)


def _within(count: int, n: int, p: float, sigmas: float = 5.0) -> bool:
    """Is ``count`` out of ``n`` within ``sigmas`` standard deviations of ``n * p``?"""
    sd = (n * p * (1 - p)) ** 0.5
    return abs(count - n * p) <= sigmas * sd


def test_the_keyed_draws_inject_the_rates_the_scenario_asks_for():
    """Over 20,000 messages, turns and moves spread over 200 modules, each fault
    happens at its configured rate (within 5 standard deviations), and delays and
    durations are uniform over their ranges."""
    f = Faults(drop=0.3, duplicate=0.1, delay_max=3, skip_turn=0.2, move_delay_max=4,
               controller_drop=0.25)  # fmt: skip
    p = FaultPolicy(f, 42)
    n = 20_000
    fates = [p.message_delays(i % 200) for i in range(n)]
    dropped = sum(1 for d in fates if not d)
    assert _within(dropped, n, 0.3)
    kept = [d for d in fates if d]
    assert _within(sum(1 for d in kept if len(d) == 2), len(kept), 0.1)
    first = [d[0] for d in kept]
    for v in range(4):
        assert _within(first.count(v), len(first), 0.25)
    assert _within(sum(1 for i in range(n) if p.turn_lost(i % 200)), n, 0.2)
    durations = [p.move_duration(i % 200) for i in range(n)]
    for v in (1, 2, 3, 4):
        assert _within(durations.count(v), n, 0.25)
    assert _within(sum(1 for i in range(n) if not p.controller_delivers(i % 200)), n, 0.25)
    pauses = FaultPolicy(Faults(pause=0.1, pause_max=3), 42)
    lost = [pauses.turn_lost(i % 200) for i in range(n)]
    assert _within(sum(1 for x in lost if x), n, 0.1)
    assert set(lost) == {0, 1, 2, 3}


# -- each fault in a runtime --------------------------------------------------------------------


async def test_dropped_messages_are_counted(model):
    """With drop 0.3, about 30% of 300 messages are lost; every message is either heard or
    counted as dropped."""
    ear = Listener()
    rt = started(model, [(0, 0, 0), (1, 0, 0)], [Talker(PX, 300), ear], Faults(drop=0.3), seed=3)
    await run(rt, 4)
    c = rt.counters()
    assert 50 <= c["messages_dropped"] <= 130
    assert c["messages_sent"] == 300
    assert c["messages_delivered"] + c["messages_dropped"] == 300
    assert len(ear.heard) == c["messages_delivered"]


async def test_a_question_gets_its_one_reply_through_a_lossy_link(model):
    """Drop 0.7 both ways: the asker keeps asking and hears exactly one reply, every seed."""
    dropped = 0
    for seed in range(8):
        asker = Asker()
        rt = started(model, [(0, 0, 0), (1, 0, 0)], [asker, Answerer()], Faults(drop=0.7), seed)
        await run(rt, 60)
        assert asker.replies == [(2,)]
        dropped += rt.counters()["messages_dropped"]
    assert dropped > 0


async def test_duplicated_messages_arrive_twice(model):
    """Duplicate 1.0: each of 10 messages is delivered twice."""
    ear = Listener()
    rt = started(model, [(0, 0, 0), (1, 0, 0)], [Talker(PX, 10), ear], Faults(duplicate=1.0))
    await run(rt, 4)
    assert sorted(ear.heard) == sorted(list(range(10)) * 2)
    assert rt.counters()["messages_delivered"] == 20


async def test_delayed_messages_arrive_reordered(model):
    """Delay up to 5 steps: all 40 messages arrive, not in the order they were sent."""
    ear = Listener()
    rt = started(model, [(0, 0, 0), (1, 0, 0)], [Talker(PX, 40), ear], Faults(delay_max=5), 2)
    await run(rt, 10)
    assert sorted(ear.heard) == list(range(40))
    assert ear.heard != list(range(40))


async def test_a_bounded_mailbox_drops_and_counts_its_overflow(model):
    """Capacity 3, ten messages arriving together: what does not fit is dropped and counted."""
    ear = Listener()
    same_time = {"latency": (0.5, 0.5)} if model == "asynchronous" else {}
    rt = started(
        model,
        [(0, 0, 0), (1, 0, 0)],
        [Talker(PX, 10), ear],
        Faults(mailbox_capacity=3),
        **same_time,
    )
    await run(rt, 4)
    c = rt.counters()
    assert c["mailbox_overflow"] == 7 and len(ear.heard) == 3
    assert c["messages_dropped"] == 7


@pytest.mark.parametrize(
    "faults", [Faults(skip_turn=0.5), Faults(pause=0.3, pause_max=4)], ids=["skip", "pause"]
)
async def test_computation_delays_cost_turns(model, faults):
    """Skipped turns and pauses: restless modules take far fewer turns than steps."""
    cells = [(x, 0, 0) for x in range(4)]
    rt = started(model, cells, [Restless() for _ in cells], faults, seed=5)
    await run(rt, 40)
    turns = rt.counters()["turns"]
    assert 4 * 8 <= turns <= 4 * 30  # about 4 x 40 without the fault


async def test_delayed_moves_take_several_steps(model):
    """Move delay up to 3 steps: a strider covers clearly less ground than it has steps."""
    fast, slow = Strider(), Strider()
    rt_fast = started(model, [(0, 0, 0)], [fast], Faults(), seed=1)
    rt_slow = started(model, [(0, 0, 0)], [slow], Faults(move_delay_max=3), seed=1)
    in_flight = 0
    for _ in range(30):
        await rt_fast.advance()
        await rt_slow.advance()
        in_flight += rt_slow.authority.in_flight > 0
    x_fast, x_slow = rt_fast.world.position(0)[0], rt_slow.world.position(0)[0]
    assert x_fast >= 27
    assert x_slow <= 22
    assert in_flight >= 5  # steps that ended with the move still under way


async def test_the_target_of_a_delayed_move_is_reserved(model):
    """Two modules try for one cell under move delays: when the first is slow, the second is
    denied because the cell is reserved, and the cell ends up holding the first."""
    reserved = 0
    for seed in range(12):
        rt = started(
            model, [(0, 0, 0), (2, 0, 0)], [OneTry(PX), OneTry(NX)], Faults(move_delay_max=3), seed
        )
        await run(rt, 6)
        denied = rt.authority.denied
        assert denied[RESERVED] + denied[OCCUPIED] == 1  # the loser's one denial
        reserved += denied[RESERVED]
        cells = sorted(rt.world.position(i) for i in range(2))
        assert cells in ([(0, 0, 0), (1, 0, 0)], [(1, 0, 0), (2, 0, 0)])
    assert reserved > 0


# -- whole runs ---------------------------------------------------------------------------------


def test_a_faulty_run_replays_exactly(model, simulate, tmp_path):
    """Every fault on: the same seed writes the same trace bytes; another seed does not."""
    hashes = []
    for i, seed in enumerate((9, 9, 10)):
        path = tmp_path / f"run{i}.jsonl"
        _, out = simulate(
            cube(4), model=model, seed=seed, goal=3, faults=EVERY_FAULT, trace_path=str(path)
        )
        assert out.metrics["reached"] and not out.violations
        assert verify_trace(path)["ok"]
        hashes.append(trace_hash(path))
    assert hashes[0] == hashes[1]
    assert hashes[0] != hashes[2]


def test_a_faulty_run_counts_what_the_faults_did(model, simulate):
    """The metrics report the drops and the delayed moves the faults caused."""
    _, out = simulate(cube(4), model=model, seed=9, goal=3, faults=EVERY_FAULT)
    m = out.metrics
    assert m["messages_dropped"] > m["messages_unroutable"]  # drops beyond the unroutable ones
    assert m["messages_delivered"] > 0 and m["moves_granted"] > 0
    assert m["steps"] > 0 and m["reached"]
