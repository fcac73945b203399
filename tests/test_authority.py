"""The lattice authority: the move rules plus the per-step, delay and reservation rules (SPEC 2),
its counters, and a stateful test against an independent reference written here with tuples.
"""

from __future__ import annotations

from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from robomotion_actors.physics.authority import (
    ABORTED,
    ALREADY_MOVED,
    BUSY,
    PARTNER_BUSY,
    RESERVED,
    Authority,
    Move,
)
from robomotion_actors.physics.lattice import FACES, NX, NY, NZ, PX, PY, PZ, VECTORS, pack, unpack
from robomotion_actors.physics.rules import (
    CONVEX,
    CONVEX_DISABLED,
    KINDS,
    NO_SURFACE,
    NOTHING_TO_PUSH,
    OCCUPIED,
    PULL,
    PUSH,
    SLIDE,
)
from robomotion_actors.physics.world import World

Cell = tuple[int, int, int]

# -- an independent reading of SPEC 2, on plain tuples ------------------------------------------


def add(a: Cell, b: Cell) -> Cell:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def neg(a: Cell) -> Cell:
    return (-a[0], -a[1], -a[2])


UNITS: list[Cell] = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]


def perpendicular(d: Cell) -> list[Cell]:
    return [e for e in UNITS if e[0] * d[0] + e[1] * d[1] + e[2] * d[2] == 0]


def surface(occ: dict[Cell, int], c: Cell, d: Cell) -> bool:
    """Two modules at c + e and c + d + e for some e perpendicular to d, or the ground."""
    if any(add(c, e) in occ and add(add(c, d), e) in occ for e in perpendicular(d)):
        return True
    return d[2] == 0 and c[2] == 0


def spec_allows(occ: dict[Cell, int], c: Cell, d: Cell, kind: str, b: Cell | None) -> bool:
    """SPEC 2, read literally: may the module in ``c`` make this move (occupancy only)?"""
    t = add(c, d)
    if kind == CONVEX:
        if b is None or b not in perpendicular(d):
            return False
        corner, target = add(c, b), add(t, b)
        above_ground = corner[2] >= 0 and target[2] >= 0
        return t in occ and corner not in occ and target not in occ and above_ground
    if t[2] < 0:
        return False
    if kind == SLIDE:
        ok = t not in occ
    elif kind == PUSH:
        beyond = add(t, d)
        ok = t in occ and beyond not in occ and beyond[2] >= 0
    elif kind == PULL:
        ok = t not in occ and add(c, neg(d)) in occ
    else:
        return False
    return ok and surface(occ, c, d)


def movement(
    occ: dict[Cell, int], c: Cell, d: Cell, kind: str, b: Cell | None
) -> list[tuple[int, Cell, Cell]]:
    """Who goes where in this (legal) move: ``[(module, from, to), ...]``, mover first."""
    m = occ[c]
    t = add(c, d)
    if kind == CONVEX:
        return [(m, c, add(t, b))]  # type: ignore[arg-type]
    if kind == PUSH:
        return [(m, c, t), (occ[t], t, add(t, d))]
    if kind == PULL:
        behind = add(c, neg(d))
        return [(m, c, t), (occ[behind], behind, c)]
    return [(m, c, t)]


def apply(occ: dict[Cell, int], pos: dict[int, Cell], moves: list[tuple[int, Cell, Cell]]) -> None:
    for _, src, _ in moves:
        del occ[src]
    for m, _, dst in moves:
        occ[dst] = m
        pos[m] = dst


# -- small worlds -------------------------------------------------------------------------------


def authority(*cells: Cell, convex: bool = False) -> Authority:
    """An authority over modules 0, 1, ... in the given cells, at step 1."""
    a = Authority(World(cells), convex_transitions=convex)
    a.begin_step(1)
    return a


def where(a: Authority) -> list[Cell]:
    return [a.world.position(i) for i in range(a.world.n)]


def next_step(a: Authority) -> None:
    a.end_step(a.step)
    a.begin_step(a.step + 1)


# -- the rules through the authority ------------------------------------------------------------


