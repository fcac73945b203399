"""A module's mailbox: its first waiting message is held in the module itself
(``mail_face``, ``mail_env``), the later ones in a list; together they are one
mailbox, read oldest first, bounded by ``mailbox_capacity``, emptied by a move."""

from __future__ import annotations

from robomotion_actors.physics.lattice import NX, PX, PY
from robomotion_actors.physics.world import World
from robomotion_actors.runtime import MODELS, MOVED, Role
from robomotion_actors.runtime.serial import SerialRuntime
from robomotion_actors.transport import Faults

TELL = 0


class Tells(Role):
    """Tells kinds 1, 2, 3 (body: the kind) on its -x face at the start."""

    name = "tells"

    def on_start(self, ctx):
        for kind in (1, 2, 3):
            ctx.tell(NX, kind, (kind,))


class Reads(Role):
    """Records what it is told; moves along +y on being told ``move_on``."""

    name = "reads"

    def __init__(self, move_on: int = 0):
        self.read: list[tuple[int, int, tuple]] = []
        self.move_on = move_on

    def on_tell(self, ctx, face, kind, body):
        self.read.append((face, kind, tuple(body)))
        if kind == self.move_on:
            ctx.move(PY)


def envelope(kind: int) -> tuple:
    return (TELL, kind, 0, (kind,))


def test_the_mailbox_holds_its_messages_in_order_up_to_its_capacity():
    rt = SerialRuntime(
        World([(0, 0, 0), (1, 0, 0)]), [Reads(), Reads()], faults=Faults(mailbox_capacity=2)
    )
    m = rt.modules[0]
    assert m.waiting() == 0
    assert rt._land(m, PX, envelope(1)) and m.waiting() == 1
    assert m.mail_env == envelope(1) and m.mail is None  # the first: no list
    assert rt._land(m, NX, envelope(2)) and m.waiting() == 2
    assert not rt._land(m, PX, envelope(3))  # full: the first counts
    assert (m.waiting(), rt.overflow, rt.dropped, rt.delivered) == (2, 1, 1, 2)
    rt.turn(m)
    assert m.role.read == [(PX, 1, (1,)), (NX, 2, (2,))]
    assert m.waiting() == 0 and m.mail_env is None and m.mail is None
    assert rt._land(m, PX, envelope(4)) and m.waiting() == 1  # room again


def test_a_move_empties_the_mailbox_and_counts_what_waited_as_stale():
    rt = SerialRuntime(World([(0, 0, 0), (1, 0, 0)]), [Reads(), Reads()])
    m = rt.modules[0]
    for kind in (1, 2, 3):
        rt._land(m, PX, envelope(kind))
    assert m.waiting() == 3
    rt._notify(m.id, MOVED)
    assert (m.waiting(), rt.stale) == (0, 3)
    rt._land(m, PX, envelope(4))  # what comes after the move is kept
    rt.turn(m)
    assert m.role.read == [(PX, 4, (4,))]


async def test_every_model_reads_every_message_in_the_order_it_arrived(model):
    """In the order sent, but in the asynchronous model, whose latencies reorder them."""
    reader = Reads()
    rt = MODELS[model](World([(0, 0, 0), (1, 0, 0)]), [reader, Tells()], seed=3)
    rt.start()
    for _ in range(12):
        await rt.advance()
    sent = [(PX, 1, (1,)), (PX, 2, (2,)), (PX, 3, (3,))]
    assert (sorted(reader.read) if model == "asynchronous" else reader.read) == sent


async def test_a_move_while_reading_ends_the_reading_in_the_serial_model():
    """What was still waiting was meant for the place the module left."""
    reader = Reads(move_on=1)
    rt = SerialRuntime(World([(0, 0, 0), (1, 0, 0)]), [reader, Tells()], seed=3)
    rt.start()
    for _ in range(4):
        await rt.advance()
    assert rt.world.position(0) == (0, 1, 0)
    assert reader.read == [(PX, 1, (1,))]
    assert rt.stale >= 2
