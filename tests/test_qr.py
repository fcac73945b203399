"""The question-reply layer: each API method, dispatch, and properties under a lossy channel."""

from __future__ import annotations

import heapq
import random
from collections import defaultdict
from dataclasses import dataclass, field

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from protocols.messages import MAX_CORR, QUESTION, REPLY, TELL, Kind, question, reply, tell
from protocols.qr import STALE_WINDOW, Endpoint, corr_start, dispatch

PING, FLOOD, STATUS = Kind.PING, Kind.FLOOD, Kind.STATUS


def corr_of(ep: Endpoint, face: int, kind: int) -> int:
    """The correlation id of the question outstanding on (face, kind)."""
    env = ep.outstanding(face, kind)
    assert env is not None, f"no outstanding question on face {face} kind {kind}"
    return env[2]


class Recorder:
    """A role that records every call and answers questions with a fixed body (or None)."""

    def __init__(self, answer: tuple | None = (42,)) -> None:
        self.answer = answer
        self.calls: list[tuple] = []

    def on_tell(self, ctx, face, kind, body):
        self.calls.append(("tell", face, kind, body))

    def on_question(self, ctx, face, kind, body):
        self.calls.append(("question", face, kind, body))
        return self.answer

    def on_reply(self, ctx, face, kind, body):
        self.calls.append(("reply", face, kind, body))


# -- the asker side ----------------------------------------------------------------------------


def test_a_fresh_endpoint_allocates_no_tables() -> None:
    """A module that never asks nor answers holds None, not empty dicts, and has no __dict__."""
    ep = Endpoint()
    assert ep._out is None and ep._answered is None
    assert not hasattr(ep, "__dict__")
    assert not ep.pending
    assert ep.due(0) == []


def test_a_question_is_due_at_the_first_due_call_after_ask() -> None:
    """ask() sends nothing by itself; the next due() returns the question once."""
    ep = Endpoint()
    ep.ask(2, PING, (5, -6))
    [(face, env)] = ep.due(100)
    assert face == 2 and env == ep.outstanding(2, PING)
    assert env[:2] == (QUESTION, PING) and env[3] == (5, -6) and env[2] != 0
    assert ep.due(100) == []


def test_questions_carry_plain_int_kinds_even_when_asked_with_a_kind_member() -> None:
    """An envelope looks the same whether or not it went through the codec."""
    ep = Endpoint()
    ep.ask(0, Kind.INIT_LMAIN)
    [(_, env)] = ep.due(0)
    assert type(env[1]) is int and env[1] == Kind.INIT_LMAIN
    assert type(question(Kind.PING, 1)[1]) is int and type(tell(Kind.PING)[1]) is int


def test_a_question_is_repeated_every_retry_every_ticks_until_answered() -> None:
    """Retransmission happens once at least retry_every ticks have passed since the last one."""
    ep = Endpoint()
    ep.ask(0, PING)
    sent_at = [t for t in range(12) if ep.due(t, retry_every=3)]
    assert sent_at == [0, 3, 6, 9]


def test_retransmissions_carry_the_same_envelope() -> None:
    """A repeated question is the same question: same corr, same body."""
    ep = Endpoint()
    ep.ask(1, STATUS, (1,))
    first = ep.due(0)
    assert ep.due(1) == first


def test_due_lists_questions_in_face_then_kind_order() -> None:
    """The order of transmission does not depend on the order of asking."""
    ep = Endpoint()
    for face, kind in [(3, 5), (0, 9), (3, 1), (5, 2), (0, 2)]:
        ep.ask(face, kind)
    assert [(f, env[1]) for f, env in ep.due(0)] == [(0, 2), (0, 9), (3, 1), (3, 5), (5, 2)]


def test_a_new_question_is_due_at_once_while_older_ones_wait_their_turn() -> None:
    """Each question keeps its own retransmission clock."""
    ep = Endpoint()
    ep.ask(0, PING)
    ep.due(0, retry_every=5)
    ep.ask(1, PING)
    assert [f for f, _ in ep.due(1, retry_every=5)] == [1]
    assert [f for f, _ in ep.due(5, retry_every=5)] == [0]