def test_a_granted_slide_is_applied_at_once_and_recorded():
    """A slide on the ground moves the module now, and the step's move list says so."""
    a = authority((0, 0, 0))
    assert a.request(0, PX) is None
    assert where(a) == [(1, 0, 0)]
    assert a.moves == [Move(0, pack(0, 0, 0), pack(1, 0, 0), SLIDE, -1)]
    assert a.take_changed() == {pack(0, 0, 0), pack(1, 0, 0)}
    assert a.take_changed() == set()


def test_a_denied_move_changes_nothing_and_says_why():
    """The authority answers with the reason of SPEC 2 and leaves the world as it was."""
    a = authority((0, 0, 1), (0, 0, 0))
    assert a.request(0, PX) == NO_SURFACE
    assert a.request(1, PZ) == OCCUPIED
    assert where(a) == [(0, 0, 1), (0, 0, 0)]
    assert a.moves == [] and a.granted == 0


def test_a_push_moves_both_modules_by_one_cell():
    """The pusher takes the pushed module's cell; the pushed module goes one further."""
    a = authority((0, 0, 0), (1, 0, 0))
    assert a.request(0, PX, PUSH) is None
    assert where(a) == [(1, 0, 0), (2, 0, 0)]
    assert a.moves == [Move(0, pack(0, 0, 0), pack(1, 0, 0), PUSH, 1)]


def test_a_pull_brings_the_module_behind_along():
    """The puller moves on; the pulled module takes the puller's old cell."""
    a = authority((1, 0, 0), (0, 0, 0))
    assert a.request(0, PX, PULL) is None
    assert where(a) == [(2, 0, 0), (1, 0, 0)]
    assert a.moves == [Move(0, pack(1, 0, 0), pack(2, 0, 0), PULL, 1)]


def test_convex_transitions_are_denied_unless_the_option_is_on():
    """Robomotion never turns a corner: a convex move needs ``convex_transitions``."""
    cells = ((0, 0, 1), (0, 0, 0))
    assert authority(*cells).request(0, NZ, CONVEX, PX) == CONVEX_DISABLED
    a = authority(*cells, convex=True)
    assert a.request(0, NZ, CONVEX, PX) is None
    assert where(a) == [(1, 0, 0), (0, 0, 0)]
    assert a.moves[0].kind == CONVEX


def test_with_the_option_on_a_convex_move_still_obeys_its_rule():
    """Pivot present, corner empty and target empty: each missing one is a denial."""
    assert authority((0, 0, 1), convex=True).request(0, NZ, CONVEX, PX) is not None
    blocked = authority((0, 0, 1), (0, 0, 0), (1, 0, 1), convex=True)
    assert blocked.request(0, NZ, CONVEX, PX) is not None
    full = authority((0, 0, 1), (0, 0, 0), (1, 0, 0), convex=True)
    assert full.request(0, NZ, CONVEX, PX) is not None


def test_touching_senses_the_six_faces():
    """``touching`` tells which faces of a module touch another module."""
    a = authority((0, 0, 0), (1, 0, 0), (0, 0, 1))
    assert [a.touching(0, f) for f in FACES] == [True, False, False, False, True, False]


# -- one move per module per step ---------------------------------------------------------------


def test_a_module_that_moved_may_not_move_again_in_the_same_step():
    """The second request of a mover in one step is denied; in the next step it may move."""
    a = authority((0, 0, 0))
    assert a.request(0, PX) is None
    assert a.request(0, PX) == ALREADY_MOVED
    assert a.check(0, PX) == ALREADY_MOVED
    next_step(a)
    assert a.request(0, PX) is None


def test_a_pushed_module_has_had_its_move_this_step():
    """Being pushed is taking part in a move: the pushed module may not move itself."""
    a = authority((0, 0, 0), (1, 0, 0))
    assert a.request(0, PX, PUSH) is None
    assert a.request(1, PX) == ALREADY_MOVED


def test_a_pulled_module_has_had_its_move_this_step():
    """Being pulled is taking part in a move too."""
    a = authority((1, 0, 0), (0, 0, 0))
    assert a.request(0, PX, PULL) is None
    assert a.request(1, NX) == ALREADY_MOVED


