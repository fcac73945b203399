"""The world's flat occupancy grid agrees with ``occ`` wherever the hot paths read it,
and the authority's memo of its latest "possible" judgement never outlives a change."""

from __future__ import annotations

import pickle
import random

from robomotion_actors.physics.authority import ALREADY_MOVED, Authority
from robomotion_actors.physics.lattice import DELTA, pack, unpack
from robomotion_actors.physics.rules import OCCUPIED, SLIDE
from robomotion_actors.physics.world import World


def _agrees(world: World) -> None:
    """``at`` and ``in`` answer as ``occ`` does, on every module's cell and its neighbours."""
    for c in world.pos:
        for d in (0, *DELTA, 2 * DELTA[0], 3 * DELTA[2], 2 * DELTA[4]):
            assert world.at(c + d) == world.occ.get(c + d, -1)
            assert (c + d in world) == (c + d in world.occ)


def test_the_grid_follows_relocations_even_far_out_of_its_box():
    cells = [(x, y, z) for x in range(3) for y in range(3) for z in range(3)]
    world = World(cells)
    _agrees(world)
    rng = random.Random(5)
    for _ in range(300):
        mid = rng.randrange(world.n)
        x, y, z = unpack(world.pos[mid])
        # short hops, and now and then a jump far out of the box (it must grow)
        far = rng.random() < 0.05
        step = 40 if far else 1
        dest = pack(
            x + rng.randint(-step, step), y + rng.randint(-step, step), z + rng.randint(0, step)
        )
        if dest in world.occ:
            continue
        world.relocate(mid, dest)
        assert world.at(dest) == mid
        _agrees(world)
    assert world.version > 0
    # cells below the ground and far away are empty
    assert world.at(pack(0, 0, 0) - DELTA[4]) == -1
    assert world.at(pack(10_000, -10_000, 5)) == -1


def test_a_world_pickles_with_what_shares_its_positions():
    world = World([(0, 0, 0), (1, 0, 0), (1, 1, 0)])
    world.relocate(0, pack(50, 0, 0))
    holder = {"pos": world.pos, "occ": world.occ, "world": world}
    back = pickle.loads(pickle.dumps(holder))
    w = back["world"]
    assert back["pos"] is w.pos and back["occ"] is w.occ
    assert (w.n, w.sum_x, w.version) == (world.n, world.sum_x, world.version)
    _agrees(w)
    w.relocate(1, pack(2, 0, 0))  # still a working world
    assert w.at(pack(2, 0, 0)) == 1 and w.at(pack(1, 0, 0)) == -1


def test_a_move_judged_possible_is_judged_again_after_any_change():
    # two modules on the ground, side by side; a third will take the target cell
    world = World([(0, 0, 0), (1, 0, 0), (5, 5, 0)])
    auth = Authority(world)
    auth.begin_step(1)
    assert auth.check(1, 0, SLIDE) is None  # +x from (1, 0, 0): possible
    world.relocate(2, pack(2, 0, 0))  # (outside the authority, the target is now taken)
    assert auth.check(1, 0, SLIDE) == OCCUPIED
    assert auth.request(1, 0, SLIDE) == OCCUPIED
    world.relocate(2, pack(5, 5, 0))
    assert auth.check(1, 0, SLIDE) is None
    assert auth.request(1, 0, SLIDE) is None  # granted and applied
    assert world.at(pack(2, 0, 0)) == 1
    assert auth.check(1, 0, SLIDE) == ALREADY_MOVED  # the same module, the same step
    auth.end_step(1)
    auth.begin_step(2)
    assert auth.check(1, 1, SLIDE) is None  # back along -x: possible in a new step


def test_a_world_far_from_solid_keeps_no_grid_and_answers_from_occ():
    """A ring of 20,000 modules spans a box of about 5,000 x 5,000 cells: a grid over it
    would cost gigabytes, so none is kept, and every lookup is ``occ``'s; a solid cube keeps
    one, and so does a ring small enough for the floor."""
    n = 20_000
    w = n // 4
    ring = [(x, 0, 0) for x in range(w)] + [(w - 1, y, 0) for y in range(1, w)]
    ring += [(x, w - 1, 0) for x in range(w - 2, -1, -1)] + [(0, y, 0) for y in range(w - 2, 0, -1)]
    world = World(ring)
    assert not world._dense and len(world.grid) == 0
    _agrees(world)
    world.relocate(0, pack(0, 0, 1))  # still read from occ
    _agrees(world)
    cube = World([(x, y, z) for x in range(10) for y in range(10) for z in range(10)])
    assert cube._dense and len(cube.grid) >= 1000
    _agrees(cube)
    small = World([(x, 0, 0) for x in range(40)] + [(0, y, 0) for y in range(1, 40)])
    assert small._dense
    _agrees(small)
