"""The move rules of the sliding-cube model (SPEC 2), legal and illegal, one rule at a time.

``legality(occ, c, d, kind, b)`` reads occupancy only (packed cell -> module id) and answers
``None`` for a legal move or the reason for an illegal one.  Every world here is a handful of
cells written out in full, well above the ground unless the ground is the point.
"""

from __future__ import annotations

import pytest

from robomotion_actors.physics.lattice import (
    FACE_NAMES,
    FACES,
    HORIZONTAL,
    NY,
    NZ,
    PERPENDICULAR,
    PX,
    PY,
    PZ,
    VECTORS,
    pack,
)
from robomotion_actors.physics.rules import (
    BELOW_GROUND,
    CONVEX,
    CORNER_BLOCKED,
    NO_PIVOT,
    NO_SURFACE,
    NOT_PERPENDICULAR,
    NOTHING_TO_PULL,
    NOTHING_TO_PUSH,
    OCCUPIED,
    PULL,
    PUSH,
    PUSH_BLOCKED,
    SLIDE,
    UNKNOWN_KIND,
    has_surface,
    legality,
)

Cell = tuple[int, int, int]
HIGH: Cell = (10, 10, 10)  # far from the ground: only modules can be surfaces here


def world(*cells: Cell) -> dict[int, int]:
    """Occupancy of the given cells, module ids in order."""
    return {pack(*c): i for i, c in enumerate(cells)}


def plus(c: Cell, *faces: int) -> Cell:
    """``c`` moved one unit along each of ``faces``."""
    x, y, z = c
    for f in faces:
        dx, dy, dz = VECTORS[f]
        x, y, z = x + dx, y + dy, z + dz
    return (x, y, z)


def why(occ: dict[int, int], c: Cell, d: int, kind: str = SLIDE, b: int | None = None):
    return legality(occ, pack(*c), d, kind, b)


ORIENTATIONS = [
    pytest.param(d, e, id=f"move{FACE_NAMES[d]}-along{FACE_NAMES[e]}")
    for d in FACES
    for e in PERPENDICULAR[d]
]

# -- slide ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("d", "e"), ORIENTATIONS)
def test_a_slide_along_a_flat_surface_of_two_modules_is_legal_in_every_orientation(d, e):
    """Floors, walls and ceilings alike: two modules at c+e and c+d+e carry a slide along d."""
    c = HIGH
    occ = world(c, plus(c, e), plus(c, d, e))
    assert why(occ, c, d) is None


@pytest.mark.parametrize(("d", "e"), ORIENTATIONS)
def test_half_a_surface_is_no_surface(d, e):
    """One module beside the start, or one beside the target, is not enough to slide on."""
    c = HIGH
    assert why(world(c, plus(c, e)), c, d) == NO_SURFACE
    assert why(world(c, plus(c, d, e)), c, d) == NO_SURFACE


def test_a_module_slides_along_the_underside_of_a_surface_above_it():
    """Hanging under a ceiling of two modules, a module may slide along it (the rule allows it)."""
    c = (0, 0, 3)
    occ = world(c, (0, 0, 4), (1, 0, 4))
    assert why(occ, c, PX) is None
    assert has_surface(occ, pack(*c), PX)


def test_a_module_slides_up_and_down_a_wall():
    """A vertical slide needs a wall: one module beside the start and one beside the target."""
    c = (0, 0, 1)
    occ = world(c, (1, 0, 1), (1, 0, 2), (1, 0, 0))
    assert why(occ, c, PZ) is None
    assert why(occ, c, NZ) is None


def test_a_slide_off_the_end_of_a_surface_is_denied():
    """The target cell must have its own surface module: sliding past the edge is not a slide."""
    c = (0, 0, 1)
    occ = world(c, (0, 0, 0))  # one module below, nothing below the target
    assert why(occ, c, PX) == NO_SURFACE


@pytest.mark.parametrize("d", HORIZONTAL, ids=[FACE_NAMES[f] for f in HORIZONTAL])
def test_the_ground_is_a_surface_for_horizontal_slides_at_height_zero(d):
    """At z = 0 a lone module may slide in any horizontal direction: the ground carries it."""
    c = (0, 0, 0)
    assert why(world(c), c, d) is None


@pytest.mark.parametrize("d", HORIZONTAL, ids=[FACE_NAMES[f] for f in HORIZONTAL])
def test_the_ground_does_not_carry_a_module_at_height_one(d):
    """One cell up, a module with nothing around it has no surface."""
    c = (0, 0, 1)
    assert why(world(c), c, d) == NO_SURFACE