def test_a_module_that_moved_may_not_be_pushed_in_the_same_step():
    """A push whose partner already moved this step is denied: the partner is busy."""
    a = authority((0, 0, 0), (2, 0, 0))
    assert a.request(1, NX) is None  # module 1 arrives at (1, 0, 0)
    assert a.request(0, PX, PUSH) == PARTNER_BUSY
    assert where(a) == [(0, 0, 0), (1, 0, 0)]


def test_a_module_that_moved_may_not_be_pulled_in_the_same_step():
    """A pull whose partner already moved this step is denied."""
    a = authority((2, 0, 0), (0, 0, 0))
    assert a.request(1, PX) is None  # module 1 arrives at (1, 0, 0), behind module 0
    assert a.request(0, PX, PULL) == PARTNER_BUSY


def test_a_module_may_not_carry_two_others():
    """One pushed ahead or one pulled behind, never both: a push of a pair is blocked."""
    a = authority((0, 0, 0), (1, 0, 0), (2, 0, 0))
    assert a.request(0, PX, PUSH) is not None
    assert where(a) == [(0, 0, 0), (1, 0, 0), (2, 0, 0)]


# -- delayed moves ------------------------------------------------------------------------------


def test_a_delayed_move_is_applied_at_the_end_of_its_due_step():
    """Granted at step 1 with duration 3, a slide happens when step 3 ends, not before."""
    a = authority((0, 0, 0))
    assert a.request(0, PX, duration=3) is None
    assert a.in_flight == 1
    for _ in range(2):
        next_step(a)
        assert where(a) == [(0, 0, 0)]
    assert a.step == 3
    a.end_step(3)
    assert where(a) == [(1, 0, 0)]
    assert a.moves == [Move(0, pack(0, 0, 0), pack(1, 0, 0), SLIDE, -1)]
    assert a.in_flight == 0


def test_a_deferred_move_of_one_step_happens_when_the_step_ends():
    """``deferred`` holds even a one-step move until the end of the current step."""
    a = authority((0, 0, 0))
    assert a.request(0, PX, deferred=True) is None
    assert where(a) == [(0, 0, 0)]
    assert a.request(0, PX) == BUSY
    a.end_step(1)
    assert where(a) == [(1, 0, 0)]


def test_the_target_of_a_delayed_move_is_reserved_meanwhile():
    """Until the move completes, every other move into its target is denied as reserved."""
    a = authority((0, 0, 0), (2, 0, 0), (1, 1, 0), (3, 0, 0))
    assert a.request(0, PX, duration=2) is None  # reserves (1, 0, 0)
    assert a.request(1, NX) == RESERVED
    assert a.request(2, NY) == RESERVED
    assert a.request(3, NX, PUSH) == RESERVED  # would push module 1 into (1, 0, 0)
    next_step(a)
    assert a.request(1, NX) == RESERVED
    a.end_step(2)
    assert where(a)[0] == (1, 0, 0)
    a.begin_step(3)
    assert a.request(1, NX) == OCCUPIED


def test_a_module_in_a_delayed_move_is_busy():
    """A module under way may neither move again nor be pushed or pulled."""
    a = authority((1, 0, 0), (0, 0, 0), (3, 0, 0))
    assert a.request(0, PY, duration=3) is None
    assert a.request(0, NY) == BUSY
    next_step(a)
    assert a.request(0, PX) == BUSY
    assert a.request(1, PX, PUSH) == PARTNER_BUSY
    assert a.request(2, NX) is None  # module 2 arrives at (2, 0, 0), in front of module 0
    next_step(a)
    assert a.request(2, PX, PULL) == PARTNER_BUSY


def test_the_partner_of_a_delayed_push_is_busy_and_its_target_reserved():
    """A push under way holds both modules and reserves the cell the pushed one goes to."""
    a = authority((0, 0, 0), (1, 0, 0), (3, 0, 0))
    assert a.request(0, PX, PUSH, duration=2) is None
    assert a.request(1, PX) == BUSY
    assert a.request(2, NX) == RESERVED  # (2, 0, 0) is where module 1 will go
    next_step(a)
    a.end_step(2)
    assert where(a) == [(1, 0, 0), (2, 0, 0), (3, 0, 0)]
    assert a.actuations == 2


