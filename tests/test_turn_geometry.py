"""The turn junction of docs/turns.md (not built into the roles yet): its planned moves are legal
under the authority's rules and keep every invariant, checked move by move.

A tunnel one tunnel wide (old frame forward +x, side +y, up +z): old slices 0..X, the eight
junction cells at x in {X+1, X+2}, y in {0, 1}.  These are checks of the design's geometry, so
that the roles built on it later rest on moves known to be possible.
"""

from __future__ import annotations

from collections import deque

import pytest

from robomotion_actors.checks.monitors import InvariantMonitor
from robomotion_actors.physics import rules
from robomotion_actors.physics.authority import Authority
from robomotion_actors.physics.lattice import FACES, NX, NY, NZ, PX, PY, VECTORS, pack
from robomotion_actors.physics.world import World

X = 5


def junction_world(c: int) -> list[tuple[int, int, int]]:
    cells = []
    for x in range(X + 1):
        for z in range(0, c, 2):
            cells += [(x, 0, z), (x, 0, z + 1), (x, 1, z), (x, 1, z + 1)]
    for z in range(0, c, 2):
        for x in (X + 1, X + 2):
            cells += [(x, 0, z), (x, 0, z + 1), (x, 1, z), (x, 1, z + 1)]
    return cells


class Moves:
    """Applies moves one a step through the authority; each must be granted and leave the
    configuration connected and stable."""

    def __init__(self, cells) -> None:
        self.world = World(cells)
        self.authority = Authority(self.world)
        self.monitor = InvariantMonitor(self.world.occ, self.world.n)
        assert self.monitor.initial_check() == []
        self.t = 0

    def __call__(self, cell, face, kind="slide") -> None:
        self.t += 1
        a = self.authority
        a.begin_step(self.t)
        why = a.request(self.world.occ[pack(*cell)], face, kind)
        a.end_step(self.t)
        assert why is None, (self.t, cell, face, kind, why)
        found = self.monitor.check(self.t, a.take_changed())
        assert found == [], (self.t, cell, found)


@pytest.mark.parametrize("c", [2, 4])
def test_a_left_turn_junction_builds_the_first_new_l_group_with_legal_stable_moves(c):
    """Left (+y): the PUSHER's temporary child pushes the corner's module out and returns, the
    PULLER's temporary child pulls the old tunnel's modules in; row 2 is assembled, and then the
    flow goes straight on along +y.  Bottom level first, then the level above, at one slice."""
    move = Moves(junction_world(c))
    for z in range(0, c, 2):
        u = z + 1
        corner, pusher, puller = (X + 2, 1, u), (X + 2, 0, u), (X + 1, 1, u)
        move(pusher, PY, "push")
        move((X + 2, 2, u), NX)  # ahead of row 1's L-child-1
        move(corner, NY)  # the temporary child returns
        move((X + 1, 2, u), NZ)  # ahead of row 1's L-main: row 2's L-main
        move(puller, PX, "pull")  # into the corner, pulling F's path module in
        move(pusher, PY, "push")
        move((X + 2, 2, u), NX)  # row 2's L-child-1
        move(corner, NY)
        move((X - 1, 1, u), PX)  # the old flow moves up
        move(puller, PX, "pull")
        move(pusher, PY, "push")
        move((X + 2, 2, u), NZ)  # row 2's L-child-2
        move(corner, NY)
        move((X - 2, 1, u), PX)
        move((X - 1, 1, u), PX)
        move(puller, PX, "pull")
        move(corner, PY)  # row 2 complete: straight on along +y