def test_due_refuses_a_retry_interval_below_one() -> None:
    """retry_every must be a positive number of ticks."""
    ep = Endpoint()
    ep.ask(0, PING)
    with pytest.raises(ValueError, match="retry_every"):
        ep.due(0, retry_every=0)


def test_asking_again_replaces_the_question_with_a_fresh_corr() -> None:
    """At most one question per (face, kind): a new ask restarts it and is due at once."""
    ep = Endpoint()
    ep.ask(0, PING, (1,))
    [(_, old)] = ep.due(0)
    ep.ask(0, PING, (2,))
    [(_, new)] = ep.due(0)
    assert new[2] != old[2] and new[3] == (2,)
    assert ep.match_reply(0, reply(PING, old[2], (7,))) is None
    assert ep.match_reply(0, reply(PING, new[2], (8,))) == (8,)


def test_questions_on_other_faces_or_kinds_are_independent() -> None:
    """Same kind on another face, or another kind on the same face, is a separate question."""
    ep = Endpoint()
    ep.ask(0, PING)
    ep.ask(1, PING)
    ep.ask(0, FLOOD)
    assert len(ep.due(0)) == 3
    assert ep.asking(0, PING) and ep.asking(1, PING) and ep.asking(0, FLOOD)


def test_keep_asking_does_not_restart_an_identical_question() -> None:
    """A role can call keep_asking every turn without ever resetting the corr."""
    ep = Endpoint()
    assert ep.keep_asking(0, PING, [1, 2])
    corr = corr_of(ep, 0, PING)
    assert not ep.keep_asking(0, PING, (1, 2))
    assert corr_of(ep, 0, PING) == corr
    assert ep.keep_asking(0, PING, (3,))
    assert corr_of(ep, 0, PING) != corr


def test_correlation_ids_are_never_zero_and_wrap_within_31_bits() -> None:
    """After MAX_CORR the counter goes back to 1, skipping 0."""
    ep = Endpoint()
    ep._corr = MAX_CORR - 1
    corrs = []
    for kind in range(4):
        ep.ask(0, kind)
        corrs.append(corr_of(ep, 0, kind))
    assert corrs == [MAX_CORR - 1, MAX_CORR, 1, 2]


def test_corr_start_spreads_neighbouring_module_ids_over_31_bits() -> None:
    """Modules with nearby ids start counting far apart, so their corr ids do not collide."""
    starts = [corr_start(i) for i in range(1000)]
    assert all(1 <= s <= MAX_CORR for s in starts)
    assert len(set(starts)) == 1000
    assert min(abs(a - b) for a, b in zip(starts, starts[1:], strict=False)) > 1000
    assert corr_start(7) == corr_start(7)
    assert corr_of(_asking(Endpoint(7)), 0, PING) == corr_start(7)


def _asking(ep: Endpoint) -> Endpoint:
    ep.ask(0, PING)
    return ep


def test_cancel_reports_whether_something_was_outstanding() -> None:
    """cancel is True once for an outstanding question, then False."""
    ep = Endpoint()
    ep.ask(4, PING)
    assert not ep.cancel(4, FLOOD)
    assert ep.cancel(4, PING)
    assert not ep.cancel(4, PING)
    assert not ep.pending and ep._out is None and ep.outstanding(4, PING) is None
    assert ep.due(0) == []


def test_a_cancelled_question_ignores_its_reply() -> None:
    """After cancel, the reply to that question is not matched."""
    ep = Endpoint()
    ep.ask(0, PING)
    corr = corr_of(ep, 0, PING)
    ep.cancel(0, PING)
    assert ep.match_reply(0, reply(PING, corr, (1,))) is None


def test_cancel_all_stops_every_question() -> None:
    """cancel_all leaves nothing pending and nothing due."""
    ep = Endpoint()
    ep.ask(0, PING)
    ep.ask(1, FLOOD)
    ep.cancel_all()
    assert not ep.pending and not ep.asking(0, PING) and ep.due(0) == []


