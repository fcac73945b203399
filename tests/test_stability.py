"""The stability monitor (SPEC 3): exact flow model, incremental, cross-checked."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from robomotion_actors.checks.monitors import InvariantMonitor, StabilityMonitor, is_stable
from robomotion_actors.checks.monitors import unstable_modules as reference_unstable
from robomotion_actors.physics.lattice import pack, unpack

Cell = tuple[int, int, int]


def held_out(cells: list[Cell]) -> set[Cell]:
    """The cells the incremental monitor reports as unstable, built from scratch."""
    occ = {pack(*c): i for i, c in enumerate(cells)}
    found = StabilityMonitor(occ, len(cells)).initial_check()
    return {cells[m] for v in found for m in v.modules}


def tower(x: int, y: int, height: int) -> list[Cell]:
    return [(x, y, z) for z in range(height)]


def test_three_modules_hanging_in_a_line_from_one_face_are_stable() -> None:
    """Three modules in a horizontal arm put a load of 3 on the one face that holds them."""
    cells = tower(0, 0, 2) + [(1, 0, 1), (2, 0, 1), (3, 0, 1)]
    assert held_out(cells) == set()
    assert is_stable(cells)


def test_four_modules_hanging_in_a_line_from_one_face_are_unstable() -> None:
    """A fourth module in the arm overloads the face, and the whole arm is reported."""
    arm = [(1, 0, 1), (2, 0, 1), (3, 0, 1), (4, 0, 1)]
    cells = tower(0, 0, 2) + arm
    assert held_out(cells) == set(arm)
    assert not is_stable(cells)


def test_a_module_resting_on_another_is_stable() -> None:
    """Compression is unlimited: a stack on the ground always holds."""
    assert held_out(tower(0, 0, 10)) == set()


def test_a_module_hanging_under_the_one_above_it_is_stable() -> None:
    """A module under an arm hangs by tension 1, within the limit."""
    cells = tower(0, 0, 3) + [(1, 0, 2), (1, 0, 1)]
    assert held_out(cells) == set()


def plate_with_column(length: int) -> tuple[list[Cell], list[Cell]]:
    """A 3x3 plate on four corner towers, with a column hanging under its centre."""
    corners = [c for x in (0, 2) for y in (0, 2) for c in tower(x, y, 6)]
    plate = [
        (x, y, 5)
        for x in range(3)
        for y in range(3)
        if (x, y) not in ((0, 0), (0, 2), (2, 0), (2, 2))
    ]
    column = [(1, 1, z) for z in range(5 - length, 5)]
    return corners + plate + column, column


def test_a_column_of_three_hanging_under_a_module_is_stable() -> None:
    """Three modules hanging in a column load the tension face above them with 3."""
    cells, _ = plate_with_column(3)
    assert held_out(cells) == set()


def test_a_column_of_four_hanging_under_a_module_is_unstable() -> None:
    """Four modules hanging in a column overload the tension face; the column is reported."""
    cells, column = plate_with_column(4)
    assert held_out(cells) == set(column) == reference_unstable(cells)


def test_a_bridge_between_two_towers_shares_its_load() -> None:
    """A span of 6 between two towers is held 3 + 3; a span of 7 is not."""
    for span, stable in ((6, True), (7, False)):
        cells = tower(0, 0, 3) + tower(span + 1, 0, 3) + [(x, 0, 2) for x in range(1, span + 1)]
        assert (held_out(cells) == set()) is stable
        assert is_stable(cells) is stable


def test_a_t_on_a_tower_spreads_over_two_faces() -> None:
    """A T: two arms of 3 on either side of a tower top are held; an arm of 4 is not."""
    cells = tower(0, 0, 3) + [(-3, 0, 2), (-2, 0, 2), (-1, 0, 2), (1, 0, 2), (2, 0, 2), (3, 0, 2)]
    assert held_out(cells) == set()
    assert held_out(cells + [(4, 0, 2)]) == {(1, 0, 2), (2, 0, 2), (3, 0, 2), (4, 0, 2)}


def test_an_l_shape_routes_load_through_a_grounded_corner() -> None:
    """An L of ungrounded modules passes load around its corner to the one face it touches."""
    cells = tower(0, 0, 2) + [(1, 0, 1), (1, 1, 1), (1, 2, 1)]
    assert held_out(cells) == set()
    assert held_out(cells + [(1, 3, 1)]) == {(1, 0, 1), (1, 1, 1), (1, 2, 1), (1, 3, 1)}


def test_an_overhang_over_a_gap_is_held_by_the_modules_on_its_sides() -> None:
    """A module above an empty cell, between two solid columns, is supported sideways."""
    cells = tower(0, 0, 3) + tower(2, 0, 3) + [(1, 0, 0), (1, 0, 2)]
    assert held_out(cells) == set()


def test_a_module_deep_inside_an_ungrounded_slab_finds_a_path_through_it() -> None:
    """Deficient modules route through their supported neighbours' spare capacity."""
    slab = [(x, y, 2) for x in range(1, 4) for y in range(0, 3)]
    cells = [c for x in (0, 4) for y in range(3) for c in tower(x, y, 3)] + slab
    assert held_out(cells) == set() == reference_unstable(cells)


