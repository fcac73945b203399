"""The turn of two side-by-side tunnels (box a x 4 x 2; docs/turns.md, "Side-by-side tunnels"):
its planned moves are legal under the authority's rules and keep every invariant, checked move by
move, and the two new sections end up side by side, aligned, in the new frame.

Old frame forward +x, side +y, up +z; tunnel A at y in {0, 1}, tunnel B at y in {2, 3}, both
fronts at slice X+2.  The tunnel furthest toward the new direction decides (left, +y: B; right,
-y: A) and forms its junction at slices {X+1, X+2}, exactly as one tunnel alone; the other goes on
2 slices by straight front assembly and forms its own at {X+3, X+4}.  The new section of each is
its junction's two slices wide along x, so in the new frame (forward +-y, side +x) the outer
tunnel's new section is x in {X+1, X+2} and the inner one's x in {X+3, X+4}: side by side, with
the inner one's junction 2 rows (one L-group of each junction row) behind the outer one's.
"""

from __future__ import annotations

import pytest
from test_turn_geometry import Moves, _teardown_exists

from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, VECTORS, pack, unpack

X = 21  # long old sections: their path lines feed the new rows of both tunnels
U = 1  # the path level (box height 2)


def add(p, face, k=1):
    d = VECTORS[face]
    return (p[0] + k * d[0], p[1] + k * d[1], p[2] + k * d[2])


class Tunnel:
    """One tunnel of the pair: its old path line along +x at ``y0 + 1``, its junction at slices
    ``xj`` (``R0``, ``G``) and ``xj + 1`` (``Y``), its new section along ``nfwd`` (new side +x,
    up +z): in row ``y``, L-main ``(xj, y, 0)``, L-child-1 ``(xj, y, 1)``, L-child-2
    ``(xj + 1, y, 0)``, path space ``(xj + 1, y, 1)``."""

    def __init__(self, move: Moves, y0: int, xj: int, nfwd: int) -> None:
        self.move, self.y0, self.xj, self.nfwd = move, y0, xj, nfwd
        self.corner = (xj + 1, y0 + 1, U)  # the new row 1's path space
        self.temp = (xj, y0 + 1, U)  # G's path space: the PULLER's temporary child

    def occupied(self, p) -> bool:
        return pack(*p) in self.move.world.occ

    # -- the old section's flow --------------------------------------------------------------
    def feed(self, head) -> None:
        """Bring the nearest module of the old path line (``y0 + 1``, along +x) up to ``head``,
        slide by slide (each module moving into the space ahead of it once it is free)."""
        x, y, z = head
        back = x - 1
        while back >= 0 and not self.occupied((back, y, z)):
            back -= 1
        assert back >= 0, ("the old path line is empty", head)
        for a in range(back, x):
            self.move((a, y, z), PX)

    def straight_slice(self, front: int) -> None:
        """Old frame: the front at slice ``front`` builds ``front + 1`` (L-main, L-child-1,
        L-child-2, path module): each module is pushed out of the front's path space by the
        one behind it, then goes ahead of L-child-1 (-y) and down, or down (-z)."""
        y, pusher = self.y0 + 1, (front - 1, self.y0 + 1, U)
        out = (front + 1, y, U)
        for route in ((NY, NZ), (NY,), (NZ,), ()):
            if not self.occupied(pusher):
                self.feed(pusher)
            self.move(pusher, PX, "push")
            p = out
            for face in route:
                self.move(p, face)
                p = add(p, face)

    # -- the junction and the new section ------------------------------------------------------
    def pull(self) -> None:
        """The temporary child moves into the empty corner, pulling the module behind it."""
        behind = add(self.temp, NX)
        if not self.occupied(behind):
            self.feed(behind)
        self.move(self.temp, PX, "pull")

    def path(self, r: int):
        """The new section's path space ``r`` rows along ``nfwd`` from the corner's row (left:
        the front ``r = 0``, ``R0``'s row ``-1``; right: ``R0``'s row, the front, ``r = 1``)."""
        return add(self.corner, self.nfwd, r)

    def refill(self, r: int) -> None:
        """Bring a module into path space ``r`` along the new path line (from the corner,
        which the temporary child's pulls fill)."""
        if self.occupied(self.path(r)):
            return
        if r == 0:
            self.pull()
            return
        self.refill(r - 1)
        self.move(self.path(r - 1), self.nfwd)

    def settle(self, r: int) -> None:
        """Fill the path spaces ``r``, ``r - 1``, ..., the corner (the flow catching up)."""
        for k in range(r, -1, -1):
            self.refill(k)

    def new_row(self, front: int) -> None:
        """New frame: the front row ``front`` builds the row ahead, as a straight front: each
        module pushed out of the front's path space by the one behind it goes ahead of
        L-child-1 (-x) and down, or down."""
        for route in ((NX, NZ), (NX,), (NZ,), ()):
            self.refill(front - 1)
            self.move(self.path(front - 1), self.nfwd, "push")
            p = self.path(front + 1)
            for face in route:
                self.move(p, face)
                p = add(p, face)

    def left_junction_row(self) -> None:
        """Left turn: the new row 1 (the PULLER's) is the true-frontend; the PUSHER's temporary
        child pushes the corner's module out along +y and returns, row 2 is assembled (the
        sequence of tests/test_turn_geometry.py, at this tunnel's place)."""
        move, corner = self.move, self.corner
        pusher = add(corner, NY)  # the PUSHER's temporary child, above Y
        out = add(corner, PY)
        for route in ((NX, NZ), (NX,), (NZ,)):
            if not self.occupied(corner):
                self.pull()
            move(pusher, PY, "push")
            p = out
            for face in route:
                move(p, face)
                p = add(p, face)
            move(corner, NY)  # the temporary child returns
        self.pull()
        move(corner, PY)  # row 2 complete: its path module; straight on along +y

    def right_first_row(self) -> None:
        """Right turn: the new row 0 (``R0``'s) is the true-frontend; the corner's module pushes
        its path module out along -y (straight front assembly in the new frame)."""
        self.new_row(1)


