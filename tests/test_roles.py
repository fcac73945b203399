"""The Robomotion roles (SPEC 1): they know nothing global, their state is constant-size, and
each reaction is a pure function of a message or tick and a narrow context, tested here with a
fake context and no loop at all.
"""

from __future__ import annotations

import ast
import asyncio
import importlib
import pkgutil
from pathlib import Path

import pytest

import robomotion_actors.roles as roles_package
from protocols.messages import REPLY, question
from protocols.qr import Endpoint, dispatch
from robomotion_actors.physics import rules
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ
from robomotion_actors.physics.rules import NO_SURFACE, OCCUPIED, SLIDE
from robomotion_actors.roles import Free, LChild1, LChild2, LMain
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import cube
from robomotion_actors.runs.sim import Simulation
from robomotion_actors.runtime import Context
from robomotion_actors.runtime.actor import ABORTED, DENIED, MOVED

FRAME = (PX, PY, PZ)  # fwd, side, up: the frame of every L-group in the start cube


class FakeContext:
    """The narrow context, played by the test: what the module senses is set by hand, and what it
    does (ask, tell, cancel, move, become, stay awake) is written down."""

    def __init__(self, touching=(), blocked=None, changed=(), role=None, ground=True):
        self._touching = set(touching)
        self._ground = ground  # on the ground (its down face)? (default: the lowest level)
        self._blocked = dict(blocked or {})  # face -> reason; other faces: possible
        self._changed = set(changed)
        self._role = role
        self.asked: list[tuple] = []
        self.cancelled: list[tuple] = []
        self.told: list[tuple] = []
        self.sent: list[tuple] = []
        self.to_ctl: list[tuple] = []
        self.moves: list[tuple] = []
        self.became: list = []
        self.awake = False
        self.watching: int | None = None

    # messages
    def send(self, face, env):
        self.sent.append((face, env))

    def tell(self, face, kind, body=()):
        self.told.append((face, kind, tuple(body)))

    def ask(self, face, kind, body=()):
        self.asked.append((face, kind, tuple(body)))

    def cancel(self, face, kind):
        self.cancelled.append((face, kind))

    def to_controller(self, kind, body=()):
        self.to_ctl.append((kind, tuple(body)))

    def asking(self, face, kind):
        return any(a[:2] == (face, kind) for a in self.asked) and (face, kind) not in self.cancelled

    # sensing
    def touching(self, face):
        return face in self._touching

    def on_ground(self, face):
        return self._ground and face == NZ

    def contact_changed(self, face):
        return face in self._changed

    @property
    def changes(self):
        return sum(1 << f for f in self._changed)

    def watch(self, faces, gone=None):
        self.watching = faces

    def why_not(self, face, kind=SLIDE, b=None):
        if face in self._blocked:
            return self._blocked[face]
        if kind == SLIDE and face in self._touching:
            return OCCUPIED
        return None

    def can_move(self, face, kind=SLIDE, b=None):
        return self.why_not(face, kind, b) is None

    @property
    def requested(self):
        return bool(self.moves)

    # acting
    def move(self, face, kind=SLIDE, b=None):
        self.moves.append((face, kind))
        return None

    def become(self, role):
        self.became.append(role)

    def stay_awake(self):
        self.awake = True

    @property
    def role(self):
        return self._role


def test_the_fake_context_plays_the_whole_of_the_real_one():
    """The fake offers exactly the public surface of the runtime's Context, no more, no less."""

    def public(cls):
        return {name for name in dir(cls) if not name.startswith("_")}

    assert public(FakeContext) == public(Context)  # what it records lives on instances only


def asks_of(ctx: FakeContext, kind: int) -> list[int]:
    """The faces on which ``kind`` was asked, in order."""
    return [face for face, k, _ in ctx.asked if k == kind]


# -- the free module ----------------------------------------------------------------------------


def path_module(order: int = o.FORWARD) -> Free:
    return Free(*o.order(order, *FRAME))


def test_a_free_module_takes_the_order_it_is_given():
    """MOVE-DIRECTION sets the order and frame, is acknowledged, and earns a turn."""
    free = Free()
    ctx = FakeContext()
    assert free.on_question(ctx, NY, o.MOVE_DIRECTION, o.order(o.FORWARD, *FRAME)) == ()
    assert (free.order, free.fwd, free.side, free.up) == (o.FORWARD, PX, PY, PZ)
    assert ctx.awake


def test_a_free_module_with_a_forward_order_moves_forward_when_it_can():
    """In a full path space (L-children below and beside it), FORWARD slides along fwd."""
    free = path_module()
    ctx = FakeContext(touching={NZ, NY})
    free.on_tick(ctx)
    assert ctx.moves == [(PX, SLIDE)]
    assert ctx.awake