def test_a_delayed_move_no_longer_legal_on_completion_is_aborted_whole():
    """The surface of a delayed slide leaves; on completion the move is aborted, not half-made."""
    a = authority((0, 0, 1), (0, 0, 0), (1, 0, 0))
    aborted = []
    a.on_abort = aborted.append
    assert a.request(0, PX, duration=2) is None  # on the surface (0,0,0)-(1,0,0)
    next_step(a)
    assert a.request(2, PX) is None  # the surface breaks
    a.end_step(2)
    assert where(a) == [(0, 0, 1), (0, 0, 0), (2, 0, 0)]
    assert a.aborted == 1 and a.denied[ABORTED] == 1 and aborted == [0]
    assert [m.mid for m in a.moves] == [2]
    a.begin_step(3)
    assert a.check(0, NX) != BUSY  # no longer under way


def test_an_aborted_push_moves_neither_module():
    """Never partly: when a delayed push fails, pusher and pushed both stay where they were."""
    a = authority((0, 0, 1), (1, 0, 1), (0, 0, 0), (1, 0, 0))
    assert a.request(0, PX, PUSH, duration=2) is None
    next_step(a)
    assert a.request(3, PY) is None  # the pusher's surface (0,0,0)-(1,0,0) breaks
    a.end_step(2)
    assert where(a)[:2] == [(0, 0, 1), (1, 0, 1)]
    assert a.aborted == 1 and a.actuations == 1
    a.begin_step(3)
    assert a.check(1, NX) != BUSY


def test_two_delayed_moves_due_together_complete_in_request_order():
    """The earlier granted one completes first, and may spoil the later one."""
    a = authority((0, 0, 0), (2, 0, 0))
    assert a.request(0, PX, duration=2) is None  # into (1, 0, 0)
    assert a.request(1, PX, duration=2) is None  # into (3, 0, 0)
    next_step(a)
    a.end_step(2)
    assert [m.mid for m in a.moves] == [0, 1]
    assert where(a) == [(1, 0, 0), (3, 0, 0)]


def test_in_flight_counts_a_delayed_push_as_one_move():
    """``in_flight`` is the number of granted moves still under way, not of busy modules."""
    a = authority((0, 0, 0), (1, 0, 0))
    assert a.request(0, PX, PUSH, duration=2) is None
    assert a.in_flight == 1


# -- counting -----------------------------------------------------------------------------------


def test_actuations_count_two_for_a_push_or_pull_and_one_otherwise():
    """Slide 1, push 2, pull 2, convex 1; ``kinds`` counts the moves by kind."""
    a = authority((0, 0, 0), (1, 0, 0), (5, 0, 0), (4, 0, 0), (9, 0, 1), (9, 0, 0), convex=True)
    assert a.request(0, PX, PUSH) is None
    assert a.request(2, PX, PULL) is None
    assert a.request(4, NZ, CONVEX, PX) is None
    next_step(a)
    assert a.request(0, NX) is None
    assert a.actuations == 2 + 2 + 1 + 1
    assert a.kinds == Counter({PUSH: 1, PULL: 1, CONVEX: 1, SLIDE: 1})
    assert a.granted == 4


def test_denials_are_counted_by_reason():
    """``denied`` is a Counter keyed by the reason string the requester got."""
    a = authority((0, 0, 1), (0, 0, 0), (5, 0, 0))
    reasons = [
        a.request(0, PX),  # no surface
        a.request(0, PX),
        a.request(1, PZ),  # occupied
        a.request(2, PX, PUSH),  # nothing to push
        a.request(2, NX, CONVEX, PY),  # convex disabled
    ]
    assert a.request(2, PX) is None
    assert a.request(2, PX) == ALREADY_MOVED
    assert a.denied == Counter(reasons + [ALREADY_MOVED])
    assert a.denied[NO_SURFACE] == 2 and a.denied[NOTHING_TO_PUSH] == 1
    assert a.granted == 1


def test_checking_is_free_and_counts_nothing():
    """``check`` answers like ``request`` would, without counting or moving."""
    a = authority((0, 0, 0), (0, 0, 1))
    assert a.check(1, PX) == NO_SURFACE
    assert a.check(0, PX) is None
    assert a.granted == 0 and not a.denied and where(a) == [(0, 0, 0), (0, 0, 1)]