def test_pending_and_asking_follow_the_outstanding_questions() -> None:
    """pending is True while any question is outstanding; asking is per (face, kind)."""
    ep = Endpoint()
    ep.ask(0, PING)
    ep.ask(1, PING)
    assert ep.pending and ep.asking(1, PING) and not ep.asking(2, PING)
    ep.match_reply(0, reply(PING, corr_of(ep, 0, PING)))
    assert ep.pending and not ep.asking(0, PING)
    ep.match_reply(1, reply(PING, corr_of(ep, 1, PING)))
    assert not ep.pending and ep._out is None


def test_match_reply_closes_the_question_and_returns_the_body_once() -> None:
    """The matching reply gives its body; its duplicate gives None."""
    ep = Endpoint()
    ep.ask(3, STATUS)
    rep = reply(STATUS, corr_of(ep, 3, STATUS), (9, -9))
    assert ep.match_reply(3, rep) == (9, -9)
    assert ep.match_reply(3, rep) is None
    assert ep.due(0) == []


@pytest.mark.parametrize(
    ("face", "env"),
    [
        pytest.param(2, "reply", id="wrong face"),
        pytest.param(3, "other kind", id="wrong kind"),
        pytest.param(3, "other corr", id="wrong corr"),
        pytest.param(3, "question", id="a question, not a reply"),
        pytest.param(3, "tell", id="a tell"),
    ],
)
def test_match_reply_ignores_anything_but_the_exact_reply(face: int, env: str) -> None:
    """Only (REPLY, same face, same kind, same corr) closes a question."""
    ep = Endpoint()
    ep.ask(3, STATUS)
    corr = corr_of(ep, 3, STATUS)
    envs = {
        "reply": reply(STATUS, corr, (1,)),
        "other kind": reply(PING, corr, (1,)),
        "other corr": reply(STATUS, corr + 1, (1,)),
        "question": question(STATUS, corr, (1,)),
        "tell": tell(STATUS, (1,)),
    }
    assert ep.match_reply(face, envs[env]) is None
    assert ep.asking(3, STATUS)


def test_match_reply_on_an_endpoint_that_never_asked_is_none() -> None:
    """A reply meant for another module is dropped (and allocates nothing)."""
    ep = Endpoint()
    assert ep.match_reply(0, reply(PING, 1, ())) is None
    assert ep._out is None


# -- the responder side ------------------------------------------------------------------------


def test_answer_builds_the_reply_for_the_question() -> None:
    """The reply has the question's kind and corr and the given body, as a tuple."""
    ep = Endpoint()
    assert ep.answer(1, question(PING, 77, (1,)), [5, 6]) == (REPLY, PING, 77, (5, 6))


def test_answer_refuses_anything_but_a_question() -> None:
    """Only questions have replies."""
    with pytest.raises(ValueError, match="QUESTION"):
        Endpoint().answer(0, tell(PING), ())


def test_cached_reply_returns_the_same_reply_for_a_duplicate_question() -> None:
    """A repeated question gets the very reply already sent."""
    ep = Endpoint()
    q = question(PING, 77, (1,))
    assert ep.cached_reply(1, q) is None
    rep = ep.answer(1, q, (5,))
    assert ep.cached_reply(1, q) is rep


@pytest.mark.parametrize(
    ("face", "env"),
    [
        pytest.param(0, question(PING, 77, (1,)), id="other face"),
        pytest.param(1, question(FLOOD, 77, (1,)), id="other kind"),
        pytest.param(1, question(PING, 78, (1,)), id="other corr"),
        pytest.param(1, reply(PING, 77, (1,)), id="a reply"),
    ],
)
def test_cached_reply_is_only_for_the_same_face_kind_and_corr(face: int, env: tuple) -> None:
    """A different question is not a duplicate, even with the same body."""
    ep = Endpoint()
    ep.answer(1, question(PING, 77, (1,)), (5,))
    assert ep.cached_reply(face, env) is None


def test_the_reply_cache_keeps_only_the_last_corr_per_face_and_kind() -> None:
    """Answering a newer question on (face, kind) forgets the older one, and nothing else."""
    ep = Endpoint()
    ep.answer(0, question(PING, 1), (1,))
    ep.answer(1, question(PING, 2), (2,))
    ep.answer(0, question(PING, 3), (3,))
    assert ep.cached_reply(0, question(PING, 1)) is None
    assert ep.cached_reply(0, question(PING, 3)) == reply(PING, 3, (3,))
    assert ep.cached_reply(1, question(PING, 2)) == reply(PING, 2, (2,))
    assert len(ep._answered) == 2