def test_moving_the_support_away_makes_the_arm_unstable_incrementally() -> None:
    """Filling and then emptying a gap in a column flips grounded status up the column."""
    cells = tower(0, 0, 2) + [(1, 0, 1), (2, 0, 1), (3, 0, 1), (4, 0, 1), (4, 0, 0)]
    occ = {pack(*c): i for i, c in enumerate(cells)}
    monitor = StabilityMonitor(occ, len(cells))
    assert monitor.initial_check() == []
    gone = pack(4, 0, 0)
    del occ[gone]
    occ[pack(5, 0, 0)] = 6
    [violation] = monitor.check(1, [gone, pack(5, 0, 0)])
    assert violation.modules == (2, 3, 4, 5)
    del occ[pack(5, 0, 0)]
    occ[gone] = 6
    assert monitor.check(2, [gone, pack(5, 0, 0)]) == []
    assert monitor.checks == 3


# --- random cross-checks against the plain max-flow reference --------------------------------

BOX = (5, 4, 4)
cells_in_box = st.sets(
    st.tuples(st.integers(0, BOX[0] - 1), st.integers(0, BOX[1] - 1), st.integers(0, BOX[2] - 1)),
    min_size=1,
    max_size=40,
)


@settings(max_examples=300, deadline=None)
@given(cells_in_box)
def test_random_configurations_match_the_reference_max_flow(cells: set[Cell]) -> None:
    """On any configuration the monitor reports exactly the modules no max flow can hold."""
    ordered = sorted(cells)
    assert held_out(ordered) == reference_unstable(ordered)


def hanging_structure(seed: int) -> list[Cell]:
    """A few towers with random arms and overhangs: many ungrounded modules near the limit."""
    rng = random.Random(seed)
    cells: set[Cell] = set()
    for _ in range(rng.randint(1, 3)):
        x, y, h = rng.randrange(6), rng.randrange(6), rng.randint(1, 4)
        cells.update(tower(x, y, h))
    for _ in range(rng.randint(3, 25)):
        x, y, z = rng.choice(sorted(cells))
        dx, dy, dz = rng.choice(((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1)))
        if z + dz >= 1:
            cells.add((x + dx, y + dy, z + dz))
    return sorted(cells)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32))
def test_random_overhangs_match_the_reference_max_flow(seed: int) -> None:
    """Arms and overhangs, which load faces near their limit, agree with the reference."""
    cells = hanging_structure(seed)
    assert held_out(cells) == reference_unstable(cells)


class RandomMoves(RuleBasedStateMachine):
    """Random relocations, checked incrementally after each batch against the reference."""

    @initialize(seed=st.integers(0, 2**32))
    def build(self, seed: int) -> None:
        cells = hanging_structure(seed)
        self.occ = {pack(*c): i for i, c in enumerate(cells)}
        self.pos = [pack(*c) for c in cells]
        self.monitor = InvariantMonitor(self.occ, len(cells))
        self.found = self.monitor.initial_check()
        self.changed: set[int] = set()
        self.t = 0

    def relocate(self, mid: int, dest: int) -> None:
        src = self.pos[mid]
        del self.occ[src]
        self.occ[dest] = mid
        self.pos[mid] = dest
        self.changed.update((src, dest))

    @rule(data=st.data())
    def step_to_a_neighbour(self, data: st.DataObject) -> None:
        mid = data.draw(st.integers(0, len(self.pos) - 1))
        x, y, z = unpack(self.pos[mid])
        dx, dy, dz = data.draw(
            st.sampled_from(((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)))
        )
        if z + dz >= 0 and pack(x + dx, y + dy, z + dz) not in self.occ:
            self.relocate(mid, pack(x + dx, y + dy, z + dz))

    @rule(data=st.data())
    def jump_anywhere(self, data: st.DataObject) -> None:
        mid = data.draw(st.integers(0, len(self.pos) - 1))
        dest = pack(
            data.draw(st.integers(-1, 6)),
            data.draw(st.integers(-1, 6)),
            data.draw(st.integers(0, 5)),
        )
        if dest not in self.occ:
            self.relocate(mid, dest)

    @rule()
    def check(self) -> None:
        self.t += 1
        self.found = self.monitor.check(self.t, self.changed)
        self.changed = set()

    @invariant()
    def agrees_with_the_reference(self) -> None:
        if self.changed:
            return  # only meaningful right after a check
        cells = [unpack(c) for c in self.pos]
        expected = reference_unstable(cells)
        reported = {cells[m] for v in self.found if v.kind == "stability" for m in v.modules}
        assert reported == expected
        assert not [v for v in self.found if v.kind == "conservation"]


RandomMoves.TestCase.settings = settings(max_examples=80, stateful_step_count=30, deadline=None)
test_random_move_sequences_keep_the_incremental_monitor_exact = RandomMoves.TestCase
test_random_move_sequences_keep_the_incremental_monitor_exact.__doc__ = (
    "After any sequence of relocations the incremental state gives the reference answer."
)