def side_by_side(a: int) -> list[tuple[int, int, int]]:
    """The box a x 4 x 2 of the builder: two tunnels of ``a`` slices, side by side."""
    return [(x, y, z) for x in range(a) for y in range(4) for z in range(2)]


def cross_section_full(move: Moves, y: int, xs) -> bool:
    return all(pack(x, y, z) in move.world.occ for x in xs for z in range(2))


@pytest.mark.parametrize("inner_first", [False, True], ids=["outer-first", "inner-first"])
def test_side_by_side_tunnels_turn_left_the_outer_at_x_the_inner_two_slices_on(inner_first):
    """Left (+y): B (outer, y 2..3) forms its junction at slices X+1, X+2 and builds its new
    row 2; A (inner, y 0..1) builds slices X+3 and X+4 by straight front assembly beside B's
    junction, forms its own junction there and builds its new rows 2, 3, 4, which grow along
    +y beside B's junction rows 0, 1 and new row 2.  Every move legal, every configuration
    connected and stable, in either order of the two tunnels' work; the cross-sections of the
    new frame's rows y = 2, 3, 4 are then x in {X+1 .. X+4}, z in {0, 1}, full."""
    move = Moves(side_by_side(X + 3))
    a, b = Tunnel(move, 0, X + 3, PY), Tunnel(move, 2, X + 1, PY)

    def inner():
        a.straight_slice(X + 2)
        a.straight_slice(X + 3)
        a.left_junction_row()
        a.new_row(1)
        a.new_row(2)

    def outer():
        b.left_junction_row()

    for part in (inner, outer) if inner_first else (outer, inner):
        part()
    a.settle(2)
    b.settle(0)
    # B's junction rows 0, 1 and new row 2 beside A's new rows 2, 3, 4
    for y in (2, 3, 4):
        assert cross_section_full(move, y, range(X + 1, X + 5)), y
    # nothing beyond the new section's four columns at y >= 2
    cells = [unpack(c) for c in move.world.occ]
    assert all(X + 1 <= c[0] <= X + 4 for c in cells if c[1] >= 2 and c[0] > X)