def test_a_late_copy_of_a_replaced_question_does_not_evict_the_live_reply() -> None:
    """Corr ids a little behind the remembered one are answered but not remembered."""
    ep = Endpoint()
    ep.answer(0, question(PING, 10), (10,))
    ep.answer(0, question(PING, 11), (11,))
    assert ep.answer(0, question(PING, 10), (99,)) == reply(PING, 10, (99,))
    assert ep.cached_reply(0, question(PING, 11)) == reply(PING, 11, (11,))
    assert ep.cached_reply(0, question(PING, 10)) is None


def test_a_question_far_behind_or_ahead_replaces_the_remembered_reply() -> None:
    """Another asker's corr (outside the stale window) is a new question on that face."""
    ep = Endpoint()
    for corr in (5000, 5000 - STALE_WINDOW - 1, 9000):
        ep.answer(0, question(PING, corr), ())
        assert ep.cached_reply(0, question(PING, corr)) is not None


def test_the_stale_window_counts_across_the_wrap_of_corr_ids() -> None:
    """MAX_CORR comes just before 1, so it is a late copy once 1 has been answered."""
    ep = Endpoint()
    ep.answer(0, question(PING, 1), (1,))
    ep.answer(0, question(PING, MAX_CORR), (2,))
    assert ep.cached_reply(0, question(PING, 1)) == reply(PING, 1, (1,))


def test_stale_recognises_late_copies_of_replaced_questions() -> None:
    """A question up to STALE_WINDOW behind the last answered corr on (face, kind) is stale."""
    ep = Endpoint()
    assert not ep.stale(0, question(PING, 4999))
    ep.answer(0, question(PING, 5000), ())
    assert ep.stale(0, question(PING, 4999))
    assert ep.stale(0, question(PING, 5000 - STALE_WINDOW))
    assert not ep.stale(0, question(PING, 5000 - STALE_WINDOW - 1))
    assert not ep.stale(0, question(PING, 5000))  # the same question: a duplicate, not stale
    assert not ep.stale(0, question(PING, 5001))
    assert not ep.stale(1, question(PING, 4999)) and not ep.stale(0, question(FLOOD, 4999))


def test_forget_drops_remembered_replies_per_face_or_all() -> None:
    """After a move the runtime may forget the replies it remembered."""
    ep = Endpoint()
    ep.answer(0, question(PING, 1), ())
    ep.answer(1, question(PING, 2), ())
    ep.forget(0)
    assert ep.cached_reply(0, question(PING, 1)) is None
    assert ep.cached_reply(1, question(PING, 2)) is not None
    ep.forget()
    assert ep._answered is None


# -- dispatch ----------------------------------------------------------------------------------


def test_dispatch_hands_a_tell_to_on_tell() -> None:
    """A TELL reaches the role with its face, kind and body, and nothing is sent."""
    ep, role, sent = Endpoint(), Recorder(), []
    dispatch(ep, role, None, 4, tell(PING, (1,)), lambda f, e: sent.append((f, e)))
    assert role.calls == [("tell", 4, PING, (1,))] and sent == []


def test_dispatch_answers_a_question_on_the_face_it_came_from() -> None:
    """on_question's return value goes back as the reply, on the arrival face."""
    ep, role, sent = Endpoint(), Recorder((8, 9)), []
    dispatch(ep, role, None, 2, question(PING, 5, (1,)), lambda f, e: sent.append((f, e)))
    assert role.calls == [("question", 2, PING, (1,))]
    assert sent == [(2, reply(PING, 5, (8, 9)))]


def test_dispatch_answers_a_duplicate_question_from_the_cache() -> None:
    """The role runs once; every duplicate gets the same reply again."""
    ep, role, sent = Endpoint(), Recorder((8,)), []
    for _ in range(3):
        dispatch(ep, role, None, 2, question(PING, 5, (1,)), lambda f, e: sent.append((f, e)))
    assert len(role.calls) == 1
    assert sent == [(2, reply(PING, 5, (8,)))] * 3