def test_a_right_turn_junction_builds_the_first_new_l_group_with_legal_stable_moves():
    """Right (-y): the corner's module pushes new row 0's path module out (straight front
    assembly in the new frame), the PULLER's temporary child pulls the old flow in."""
    move = Moves(junction_world(2))
    corner, puller = (X + 2, 1, 1), (X + 1, 1, 1)
    move(corner, NY, "push")
    move((X + 2, -1, 1), NX)  # ahead of row 0's L-child-1
    move(puller, PX, "pull")
    move((X + 1, -1, 1), NZ)  # ahead of row 0's L-main: row -1's L-main
    move((X - 1, 1, 1), PX)
    move(corner, NY, "push")
    move((X + 2, -1, 1), NX)  # row -1's L-child-1
    move(puller, PX, "pull")
    move((X - 2, 1, 1), PX)
    move((X - 1, 1, 1), PX)
    move(corner, NY, "push")
    move((X + 2, -1, 1), NZ)  # row -1's L-child-2
    move(puller, PX, "pull")
    move(corner, NY, "push")  # row -1's path module


def _teardown_exists(fixed, mobile, corner, allowed) -> bool:
    """Breadth-first search: can the mobile modules leave the old slice x = X (a module in the
    corner may go on along +y), every configuration connected and stable, every move legal?"""

    def stable(config) -> bool:
        occ = {pack(*p): i for i, p in enumerate([*fixed, *config])}
        return InvariantMonitor(occ, len(occ)).initial_check() == []

    start = frozenset(mobile)
    seen, queue = {start}, deque([start])
    while queue:
        config = queue.popleft()
        if not any(p[0] == X for p in config):
            return True
        occ = {pack(*p): i for i, p in enumerate([*fixed, *sorted(config)])}
        for p in config:
            nexts = [config - {p}] if p == corner else []
            for face in FACES:
                d = VECTORS[face]
                dst = (p[0] + d[0], p[1] + d[1], p[2] + d[2])
                for kind in ("slide", "push", "pull"):
                    if rules.legality(occ, pack(*p), face, kind, None) is not None:
                        continue
                    new = set(config) - {p} | {dst}
                    if kind == "push":
                        far = (dst[0] + d[0], dst[1] + d[1], dst[2] + d[2])
                        new = set(config) - {p, dst} | {dst, far}
                        if dst not in config or far not in allowed:
                            continue
                    elif kind == "pull":
                        behind = (p[0] - d[0], p[1] - d[1], p[2] - d[2])
                        if behind not in config:
                            continue
                        new = set(config) - {p, behind} | {dst, p}
                    if dst in allowed:
                        nexts.append(frozenset(new))
            for new in nexts:
                if new not in seen and stable(new):
                    seen.add(new)
                    queue.append(new)
    return False


def test_the_last_old_l_group_can_be_taken_apart_into_the_junction_only_with_a_pulling_child():
    """With the PULLER's temporary child behind the corner, the old section's last L-group F
    (slice X) can leave through the corner by legal, stable moves; with the corner directly
    ahead of F's path space and no temporary child to pull, F's last module cannot get in."""
    new_rows = [(x, y, z) for y in range(2, 5) for x, z in ((X + 1, 0), (X + 1, 1), (X + 2, 0))]
    f = [(X, 0, 0), (X, 0, 1), (X, 1, 0), (X, 1, 1)]
    junction = [(X + 2, 0, 0), (X + 2, 0, 1), (X + 2, 1, 0), (X + 1, 1, 0)]
    junction += [(X + 1, 0, 0), (X + 1, 0, 1)]
    mobile = [*f, (X + 1, 1, 1)]
    assert _teardown_exists(
        junction + new_rows, mobile, (X + 2, 1, 1), set(mobile) | {(X + 2, 1, 1)}
    )
    # the corner at (X+1, 1, 1), new rows' path line at x = X+1, no pulling child
    rows = [(x, y, z) for y in range(2, 5) for x, z in ((X + 2, 0), (X + 2, 1), (X + 1, 0))]
    plain = [(X + 2, 0, 0), (X + 2, 0, 1), (X + 1, 0, 0), (X + 1, 0, 1)]
    plain += [(X + 2, 1, 0), (X + 2, 1, 1), (X + 1, 1, 0)]
    assert not _teardown_exists(plain + rows, f, (X + 1, 1, 1), set(f) | {(X + 1, 1, 1)})