def test_the_ground_is_no_wall_for_a_vertical_slide():
    """The ground is perpendicular to horizontal moves only: at z = 0 a lone module cannot rise."""
    c = (0, 0, 0)
    assert why(world(c), c, PZ) == NO_SURFACE


@pytest.mark.parametrize("d", FACES, ids=FACE_NAMES)
def test_a_slide_into_an_occupied_cell_is_denied(d):
    """A cell holds one module: the target of a slide must be empty."""
    c = HIGH
    e = PERPENDICULAR[d][0]
    occ = world(c, plus(c, e), plus(c, d, e), plus(c, d))
    assert why(occ, c, d) == OCCUPIED


def test_no_move_goes_below_the_ground():
    """At z = 0, a slide, a push or a pull downwards is denied as below ground."""
    c = (0, 0, 0)
    occ = world(c, (1, 0, 0), (1, 0, 1), (0, 0, 1))
    for kind in (SLIDE, PUSH, PULL):
        assert why(occ, c, NZ, kind) == BELOW_GROUND


def test_a_slide_down_to_the_ground_along_a_wall_is_legal():
    """Going down is fine as long as the target is at z >= 0."""
    c = (0, 0, 1)
    occ = world(c, (1, 0, 1), (1, 0, 0))
    assert why(occ, c, NZ) is None


# -- push -------------------------------------------------------------------------------------


def test_a_push_moves_the_module_ahead_when_the_cell_beyond_is_empty():
    """On the ground, m pushes p from c + d to c + 2d."""
    occ = world((0, 0, 0), (1, 0, 0))
    assert why(occ, (0, 0, 0), PX, PUSH) is None


def test_the_pushed_module_needs_no_surface_of_its_own():
    """m has a surface; p is pushed out over empty space and that is allowed."""
    m = (0, 0, 1)
    occ = world(m, (1, 0, 1), (0, 0, 0), (1, 0, 0))  # nothing under (2, 0, 1)
    assert why(occ, m, PX, PUSH) is None
    assert not has_surface(occ, pack(1, 0, 1), PX)


def test_a_push_needs_the_cell_beyond_the_pushed_module_empty():
    """c + 2d occupied: the push is blocked."""
    occ = world((0, 0, 0), (1, 0, 0), (2, 0, 0))
    assert why(occ, (0, 0, 0), PX, PUSH) == PUSH_BLOCKED


def test_pushing_with_nothing_ahead_is_denied():
    """A push needs a module in c + d."""
    assert why(world((0, 0, 0)), (0, 0, 0), PX, PUSH) == NOTHING_TO_PUSH


def test_the_pusher_itself_needs_a_surface():
    """As a slide: a pusher hanging in the air cannot push."""
    occ = world((0, 0, 2), (1, 0, 2))
    assert why(occ, (0, 0, 2), PX, PUSH) == NO_SURFACE


def test_a_push_may_not_drive_the_pushed_module_below_the_ground():
    """m at z = 1 pushing down onto a module at z = 0 would put it at z = -1."""
    m = (0, 0, 1)
    occ = world(m, (0, 0, 0), (1, 0, 1), (1, 0, 0))
    assert why(occ, m, NZ, PUSH) == BELOW_GROUND


def test_a_push_up_a_wall_is_legal():
    """m on a wall pushes the module above it one cell higher."""
    m = (0, 0, 0)
    occ = world(m, (0, 0, 1), (1, 0, 0), (1, 0, 1))
    assert why(occ, m, PZ, PUSH) is None


# -- pull -------------------------------------------------------------------------------------


def test_a_pull_brings_the_module_behind_into_the_cell_left():
    """On the ground, m moves to c + d and q follows from c - d into c."""
    occ = world((1, 0, 0), (0, 0, 0))
    assert why(occ, (1, 0, 0), PX, PULL) is None


def test_the_pulled_module_needs_no_surface_of_its_own():
    """q hangs out in the air behind m; m has a surface; the pull is legal."""
    m = (1, 0, 1)
    occ = world(m, (0, 0, 1), (1, 0, 0), (2, 0, 0))  # nothing under q at (0, 0, 1)
    assert why(occ, m, PX, PULL) is None
    assert not has_surface(occ, pack(0, 0, 1), PX)


def test_pulling_with_nothing_behind_is_denied():
    """A pull needs a module in c - d."""
    assert why(world((0, 0, 0)), (0, 0, 0), PX, PULL) == NOTHING_TO_PULL