def test_dispatch_sends_nothing_while_the_role_is_not_ready() -> None:
    """None from on_question is 'not yet': nothing sent, nothing cached, the repeat retries."""
    ep, role, sent = Endpoint(), Recorder(None), []
    q = question(PING, 5)
    dispatch(ep, role, None, 0, q, lambda f, e: sent.append((f, e)))
    dispatch(ep, role, None, 0, q, lambda f, e: sent.append((f, e)))
    assert sent == [] and len(role.calls) == 2 and ep._answered is None
    role.answer = (1,)
    dispatch(ep, role, None, 0, q, lambda f, e: sent.append((f, e)))
    assert sent == [(0, reply(PING, 5, (1,)))] and len(role.calls) == 3


def test_an_unanswered_new_question_keeps_the_old_cached_reply() -> None:
    """A not-ready answer to a newer question does not make the older one run again."""
    ep, role, sent = Endpoint(), Recorder((1,)), []
    dispatch(ep, role, None, 0, question(PING, 5), lambda f, e: sent.append((f, e)))
    role.answer = None
    dispatch(ep, role, None, 0, question(PING, 6), lambda f, e: sent.append((f, e)))
    dispatch(ep, role, None, 0, question(PING, 5), lambda f, e: sent.append((f, e)))
    assert [c[0] for c in role.calls] == ["question", "question"]
    assert sent == [(0, reply(PING, 5, (1,)))] * 2


def test_reordered_copies_never_rerun_the_question_still_being_asked() -> None:
    """Old question, new question, late copy of the old, repeat of the new: each runs once."""
    asker, ep, role, sent = Endpoint(), Endpoint(), Recorder((1,)), []
    asker.ask(0, PING, (1,))
    old = asker.outstanding(0, PING)
    asker.ask(0, PING, (2,))
    new = asker.outstanding(0, PING)
    for env in (old, new, old, new, new):
        dispatch(ep, role, None, 1, env, lambda f, e: sent.append(e))
    assert [c[3] for c in role.calls] == [(1,), (2,)]
    assert [e[2] for e in sent] == [old[2], new[2], new[2], new[2]]  # the late copy: no reply


def test_a_late_copy_of_an_unanswered_replaced_question_is_dropped() -> None:
    """Even if the old question was never answered, once a newer one was it is never run."""
    ep, role, sent = Endpoint(), Recorder((1,)), []
    dispatch(ep, role, None, 0, question(PING, 11), lambda f, e: sent.append(e))
    dispatch(ep, role, None, 0, question(PING, 10), lambda f, e: sent.append(e))
    assert [c[0] for c in role.calls] == ["question"] and sent == [reply(PING, 11, (1,))]


def test_forgetting_a_face_lets_a_new_neighbour_with_lower_corrs_be_answered() -> None:
    """After forget (the neighbour changed), corr ids are no longer compared with the old ones."""
    ep, role, sent = Endpoint(), Recorder((1,)), []
    dispatch(ep, role, None, 0, question(PING, 11), lambda f, e: sent.append(e))
    ep.forget(0)
    dispatch(ep, role, None, 0, question(PING, 10), lambda f, e: sent.append(e))
    assert len(role.calls) == 2 and sent[-1] == reply(PING, 10, (1,))


def test_dispatch_delivers_a_matching_reply_once() -> None:
    """on_reply runs for the reply to an outstanding question, and not for its duplicates."""
    ep, role = Endpoint(), Recorder()
    ep.ask(1, PING)
    rep = reply(PING, corr_of(ep, 1, PING), (3,))
    for _ in range(3):
        dispatch(ep, role, None, 1, rep, lambda f, e: None)
    assert role.calls == [("reply", 1, PING, (3,))]


def test_dispatch_drops_a_reply_to_a_cancelled_or_replaced_question() -> None:
    """Late replies never reach the role."""
    ep, role = Endpoint(), Recorder()
    ep.ask(0, PING)
    cancelled = corr_of(ep, 0, PING)
    ep.cancel(0, PING)
    ep.ask(1, PING)
    replaced = corr_of(ep, 1, PING)
    ep.ask(1, PING)
    dispatch(ep, role, None, 0, reply(PING, cancelled), lambda f, e: None)
    dispatch(ep, role, None, 1, reply(PING, replaced), lambda f, e: None)
    assert role.calls == [] and ep.asking(1, PING)