def test_a_free_module_blocked_by_a_module_sleeps():
    """Way blocked by a module ahead: no move, no turn asked; a contact change will wake it."""
    free = path_module()
    ctx = FakeContext(touching={NZ, NY, PX})
    free.on_tick(ctx)
    assert ctx.moves == [] and not ctx.awake
    assert free.watched() & 1 << PX  # the face whose change makes the move possible


def test_a_free_module_blocked_for_another_reason_looks_again():
    """No surface is not something a contact change announces: it asks for another turn."""
    free = path_module()
    ctx = FakeContext(touching={NZ, NY}, blocked={PX: NO_SURFACE})
    free.on_tick(ctx)
    assert ctx.moves == [] and ctx.awake


def test_a_free_module_fills_an_empty_l_child_place_first():
    """FORWARD with the place below empty: it drops into it rather than going on."""
    free = path_module()
    ctx = FakeContext(touching={NY})
    free.on_tick(ctx)
    assert ctx.moves == [(NZ, SLIDE)]


def test_a_free_module_without_an_order_does_nothing():
    """No order, no action."""
    ctx = FakeContext(touching={NZ, NY})
    Free().on_tick(ctx)
    assert ctx.moves == [] and ctx.asked == [] and not ctx.awake


def test_a_free_module_keeps_its_newest_order_when_an_older_one_arrives_late():
    """Through the question-reply layer: a reordered copy of a replaced order is not obeyed."""
    free, ep, ctx = Free(), Endpoint(1), FakeContext()
    replies = []
    newer = question(o.MOVE_DIRECTION, 501, o.order(o.FORWARD, *FRAME))
    older = question(o.MOVE_DIRECTION, 500, o.order(o.PUSH_ME, *FRAME))
    dispatch(ep, free, ctx, NY, newer, lambda face, env: replies.append(env))
    dispatch(ep, free, ctx, NY, older, lambda face, env: replies.append(env))
    assert free.order == o.FORWARD
    assert [(env[0], env[2]) for env in replies] == [(REPLY, 501)]  # the late copy is dropped


@pytest.mark.parametrize("how", [MOVED, DENIED, ABORTED])
def test_a_free_module_with_a_move_under_way_takes_no_l_group_place_until_its_outcome(how):
    """Asked to move (granted but slow, or not yet judged), it is leaving: INIT-LCHILD and
    INIT-LMAIN get no answer (the asker repeats), and it stays free; once the move's outcome
    has come, whatever it was, it takes the place it is asked to."""
    free = path_module()
    ctx = FakeContext(touching={NZ, NY})
    free.on_tick(ctx)
    assert ctx.moves == [(PX, SLIDE)]
    lchild = (o.LCHILD1, o.BACKEND, *FRAME, 1)
    lmain = (*FRAME, 0, 0)
    assert free.on_question(ctx, NZ, o.INIT_LCHILD, lchild) is None
    assert free.on_question(ctx, NX, o.INIT_LMAIN, lmain) is None
    assert ctx.became == []
    free.on_moved(ctx, how)
    assert free.on_question(ctx, NZ, o.INIT_LCHILD, lchild) == ()
    assert isinstance(ctx.became[-1], LChild1) and ctx.became[-1].status == o.BACKEND
    assert free.on_question(ctx, NX, o.INIT_LMAIN, lmain) == ()
    assert isinstance(ctx.became[-1], LMain)


def test_an_init_lchild_from_before_a_reversal_it_has_heard_of_makes_no_l_child():
    """A late copy of INIT-LCHILD, counting fewer reversals than the module has heard of (soak
    seed 11, run 52): a free module stays free and an L-child keeps its frame; neither answers
    (an L-main still in the old direction asks again once it has caught up)."""
    free = Free(o.GOTO, *FRAME, NY, 2)  # an order of the L-group ahead, after reversal 2
    ctx = FakeContext(touching={NY, PX})
    late = (o.LCHILD2, o.ALT_FRONT, NX, PY, PZ, 1)
    assert free.on_question(ctx, NY, o.INIT_LCHILD, late) is None
    assert ctx.became == []
    assert free.on_question(ctx, NY, o.INIT_LCHILD, (o.LCHILD2, o.BACKEND, *FRAME, 2)) == ()
    child = ctx.became[-1]
    assert isinstance(child, LChild2) and (child.status, child.rev) == (o.BACKEND, 2)
    before = child.state()
    assert child.on_question(FakeContext(touching={NY}), NY, o.INIT_LCHILD, late) is None
    assert child.state() == before


# -- the L-children -----------------------------------------------------------------------------


def test_l_child_1_of_a_middle_group_orders_the_module_arriving_in_its_path_space():
    """A module arrives on the path-space face: it is asked to go FORWARD in the group's frame."""
    child = LChild1(o.MIDDLE, *FRAME)
    child.on_tick(FakeContext())  # the first turn, with nobody in the path space
    ctx = FakeContext(touching={PY}, changed={PY})
    child.on_tick(ctx)
    assert (PY, o.MOVE_DIRECTION, o.order(o.FORWARD, *FRAME)) in ctx.asked


