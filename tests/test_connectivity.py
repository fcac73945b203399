"""The connectivity monitor (SPEC 3): incremental, exact, cross-checked."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from robomotion_actors.checks.monitors import (
    ConnectivityMonitor,
    ConservationMonitor,
    components,
    is_connected,
)
from robomotion_actors.physics.lattice import pack, unpack

Cell = tuple[int, int, int]
STEPS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))


class Robot:
    """A tiny world: occupancy plus the cells changed since the last check."""

    def __init__(self, cells: list[Cell]) -> None:
        self.occ = {pack(*c): i for i, c in enumerate(cells)}
        self.pos = [pack(*c) for c in cells]
        self.changed: set[int] = set()
        self.monitor = ConnectivityMonitor(self.occ, len(cells))
        self.t = 0

    def move(self, mid: int, cell: Cell) -> None:
        src, dest = self.pos[mid], pack(*cell)
        del self.occ[src]
        self.occ[dest] = mid
        self.pos[mid] = dest
        self.changed.update((src, dest))

    def check(self):
        self.t += 1
        found = self.monitor.check(self.t, self.changed)
        self.changed = set()
        return found


def expected_cut(cells: list[Cell]) -> tuple[int, ...]:
    """The ids outside the main component (largest, ties to the one with the smallest id)."""
    index = {c: i for i, c in enumerate(cells)}
    parts = components(cells)
    if len(parts) <= 1:
        return ()
    main = max(parts, key=lambda p: (len(p), -min(index[c] for c in p)))
    return tuple(sorted(index[c] for p in parts if p is not main for c in p))


def test_a_chain_is_connected_and_two_lumps_are_not() -> None:
    """The reference counts face contacts only, not edges or corners, and not the ground."""
    assert is_connected([(0, 0, 0), (1, 0, 0), (1, 1, 0)])
    assert not is_connected([(0, 0, 0), (1, 1, 0)])
    assert not is_connected([(0, 0, 0), (1, 1, 1)])
    assert not is_connected([(0, 0, 0), (5, 0, 0)])


def test_removing_a_bridge_module_disconnects() -> None:
    """Moving the one module joining two halves away cuts the smaller half off."""
    robot = Robot([(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (4, 0, 0), (2, 0, 1)])
    assert robot.monitor.initial_check() == []
    robot.move(2, (2, 1, 1))  # the bridge leaves; 5 stays on top of nothing
    [violation] = robot.check()
    assert violation.kind == "connectivity"
    assert violation.modules == expected_cut([unpack(c) for c in robot.pos])


def test_moving_a_module_around_a_corner_keeps_it_connected() -> None:
    """A module walking along the top of a block and turning its corner stays attached."""
    block = [(x, y, 0) for x in range(3) for y in range(3)]
    robot = Robot(block + [(0, 0, 1)])
    assert robot.monitor.initial_check() == []
    for cell in ((1, 0, 1), (2, 0, 1), (2, 1, 1), (2, 2, 1)):
        robot.move(9, cell)
        assert robot.check() == []
    assert robot.monitor.full_checks == 1  # the initial check only: each step was local


def test_two_modules_removed_together_from_a_chain_disconnect_it() -> None:
    """In a chain p-c1-c2-q, lifting c1 and c2 in one check leaves p and q alone."""
    robot = Robot([(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)])
    assert robot.monitor.initial_check() == []
    robot.move(1, (1, 0, 1))
    robot.move(2, (2, 0, 1))
    [violation] = robot.check()
    assert violation.modules == (0, 3)


def test_a_cut_off_module_that_returns_reconnects() -> None:
    """After a violation the monitor recomputes fully until the robot is whole again."""
    robot = Robot([(0, 0, 0), (1, 0, 0)])
    robot.move(1, (2, 0, 0))
    [violation] = robot.check()
    assert violation.modules == (1,)
    assert not robot.monitor.connected
    robot.move(1, (1, 0, 0))
    assert robot.check() == []
    assert robot.monitor.connected


def square_ring(side: int) -> list[Cell]:
    """The perimeter of a ``side`` x ``side`` square on the ground, walked in order."""
    top = side - 1
    ring = [(x, 0, 0) for x in range(side)] + [(top, y, 0) for y in range(1, side)]
    ring += [(x, top, 0) for x in range(top - 1, -1, -1)]
    return ring + [(0, y, 0) for y in range(top - 1, 0, -1)]


def test_a_connection_only_the_long_way_round_is_found_by_the_exact_fallback() -> None:
    """Opening a ring once leaves it connected far outside any window; opening it twice cuts."""
    ring = square_ring(12)
    robot = Robot(ring)
    assert robot.monitor.initial_check() == []
    robot.move(5, (0, 5, 1))  # leave the bottom row, land on top of the left side
    assert robot.check() == []
    assert robot.monitor.full_checks == 2
    robot.move(8, (0, 6, 1))
    [violation] = robot.check()
    assert violation.modules == (6, 7)


# --- random cross-checks against the reference ----------------------------------------------


def blob(seed: int, size: int) -> list[Cell]:
    """A random face-connected set grown from one cell."""
    rng = random.Random(seed)
    cells = {(0, 0, 0)}
    while len(cells) < size:
        x, y, z = rng.choice(sorted(cells))
        dx, dy, dz = rng.choice(STEPS)
        if z + dz >= 0:
            cells.add((x + dx, y + dy, z + dz))
    out = sorted(cells)
    rng.shuffle(out)
    return out


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32), st.integers(1, 40), st.integers(0, 3))
def test_the_incremental_check_agrees_with_the_reference_after_a_batch_of_moves(
    seed: int, size: int, batch: int
) -> None:
    """From a connected blob, any batch of neighbour steps is judged as the reference does."""
    rng = random.Random(seed)
    cells = blob(seed, size)
    robot = Robot(cells)
    assert robot.monitor.initial_check() == []
    for _ in range(batch + 1):
        mid = rng.randrange(size)
        x, y, z = unpack(robot.pos[mid])
        dx, dy, dz = rng.choice(STEPS)
        target = (x + dx, y + dy, z + dz)
        if z + dz >= 0 and pack(*target) not in robot.occ:
            robot.move(mid, target)
    found = robot.check()
    now = [unpack(c) for c in robot.pos]
    assert bool(found) is not is_connected(now)
    if found:
        assert found[0].modules == expected_cut(now)


class RandomWalk(RuleBasedStateMachine):
    """Modules stepping at random; every check must agree with the reference."""

    @initialize(seed=st.integers(0, 2**32), size=st.integers(2, 30))
    def build(self, seed: int, size: int) -> None:
        self.robot = Robot(blob(seed, size))
        self.conservation = ConservationMonitor(self.robot.occ, size)
        self.found = self.robot.monitor.initial_check()
        self.checked = True

    @rule(data=st.data())
    def step(self, data: st.DataObject) -> None:
        robot = self.robot
        mid = data.draw(st.integers(0, len(robot.pos) - 1))
        x, y, z = unpack(robot.pos[mid])
        dx, dy, dz = data.draw(st.sampled_from(STEPS))
        if z + dz >= 0 and pack(x + dx, y + dy, z + dz) not in robot.occ:
            robot.move(mid, (x + dx, y + dy, z + dz))
            self.checked = False

    @rule()
    def check(self) -> None:
        changed = set(self.robot.changed)
        self.found = self.robot.check()
        assert self.conservation.check(self.robot.t, changed) == []
        self.checked = True

    @invariant()
    def agrees_with_the_reference(self) -> None:
        if not self.checked:
            return
        now = [unpack(c) for c in self.robot.pos]
        assert bool(self.found) is not is_connected(now)
        if self.found:
            assert self.found[0].modules == expected_cut(now)


RandomWalk.TestCase.settings = settings(max_examples=100, stateful_step_count=40, deadline=None)
test_random_walks_keep_the_incremental_monitor_exact = RandomWalk.TestCase
test_random_walks_keep_the_incremental_monitor_exact.__doc__ = (
    "After any sequence of steps the incremental monitor gives the reference answer."
)