def test_dispatch_refuses_an_unknown_tag() -> None:
    """An envelope with a tag outside TELL/QUESTION/REPLY is a bug upstream."""
    with pytest.raises(ValueError, match="unknown tag"):
        dispatch(Endpoint(), Recorder(), None, 0, (7, PING, 1, ()), lambda f, e: None)


def test_two_endpoints_complete_a_question_over_a_perfect_link() -> None:
    """Asker and responder wired back to back: one round trip gives one on_reply."""
    a, b = Endpoint(1), Endpoint(2)
    asker, responder = Recorder(), Recorder((6, 7))
    a.ask(0, PING, (1,))
    for _face, env in a.due(0):
        dispatch(b, responder, None, 1, env, lambda f, e: dispatch(a, asker, None, 0, e, None))
    assert asker.calls == [("reply", 0, PING, (6, 7))]
    assert responder.calls == [("question", 1, PING, (1,))]
    assert not a.pending


# -- a lossy, reordering, duplicating world ----------------------------------------------------

OPPOSITE = (1, 0, 3, 2, 5, 4)


@dataclass
class World:
    """Nodes in a row of slots; face 0 (+x) of slot i touches face 1 (-x) of slot i + 1.

    Messages are addressed to slots, not nodes, so when nodes swap places, messages in flight
    reach whoever is there now, as on a real lattice.
    """

    n: int
    seed: int
    p_drop: float
    p_dup: float
    max_delay: int
    p_not_ready: float = 0.3
    retry_every: int = 1
    tick: int = 0
    slot_of: list[int] = field(default_factory=list)  # node -> slot
    node_at: list[int] = field(default_factory=list)  # slot -> node
    violations: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.net_rng = random.Random(f"net-{self.seed}")
        self.ready_rng = random.Random(f"ready-{self.seed}")
        self.slot_of = list(range(self.n))
        self.node_at = list(range(self.n))
        self.endpoints = [Endpoint(origin=i) for i in range(self.n)]
        self.roles = [Responder(self, i) for i in range(self.n)]
        self.in_flight: list[tuple] = []
        self.seq = 0
        self.next_qid = 1
        self.current: dict[tuple, int] = {}  # (node, face, kind) -> qid still being asked
        self.closed: set[int] = set()  # qids cancelled or replaced
        self.key_of: dict[int, tuple] = {}  # qid -> (node, face, kind)
        self.replies: dict[int, list[tuple]] = defaultdict(list)  # qid -> on_reply bodies
        self.produced: dict[int, list[tuple]] = defaultdict(list)  # qid -> bodies answered
        self.moved = False  # once nodes swap, old neighbours' late questions may arrive

    def faces_of(self, node: int) -> list[int]:
        slot = self.slot_of[node]
        return [f for f, s in ((0, slot + 1), (1, slot - 1)) if 0 <= s < self.n]

    def send(self, slot: int, face: int, env: tuple) -> None:
        """The faulty channel: drop, duplicate, delay (hence reorder), from one seeded stream."""
        dest = slot + 1 if face == 0 else slot - 1
        if not 0 <= dest < self.n:
            return
        rng = self.net_rng
        if rng.random() < self.p_drop:
            return
        copies = 2 if rng.random() < self.p_dup else 1
        for _ in range(copies):
            at = self.tick + 1 + rng.randint(0, self.max_delay)
            self.seq += 1
            heapq.heappush(self.in_flight, (at, self.seq, dest, OPPOSITE[face], env))

    # the test's view of the asker's intentions

    def ask(self, node: int, face: int, kind: int) -> int:
        qid, self.next_qid = self.next_qid, self.next_qid + 1
        old = self.current.get((node, face, kind))
        if old is not None:
            self.closed.add(old)
        self.current[(node, face, kind)] = qid
        self.key_of[qid] = (node, face, kind)
        self.endpoints[node].ask(face, kind, (qid,))
        return qid

    def cancel(self, node: int, face: int, kind: int) -> None:
        old = self.current.pop((node, face, kind), None)
        if old is not None:
            self.closed.add(old)
        assert self.endpoints[node].cancel(face, kind) == (old is not None)

    def neighbour(self, node: int, face: int) -> int | None:
        slot = self.slot_of[node] + (1 if face == 0 else -1)
        return self.node_at[slot] if 0 <= slot < self.n else None

    def swap(self, a: int, b: int) -> None:
        """Two nodes trade places; like the runtime, each forgets faces whose neighbour changed."""
        before = [[self.neighbour(node, f) for f in (0, 1)] for node in range(self.n)]
        sa, sb = self.slot_of[a], self.slot_of[b]
        self.slot_of[a], self.slot_of[b] = sb, sa
        self.node_at[sa], self.node_at[sb] = b, a
        self.moved = self.moved or a != b
        for node in range(self.n):
            for f in (0, 1):
                if self.neighbour(node, f) != before[node][f]:
                    self.endpoints[node].forget(f)

    def step(self) -> None:
        """One tick: deliver what arrives now, then transmit what is due."""
        self.tick += 1
        while self.in_flight and self.in_flight[0][0] <= self.tick:
            _, _, slot, face, env = heapq.heappop(self.in_flight)
            node = self.node_at[slot]
            dispatch(
                self.endpoints[node],
                self.roles[node],
                node,
                face,
                env,
                lambda f, e, slot=slot: self.send(slot, f, e),
            )
        for node in range(self.n):
            for face, env in self.endpoints[node].due(self.tick, self.retry_every):
                self.send(self.slot_of[node], face, env)

    def settle(self, max_ticks: int = 800) -> None:
        for _ in range(max_ticks):
            if not any(ep.pending for ep in self.endpoints):
                return
            self.step()

    def assert_safe(self) -> None:
        assert self.violations == []
        for qid, got in self.replies.items():
            assert len(got) == 1, f"question {qid} got {len(got)} replies"
            assert got[0] in self.produced[qid], f"question {qid}: reply body nobody produced"

    def assert_live(self) -> None:
        """Every question still being asked was answered exactly once, and nothing is pending."""
        assert not any(ep.pending for ep in self.endpoints)
        assert self.current == {}, f"unanswered: {self.current}"