def test_l_child_1_stops_ordering_when_the_path_space_empties():
    """Nobody on the path-space face: the outstanding order is cancelled."""
    child = LChild1(o.MIDDLE, *FRAME)
    child.on_tick(FakeContext(touching={PY}))
    ctx = FakeContext(changed={PY})
    child.on_tick(ctx)
    assert (PY, o.MOVE_DIRECTION) in ctx.cancelled
    assert asks_of(ctx, o.MOVE_DIRECTION) == []


@pytest.mark.parametrize(
    ("status", "code"),
    [(o.TRUE_FRONT, o.PUSH_ME), (o.BACKEND, o.WAIT_PULL), (o.BACKEND_CLEAR, o.FORWARD_PULL)],
    ids=["true-frontend", "backend", "backend-clear"],
)
def test_l_child_1_gives_the_path_space_the_order_of_its_status(status, code):
    """Front: push me; back: wait to pull; cleared back: go forward pulling."""
    child = LChild1(status, *FRAME)
    ctx = FakeContext(touching={PY})
    child.on_tick(ctx)
    assert (PY, o.MOVE_DIRECTION, o.order(code, *FRAME)) in ctx.asked


def test_l_child_2_answers_ready_to_dis_by_what_is_behind_it():
    """Clear behind: 1; a module behind: 0."""
    child = LChild2(o.BACKEND, *FRAME)
    assert child.on_question(FakeContext(), NY, o.READY_TO_DIS, ()) == (1,)
    assert child.on_question(FakeContext(touching={NX}), NY, o.READY_TO_DIS, ()) == (0,)


def test_an_l_child_relays_dis_ready_outwards():
    """DIS-READY from the L-main goes on to the next L-group (L-child-1: upwards); the L-main
    hears the answer once the L-group above has given it."""
    child = LChild1(o.BACKEND, *FRAME)
    ctx = FakeContext(touching={NZ, PZ})
    assert child.on_question(ctx, NZ, o.DIS_READY, (0,)) is None
    assert asks_of(ctx, o.DIS_READY) == [PZ]
    child.on_reply(ctx, PZ, o.DIS_READY, (0,))
    assert child.on_question(ctx, NZ, o.DIS_READY, (0,)) == (0,)


# -- the L-main ---------------------------------------------------------------------------------


def test_an_l_main_at_the_back_checks_behind_l_child_2_itself_and_l_child_1_in_that_order():
    """READY-TO-DIS goes to L-child-2 first; only after its yes, and with nothing behind the
    L-main itself, does L-child-1 get asked."""
    flags = o.initial_flags(0)  # a lone tunnel: no neighbours to wait for
    main = LMain(*FRAME, o.BACKEND, flags, initialized=True)

    ctx = FakeContext(touching={PY, PZ})
    main.on_tick(ctx)
    assert asks_of(ctx, o.READY_TO_DIS) == [PY]  # behind L-child-2 first

    main.on_reply(ctx, PY, o.READY_TO_DIS, (0,))  # not clear: ask again, never L-child-1
    again = FakeContext(touching={PY, PZ})
    main.on_tick(again)
    assert asks_of(again, o.READY_TO_DIS) == [PY]

    main.on_reply(again, PY, o.READY_TO_DIS, (1,))
    busy_behind = FakeContext(touching={PY, PZ, NX})
    main.on_tick(busy_behind)
    assert asks_of(busy_behind, o.READY_TO_DIS) == []  # a module behind the L-main itself

    clear = FakeContext(touching={PY, PZ})
    main.on_tick(clear)
    assert asks_of(clear, o.READY_TO_DIS) == [PZ]  # and only now behind L-child-1


def test_an_l_main_at_the_back_sends_modules_behind_it_up():
    """A module behind a backend L-main is ordered to go behind L-child-1."""
    main = LMain(*FRAME, o.BACKEND, o.initial_flags(0), initialized=True)
    ctx = FakeContext(touching={PY, PZ, NX})
    main.on_tick(ctx)
    assert (NX, o.MOVE_DIRECTION, o.order(o.GOTO, *FRAME, PZ)) in ctx.asked


def test_an_l_main_initialises_both_children_when_it_starts_uninitialised():
    """INIT-LCHILD goes up (L-child-1) and sideways (L-child-2) with the group's frame."""
    main = LMain(*FRAME, o.ALT_FRONT, o.initial_flags(0))
    ctx = FakeContext()
    main.on_start(ctx)
    assert (PZ, o.INIT_LCHILD, (o.LCHILD1, o.ALT_FRONT, *FRAME, 0)) in ctx.asked
    assert (PY, o.INIT_LCHILD, (o.LCHILD2, o.ALT_FRONT, *FRAME, 0)) in ctx.asked