@pytest.mark.parametrize("inner_first", [False, True], ids=["outer-first", "inner-first"])
def test_side_by_side_tunnels_turn_right_the_outer_at_x_the_inner_two_slices_on(inner_first):
    """Right (-y): A (outer, y 0..1) forms its junction at slices X+1, X+2 and builds its new
    row -1; B (inner, y 2..3) builds slices X+3, X+4 beside A's junction, forms its own
    junction there (new row 0 at y = 2) and builds new rows at y = 1, 0, -1, beside A's
    junction rows and its new row.  The cross-sections y = 1, 0, -1 are then full, 4 wide."""
    move = Moves(side_by_side(X + 3))
    a, b = Tunnel(move, 0, X + 1, NY), Tunnel(move, 2, X + 3, NY)

    def inner():
        b.straight_slice(X + 2)
        b.straight_slice(X + 3)
        b.right_first_row()  # y = 1
        b.new_row(2)  # y = 0
        b.new_row(3)  # y = -1

    def outer():
        a.right_first_row()  # y = -1

    for part in (inner, outer) if inner_first else (outer, inner):
        part()
    b.settle(3)
    a.settle(1)
    for y in (1, 0, -1):
        assert cross_section_full(move, y, range(X + 1, X + 5)), y
    # behind them, B's junction rows at y = 2, 3 (x in {X+3, X+4}) and A's old section
    cells = [unpack(c) for c in move.world.occ]
    assert all(X + 3 <= c[0] <= X + 4 for c in cells if c[1] >= 2 and c[0] > X + 2)


@pytest.mark.parametrize("turn", ["left", "right"])
def test_the_inner_tunnels_last_old_l_group_comes_apart_beside_the_outer_new_section(turn):
    """The inner tunnel's old section ends 2 slices after the outer one's, beside the outer
    tunnel's junction rows: its last old L-group ``F`` can still leave through its own
    junction's corner by legal, stable moves (the search of tests/test_turn_geometry.py, here
    with the outer tunnel's junction rows and a new row beside ``F`` and the inner junction,
    which only add support).  Coordinates of that test: the inner tunnel at y in {0, 1}, its
    ``F`` at slice 5, its new rows along +y (left) or -y (right); the outer tunnel's junction
    and new section at x in {4, 5}, beyond y = 1 (left) or y = 0 (right)."""
    x = 5
    ys = (2, 3, 4) if turn == "left" else (-1, -2, -3)
    new_rows = [(a, y, z) for y in ys for a, z in ((x + 1, 0), (x + 1, 1), (x + 2, 0))]
    outer = [(a, y, z) for y in ys for a in (x - 1, x) for z in (0, 1)]
    f = [(x, 0, 0), (x, 0, 1), (x, 1, 0), (x, 1, 1)]
    junction = [(x + 2, 0, 0), (x + 2, 0, 1), (x + 2, 1, 0), (x + 1, 1, 0)]
    junction += [(x + 1, 0, 0), (x + 1, 0, 1)]
    mobile = [*f, (x + 1, 1, 1)]
    corner = (x + 2, 1, 1)
    assert _teardown_exists(junction + new_rows + outer, mobile, corner, set(mobile) | {corner})


def test_an_inner_tunnel_turning_one_slice_on_runs_into_the_outer_junction():
    """Why 2 slices on (one L-group of each junction row): the inner tunnel turning left one
    slice after the outer one (its junction at X+2, X+3) pushes its first module out into the
    outer junction's cells; the authority refuses the move that would put it there."""
    move = Moves(side_by_side(X + 3))
    a = Tunnel(move, 0, X + 2, PY)
    a.straight_slice(X + 2)
    with pytest.raises(AssertionError, match="occupied"):
        a.left_junction_row()