class Responder:
    """The role of every node: answers (qid, node, call number), sometimes not ready yet."""

    def __init__(self, world: World, node: int) -> None:
        self.world, self.node, self.calls = world, node, 0

    def on_tell(self, ctx, face, kind, body):
        self.world.violations.append(f"unexpected tell {body}")

    def on_question(self, ctx, face, kind, body):
        w = self.world
        (qid,) = body
        # Among nodes that stay put, the reply cache and the stale check mean no question, live,
        # replaced or answered, ever runs twice. (A node that moves forgets its cache.)
        if w.produced[qid] and not w.moved:
            w.violations.append(f"node {self.node} re-ran question {qid}, already answered")
        if w.ready_rng.random() < w.p_not_ready:
            return None
        self.calls += 1
        answer = (qid, self.node, self.calls)
        w.produced[qid].append(answer)
        return answer

    def on_reply(self, ctx, face, kind, body):
        w = self.world
        qid = body[0]
        if w.current.get((self.node, face, kind)) != qid:
            why = "closed" if qid in w.closed else "unknown"
            w.violations.append(f"node {self.node} got a reply to {why} question {qid}")
        else:
            del w.current[(self.node, face, kind)]
        w.replies[qid].append(body)


faults = {
    "seed": st.integers(0, 2**32 - 1),
    "p_drop": st.floats(0, 0.5),
    "p_dup": st.floats(0, 0.3),
    "max_delay": st.integers(0, 4),
}


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 5), retry_every=st.integers(1, 3), **faults)
def test_every_question_is_answered_once_and_run_once_through_a_lossy_channel(
    n: int, retry_every: int, seed: int, p_drop: float, p_dup: float, max_delay: int
) -> None:
    """With one question per (node, face, kind), each gets exactly one reply, the one produced."""
    w = World(n, seed, p_drop, p_dup, max_delay, retry_every=retry_every)
    asked = [
        w.ask(node, face, kind)
        for node in range(n)
        for face in w.faces_of(node)
        for kind in (PING, FLOOD)
    ]
    w.settle()
    w.assert_safe()
    w.assert_live()
    for qid in asked:
        assert len(w.produced[qid]) == 1, f"responder ran question {qid} more than once"
        assert w.replies[qid] == w.produced[qid]