def test_a_middle_l_main_does_nothing_on_its_own():
    """In the middle of a tunnel the L-main only waits for messages."""
    main = LMain(*FRAME, o.MIDDLE, o.initial_flags(0), initialized=True)
    ctx = FakeContext(touching={PY, PZ, NX, PX})
    main.on_tick(ctx)
    assert ctx.asked == [] and ctx.moves == []


# -- no global state ----------------------------------------------------------------------------

ALLOWED_IMPORTS = {
    "__future__",
    "physics.lattice",
    "physics.rules",
    "runtime.actor",
    "orders",
    "free",
    "lchild",
    "lmain",
    "turn",
}


def role_modules():
    for info in pkgutil.iter_modules(roles_package.__path__):
        yield importlib.import_module(f"{roles_package.__name__}.{info.name}")


def test_role_modules_import_only_geometry_rule_names_the_actor_base_and_the_protocol():
    """No role module imports the world, the authority, the runtime or the transport."""
    modules = list(role_modules())
    assert {m.__name__.rsplit(".", 1)[1] for m in modules} >= {"free", "lchild", "lmain", "orders"}
    for module in modules:
        # (The source beside the module: a compiled one has no source of its own to inspect.)
        source = Path(module.__file__).with_name(module.__name__.rsplit(".", 1)[1] + ".py")
        tree = ast.parse(source.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                name = node.module or ""
                if node.level == 0:
                    assert name == "__future__" or name.split(".")[0] == "protocols", (
                        module.__name__,
                        name,
                    )
                else:
                    targets = [name] if name else [alias.name for alias in node.names]
                    for target in targets:
                        assert target in ALLOWED_IMPORTS, (module.__name__, target)
                    if name == "physics.rules":  # names of kinds and reasons, no rule logic
                        for alias in node.names:
                            assert isinstance(getattr(rules, alias.name), str), alias.name
            elif isinstance(node, ast.Import):
                pytest.fail(f"{module.__name__} imports {[a.name for a in node.names]}")


def test_role_modules_hold_nothing_of_the_world_in_their_globals():
    """Nothing in a role module's namespace is a world, an authority, a runtime or a transport."""
    from robomotion_actors.physics.authority import Authority
    from robomotion_actors.physics.world import World
    from robomotion_actors.runtime.base import Runtime
    from robomotion_actors.transport import Transport

    forbidden = (World, Authority, Runtime, Transport)
    for module in role_modules():
        for name, value in vars(module).items():
            assert not isinstance(value, forbidden), (module.__name__, name)
            assert not (isinstance(value, type) and issubclass(value, forbidden)), name


def measure(side: int, steps: int) -> dict[str, int]:
    """Largest role state, question table, reply table and mailbox seen over a run of a cube."""
    largest = {"state": 0, "asking": 0, "answered": 0, "mail": 0, "non_int": 0}
    sim_box: list = []

    def sample(t, distance):
        for m in sim_box[0].runtime.modules:
            state = m.role.state()
            largest["state"] = max(largest["state"], len(state))
            largest["non_int"] += sum(not isinstance(v, int) for v in state)
            ep = m.ep
            if ep is not None:
                largest["asking"] = max(largest["asking"], len(ep._out or ()))
                largest["answered"] = max(largest["answered"], len(ep._answered or ()))
            largest["mail"] = max(largest["mail"], m.waiting())

    sim = Simulation(cube(side), goal=side - 1, seed=1, max_steps=steps, progress=sample)
    sim_box.append(sim)
    asyncio.run(sim.run())
    return largest


def test_a_modules_state_has_the_same_bound_in_a_cube_of_4_and_of_10():
    """Role state, endpoint tables and mailboxes stay as small in 1000 modules as in 64."""
    small = measure(4, 60)
    large = measure(10, 60)
    assert small["non_int"] == large["non_int"] == 0  # flat tuples of ints
    for key in ("state", "asking", "answered"):
        assert large[key] <= max(small[key], 1) + 1, key
    # An L-child relaying between L-groups on every side (none in a cube of 4 has them all)
    # may hold their one-way hints beside the questions: two letters more at most.
    assert large["mail"] <= max(small["mail"], 1) + 2
    assert large["state"] <= 10  # an L-child: status, frame, answers, dirty, relaying, reversals
    assert large["asking"] <= 6 and large["answered"] <= 12


def test_an_l_childs_state_is_its_whole_state():
    """``state()`` is the role's whole state: an L-child's status and frame are in it."""
    child = LChild1(o.BACKEND, *FRAME)
    assert len(child.state()) == 10  # status, frame, path answer, dirty, relaying, count
    assert o.BACKEND in child.state()