def test_a_pull_needs_an_empty_target():
    """The puller moves to c + d, so c + d must be empty."""
    occ = world((1, 0, 0), (0, 0, 0), (2, 0, 0))
    assert why(occ, (1, 0, 0), PX, PULL) == OCCUPIED


def test_the_puller_needs_a_surface():
    """As a slide: a puller with no surface cannot pull."""
    occ = world((1, 0, 2), (0, 0, 2))
    assert why(occ, (1, 0, 2), PX, PULL) == NO_SURFACE


# -- convex transitions (baselines only) -------------------------------------------------------


def test_a_convex_transition_turns_around_the_edge_of_a_pivot():
    """Pivot in c + a, corner c + b empty, target c + a + b empty: legal (for the rules)."""
    c = (0, 0, 1)  # on top of the pivot at (0, 0, 0), turning over its +x edge
    occ = world(c, (0, 0, 0))
    assert why(occ, c, NZ, CONVEX, PX) is None


def test_a_convex_transition_needs_a_pivot():
    """Nothing in c + a: no edge to turn around."""
    c = (0, 0, 1)
    assert why(world(c), c, NZ, CONVEX, PX) == NO_PIVOT


def test_a_convex_transition_needs_the_corner_cell_empty():
    """The module sweeps through c + b: it must be free."""
    c = (0, 0, 1)
    occ = world(c, (0, 0, 0), (1, 0, 1))
    assert why(occ, c, NZ, CONVEX, PX) == CORNER_BLOCKED


def test_a_convex_transition_needs_the_target_empty():
    """The target c + a + b must be empty."""
    c = (0, 0, 1)
    occ = world(c, (0, 0, 0), (1, 0, 0))
    assert why(occ, c, NZ, CONVEX, PX) == OCCUPIED


def test_a_convex_transition_needs_perpendicular_faces():
    """a and b on the same axis, or b missing, is no corner at all."""
    c = (0, 0, 1)
    occ = world(c, (0, 0, 0))
    assert why(occ, c, NZ, CONVEX, PZ) == NOT_PERPENDICULAR
    assert why(occ, c, NZ, CONVEX, NZ) == NOT_PERPENDICULAR
    assert why(occ, c, NZ, CONVEX, None) == NOT_PERPENDICULAR


def test_a_convex_transition_never_goes_below_the_ground():
    """At z = 0, turning downwards around a pivot beside the module is below ground."""
    c = (0, 0, 0)
    occ = world(c, (1, 0, 0))
    assert why(occ, c, PX, CONVEX, NZ) == BELOW_GROUND


def test_a_convex_transition_in_a_horizontal_plane_is_legal():
    """Around a vertical edge: pivot at +x, turning towards +y."""
    c = (0, 0, 0)
    occ = world(c, (1, 0, 0))
    assert why(occ, c, PX, CONVEX, PY) is None
    assert why(world(c, (1, 0, 0), (0, 1, 0)), c, PX, CONVEX, PY) == CORNER_BLOCKED
    assert why(world(c, (1, 0, 0), (1, 1, 0)), c, PX, CONVEX, PY) == OCCUPIED


# -- anything else -----------------------------------------------------------------------------


def test_an_unknown_kind_of_move_is_denied():
    """Nothing else moves a module: there are four kinds of move and no fifth."""
    occ = world((0, 0, 0))
    assert why(occ, (0, 0, 0), PX, "teleport") == UNKNOWN_KIND


def test_the_rules_do_not_depend_on_module_ids():
    """Occupancy is all that counts: renumbering the modules changes no answer."""
    cells = [(0, 0, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0)]
    a = world(*cells)
    b = {cell: 100 - mid for cell, mid in a.items()}
    for c in cells:
        for d in FACES:
            for kind in (SLIDE, PUSH, PULL):
                assert why(a, c, d, kind) == why(b, c, d, kind)
        assert why(a, c, NY, CONVEX, PX) == why(b, c, NY, CONVEX, PX)


def test_a_module_is_not_its_own_surface_or_partner():
    """A lone module high in the air can do nothing at all."""
    c = HIGH
    occ = world(c)
    for d in FACES:
        assert why(occ, c, d, SLIDE) == NO_SURFACE
        assert why(occ, c, d, PUSH) == NOTHING_TO_PUSH
        assert why(occ, c, d, PULL) == NOTHING_TO_PULL
    for a in FACES:
        for b in PERPENDICULAR[a]:
            assert why(occ, c, a, CONVEX, b) == NO_PIVOT