def test_the_lossy_channel_really_drops_duplicates_and_reorders() -> None:
    """The fault model is not a no-op: over many sends it does all three things."""
    w = World(2, seed=1, p_drop=0.5, p_dup=0.3, max_delay=3)
    for i in range(400):
        w.send(0, 0, (TELL, 1, 0, (i,)))
    arrivals = [m[4][3][0] for m in sorted(w.in_flight)]
    assert 100 < len(set(arrivals)) < 300  # drops
    assert len(arrivals) > len(set(arrivals))  # duplicates
    assert arrivals != sorted(arrivals)  # reordering


KINDS = st.sampled_from([PING, FLOOD, STATUS])


class QuestionReplyMachine(RuleBasedStateMachine):
    """Random asks, re-asks, cancels, moves and ticks over a faulty channel."""

    @initialize(n=st.integers(2, 4), retry_every=st.integers(1, 3), mobile=st.booleans(), **faults)
    def setup(self, n, retry_every, mobile, seed, p_drop, p_dup, max_delay):
        # Half the runs keep the nodes still, where the reply cache must never re-run a
        # question still being asked; in the other half nodes swap places.
        self.w = World(n, seed, p_drop, p_dup, max_delay, retry_every=retry_every)
        self.mobile = mobile

    @rule(node=st.integers(0, 3), pick=st.integers(0, 1), kind=KINDS)
    def ask(self, node, pick, kind):
        node %= self.w.n
        faces = self.w.faces_of(node)
        self.w.ask(node, faces[pick % len(faces)], kind)

    @rule(
        asks=st.lists(
            st.tuples(st.integers(0, 3), st.integers(0, 1), KINDS),
            min_size=1,
            max_size=8,
        )
    )
    def ask_several(self, asks):
        for node, pick, kind in asks:
            self.ask(node, pick, kind)

    @rule(node=st.integers(0, 3), face=st.integers(0, 1), kind=KINDS)
    def cancel(self, node, face, kind):
        self.w.cancel(node % self.w.n, face, kind)

    @rule(node=st.integers(0, 3))
    def cancel_all(self, node):
        node %= self.w.n
        for key in [k for k in self.w.current if k[0] == node]:
            self.w.closed.add(self.w.current.pop(key))
        self.w.endpoints[node].cancel_all()

    @rule(a=st.integers(0, 3), b=st.integers(0, 3))
    @precondition(lambda self: self.mobile)
    def swap_places(self, a, b):
        # Questions outstanding on a face that now leads nowhere would wait forever; a role
        # would cancel them, so does the model.
        self.w.swap(a % self.w.n, b % self.w.n)
        for node, face, kind in list(self.w.current):
            if face not in self.w.faces_of(node):
                self.w.cancel(node, face, kind)

    @rule(ticks=st.integers(1, 6))
    def run(self, ticks):
        for _ in range(ticks):
            self.w.step()

    @invariant()
    def nothing_unsafe_happened(self):
        if hasattr(self, "w"):
            self.w.assert_safe()

    @invariant()
    def the_endpoints_agree_with_the_model_on_what_is_outstanding(self):
        if hasattr(self, "w"):
            for node, ep in enumerate(self.w.endpoints):
                mine = {(f, k) for (n, f, k) in self.w.current if n == node}
                assert ep.pending == bool(mine)
                assert all(ep.asking(f, k) for f, k in mine)

    def teardown(self):
        if hasattr(self, "w"):
            self.w.settle()
            self.w.assert_safe()
            self.w.assert_live()


QuestionReplyMachine.TestCase.settings = settings(
    max_examples=80, stateful_step_count=40, deadline=None
)
TestQuestionReplyStaysSafeAndLiveUnderRandomActionsAndFaults = QuestionReplyMachine.TestCase