# -- the rules, against the reference -----------------------------------------------------------

SMALL_CELLS = st.tuples(st.integers(0, 2), st.integers(0, 2), st.integers(0, 2))
LOW_CELLS = st.tuples(st.integers(0, 3), st.integers(0, 2), st.integers(0, 1))


@settings(max_examples=150, deadline=None)
@given(st.sets(SMALL_CELLS, min_size=1, max_size=12))
def test_the_authority_agrees_with_an_independent_reading_of_spec_2(cells):
    """On any small configuration, every module's every move is legal exactly when SPEC 2 says."""
    cells = sorted(cells)
    a = authority(*cells, convex=True)
    occ = {c: i for i, c in enumerate(cells)}
    for mid, c in enumerate(cells):
        for f in FACES:
            for kind in (SLIDE, PUSH, PULL):
                assert (a.check(mid, f, kind) is None) == spec_allows(
                    occ, c, VECTORS[f], kind, None
                ), (c, f, kind)
            for g in FACES:
                assert (a.check(mid, f, CONVEX, g) is None) == spec_allows(
                    occ, c, VECTORS[f], CONVEX, VECTORS[g]
                ), (c, f, g)


class AuthorityMachine(RuleBasedStateMachine):
    """Random requests (immediate, deferred and delayed) on a small random configuration.

    The model keeps its own tuple world, per-step bookkeeping, busy modules, reservations and
    pending moves, and predicts every grant, denial, application and abort.
    """

    @initialize(cells=st.sets(LOW_CELLS, min_size=3, max_size=10))
    def build(self, cells):
        cells = sorted(cells)
        self.n = len(cells)
        self.a = Authority(World(cells), convex_transitions=True)
        self.applied: list[Move] = []
        self.a.on_move = self.applied.append
        self.t = 1
        self.a.begin_step(1)
        self.occ = {c: i for i, c in enumerate(cells)}
        self.pos = dict(enumerate(cells))
        self.moved_at: dict[int, int] = {}
        self.busy: dict[int, tuple] = {}
        self.reserved: set[Cell] = set()
        self.due: dict[int, list[tuple]] = {}
        self.expected: list[tuple[int, Cell, Cell, str, int]] = []
        self.granted = self.denied = self.aborted = self.actuations = 0
        self.kinds: Counter[str] = Counter()

    # -- the model --------------------------------------------------------------------------
    def predict(self, mid: int, face: int, kind: str, b: int | None) -> bool:
        if self.moved_at.get(mid) == self.t or mid in self.busy:
            return False
        c = self.pos[mid]
        bv = None if b is None else VECTORS[b]
        if not spec_allows(self.occ, c, VECTORS[face], kind, bv):
            return False
        moves = movement(self.occ, c, VECTORS[face], kind, bv)
        for m, _, dst in moves:
            if dst in self.reserved:
                return False
            if m != mid and (self.moved_at.get(m) == self.t or m in self.busy):
                return False
        return True

    def model_apply(self, mid: int, face: int, kind: str, b: int | None) -> None:
        c = self.pos[mid]
        bv = None if b is None else VECTORS[b]
        moves = movement(self.occ, c, VECTORS[face], kind, bv)
        apply(self.occ, self.pos, moves)
        for m, _, _ in moves:
            self.moved_at[m] = self.t
        partner = moves[1][0] if len(moves) > 1 else -1
        self.expected.append((mid, c, moves[0][2], kind, partner))
        self.actuations += 2 if kind in (PUSH, PULL) else 1
        self.kinds[kind] += 1

    def issue(self, mid, face, kind, b, duration, deferred):
        legal = self.predict(mid, face, kind, b)
        why = self.a.request(mid, face, kind, b, duration, deferred)
        assert (why is None) == legal, (mid, face, kind, b, why)
        if not legal:
            self.denied += 1
            return
        self.granted += 1
        if duration <= 1 and not deferred:
            self.model_apply(mid, face, kind, b)
            return
        c = self.pos[mid]
        bv = None if b is None else VECTORS[b]
        moves = movement(self.occ, c, VECTORS[face], kind, bv)
        (target,) = [dst for _, _, dst in moves if dst not in self.occ]
        pending = (mid, face, kind, b, {m for m, _, _ in moves}, target)
        for m in pending[4]:
            self.busy[m] = pending
        self.reserved.add(pending[5])
        self.due.setdefault(self.t + max(1, duration) - 1, []).append(pending)

    # -- rules -------------------------------------------------------------------------------
    @rule(
        pick=st.integers(0, 63),
        face=st.sampled_from(FACES),
        kind=st.sampled_from(KINDS),
        b=st.sampled_from(FACES),
        duration=st.sampled_from([1, 1, 1, 2, 3]),
        deferred=st.booleans(),
    )
    def any_request(self, pick, face, kind, b, duration, deferred):
        self.issue(pick % self.n, face, kind, b if kind == CONVEX else None, duration, deferred)

    @rule(data=st.data(), duration=st.sampled_from([1, 1, 2, 3]), deferred=st.booleans())
    def a_legal_looking_request(self, data, duration, deferred):
        """A move SPEC 2 allows on the current occupancy (the authority may still refuse it for
        the per-step or reservation rules); first a kind, then one move of that kind."""
        options: dict[str, list[tuple]] = {}
        for mid, c in self.pos.items():
            for f in FACES:
                for kind in KINDS:
                    for g in FACES if kind == CONVEX else (None,):
                        bv = None if g is None else VECTORS[g]
                        if spec_allows(self.occ, c, VECTORS[f], kind, bv):
                            options.setdefault(kind, []).append((mid, f, kind, g))
        if options:
            kind = data.draw(st.sampled_from(sorted(options)))
            mid, f, kind, g = data.draw(st.sampled_from(options[kind]))
            self.issue(mid, f, kind, g, duration, deferred)

    @rule()
    def next_step(self):
        for pending in self.due.pop(self.t, []):
            mid, face, kind, b, members, target = pending
            self.reserved.discard(target)
            for m in members:
                del self.busy[m]
            bv = None if b is None else VECTORS[b]
            if spec_allows(self.occ, self.pos[mid], VECTORS[face], kind, bv):
                self.model_apply(mid, face, kind, b)
            else:
                self.aborted += 1
        self.a.end_step(self.t)
        self.t += 1
        self.a.begin_step(self.t)

    # -- invariants --------------------------------------------------------------------------
    @invariant()
    def the_world_is_a_bijection_above_the_ground(self):
        w = self.a.world
        assert len(w.occ) == w.n == self.n
        assert all(w.occ[w.pos[i]] == i for i in range(w.n))
        assert all(unpack(c)[2] >= 0 for c in w.occ)

    @invariant()
    def the_world_is_the_reference_world(self):
        assert {i: self.a.world.position(i) for i in range(self.n)} == self.pos

    @invariant()
    def every_applied_move_is_one_the_reference_made(self):
        got = [(m.mid, unpack(m.src), unpack(m.dst), m.kind, m.partner) for m in self.applied]
        assert got == self.expected

    @invariant()
    def the_counters_match(self):
        a = self.a
        assert a.granted == self.granted
        assert a.aborted == self.aborted
        assert sum(a.denied.values()) == self.denied + self.aborted
        assert a.actuations == self.actuations
        assert a.kinds == self.kinds
        assert bool(a.in_flight) == bool(self.busy)


AuthorityMachine.TestCase.settings = settings(
    max_examples=200, stateful_step_count=40, deadline=None
)
test_the_authority_keeps_every_rule_under_random_requests = AuthorityMachine.TestCase


@pytest.mark.parametrize("face", [PX, NX, PY, NY])
def test_a_lone_module_on_the_ground_walks_in_every_horizontal_direction(face):
    """Four steps along one face, one per time step, are four granted slides."""
    a = authority((0, 0, 0))
    for _ in range(4):
        assert a.request(0, face) is None
        next_step(a)
    dx, dy, dz = VECTORS[face]
    assert where(a) == [(4 * dx, 4 * dy, 0)]
    assert a.granted == 4 and a.actuations == 4
