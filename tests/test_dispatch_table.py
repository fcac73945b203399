"""The runtime's own question-reply dispatch (``Runtime._read``, inlined there for speed)
and ``protocols.qr.dispatch`` (the wall-clock service's) are two copies of one rule:
one table of cases, run through both, must give the same role calls and the same
replies sent."""

from __future__ import annotations

import pytest

from protocols.qr import QUESTION, REPLY, TELL, Endpoint, dispatch
from robomotion_actors.physics.lattice import PX
from robomotion_actors.physics.world import World
from robomotion_actors.runtime import Role
from robomotion_actors.runtime.serial import SerialRuntime


class Recorder(Role):
    """Records every call; answers a question of an even kind with (kind, *body), an odd
    kind with nothing (no reply)."""

    name = "recorder"

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def on_tell(self, ctx, face, kind, body):
        self.calls.append(("tell", face, kind, tuple(body)))

    def on_question(self, ctx, face, kind, body):
        self.calls.append(("question", face, kind, tuple(body)))
        return (kind, *body) if kind % 2 == 0 else None

    def on_reply(self, ctx, face, kind, body):
        self.calls.append(("reply", face, kind, tuple(body)))


class Quiet(Role):
    name = "quiet"


# A case: steps, each ("ask", kind, body) (module 0 asks on +x), ("tell", kind, body),
# ("question", kind, corr, body) (a question arrives on +x), or ("reply", kind, offset, body)
# (a reply to module 0's outstanding question of ``kind``, its corr shifted by ``offset``:
# 0 is the right one; with none outstanding, corr 1 + offset).
CASES = {
    "a tell": [("tell", 3, (1, 2))],
    "a question answered": [("question", 4, 17, (5,))],
    "a question the role does not answer": [("question", 5, 17, (5,))],
    "the same question twice: the role once, the reply twice": [
        ("question", 4, 17, (5,)),
        ("question", 4, 17, (5,)),
    ],
    "a newer question, then a late copy of the older one (dropped)": [
        ("question", 4, 20, (1,)),
        ("question", 4, 21, (2,)),
        ("question", 4, 20, (1,)),
    ],
    "a copy far older than the window is a new question": [
        ("question", 4, 5000, (1,)),
        ("question", 4, 2000, (2,)),
    ],
    "questions of two kinds do not replace each other": [
        ("question", 4, 20, (1,)),
        ("question", 6, 19, (2,)),
        ("question", 4, 20, (1,)),
        ("question", 6, 19, (2,)),
    ],
    "an unanswered question is asked again and answered then": [
        ("question", 5, 30, ()),
        ("question", 5, 30, ()),
    ],
    "a reply to the outstanding question, once": [
        ("ask", 7, (1,)),
        ("reply", 7, 0, (9,)),
        ("reply", 7, 0, (9,)),
    ],
    "a reply with another corr is dropped": [
        ("ask", 7, (1,)),
        ("reply", 7, -1, (9,)),
        ("reply", 7, 1, (9,)),
        ("reply", 7, 0, (8,)),
    ],
    "a reply to a question replaced by a newer one is dropped": [
        ("ask", 7, (1,)),
        ("ask", 7, (2,)),
        ("reply", 7, -1, (9,)),
        ("reply", 7, 0, (8,)),
    ],
    "a reply of another kind than asked is dropped": [
        ("ask", 7, (1,)),
        ("reply", 9, 0, (9,)),
        ("reply", 7, 0, (8,)),
    ],
    "a reply with nothing asked is dropped": [("reply", 7, 0, (9,))],
    "tells, questions and replies interleaved": [
        ("ask", 8, ()),
        ("tell", 1, ()),
        ("question", 2, 40, (3,)),
        ("reply", 8, 0, (4,)),
        ("question", 2, 40, (3,)),
        ("tell", 1, (5,)),
    ],
}


def envelope(step: tuple, ep: Endpoint) -> tuple | None:
    what = step[0]
    if what == "tell":
        return (TELL, step[1], 0, step[2])
    if what == "question":
        return (QUESTION, step[1], step[2], step[3])
    if what == "reply":
        asked = ep.outstanding(PX, step[1])
        corr = (asked[2] if asked is not None else 1) + step[2]
        return (REPLY, step[1], corr, step[3])
    return None


def through_dispatch(steps: list[tuple]) -> tuple[list, list]:
    role = Recorder()
    ep = Endpoint(0)
    sent: list[tuple] = []
    for step in steps:
        if step[0] == "ask":
            ep.ask(PX, step[1], step[2])
            continue
        dispatch(ep, role, None, PX, envelope(step, ep), lambda face, env: sent.append(env))
    return role.calls, sent


def through_runtime(steps: list[tuple]) -> tuple[list, list]:
    role = Recorder()
    rt = SerialRuntime(World([(0, 0, 0), (1, 0, 0)]), [role, Quiet()])
    m, other = rt.modules
    ep = rt.endpoint(m)
    sent: list[tuple] = []
    for step in steps:
        if step[0] == "ask":
            ep.ask(PX, step[1], step[2])
            continue
        assert rt._land(m, PX, envelope(step, ep))
        rt.turn(m)
        # What module 0 sent on +x landed in module 1's mailbox: read it and empty it.  The
        # replies are the dispatch's; its outstanding questions, sent again in its turn, are not.
        if other.mail_env is not None:
            mail = other.mail or []
            got = [other.mail_env, *(mail[i + 1] for i in range(0, len(mail), 2))]
            sent.extend(env for env in got if env[0] == REPLY)
        other.mail_env = None
        other.mail = None
    return role.calls, sent


@pytest.mark.parametrize("case", list(CASES))
def test_the_runtime_and_protocols_dispatch_agree(case):
    steps = CASES[case]
    calls, sent = through_dispatch(steps)
    assert through_runtime(steps) == (calls, sent)
    assert all(env[0] == REPLY for env in sent)
    assert calls or case.endswith("dropped")  # every case but the drops reaches the role


def test_the_table_sees_each_rule():
    """The cases above do what their names say, read through the protocol's dispatch."""
    calls, sent = through_dispatch(CASES["the same question twice: the role once, the reply twice"])
    assert len(calls) == 1 and sent == [(REPLY, 4, 17, (4, 5))] * 2
    calls, sent = through_dispatch(
        CASES["a newer question, then a late copy of the older one (dropped)"]
    )
    assert [c[3] for c in calls] == [(1,), (2,)] and len(sent) == 2
    calls, _ = through_dispatch(CASES["a copy far older than the window is a new question"])
    assert len(calls) == 2
    calls, sent = through_dispatch(CASES["a reply to the outstanding question, once"])
    assert calls == [("reply", PX, 7, (9,))] and sent == []
    calls, _ = through_dispatch(CASES["a reply with another corr is dropped"])
    assert calls == [("reply", PX, 7, (8,))]
    calls, _ = through_dispatch(CASES["a reply to a question replaced by a newer one is dropped"])
    assert calls == [("reply", PX, 7, (8,))]
    calls, _ = through_dispatch(CASES["a reply of another kind than asked is dropped"])
    assert calls == [("reply", PX, 7, (8,))]
    assert through_dispatch(CASES["a reply with nothing asked is dropped"]) == ([], [])
    calls, sent = through_dispatch(CASES["an unanswered question is asked again and answered then"])
    assert len(calls) == 2 and sent == []
