"""What an L-main knows of its neighbours (docs/neighbours.md): sensed and told, never computed
from positions.  An oracle that reads the world (a test may; the roles may not) compares, at
every step of forward runs, reversals and turns, the bits that matter at that moment with the
geometry; and the rules one message at a time: an L-main given wrong bits still learns the
right ones, and the builder gives none.
"""

from __future__ import annotations

import asyncio

import pytest
from test_roles import FakeContext, asks_of

from robomotion_actors.physics.lattice import NY, NZ, PX, PY, PZ, VECTORS, pack, unpack
from robomotion_actors.roles import Free, LChild1, LChild2, LMain
from robomotion_actors.roles import orders as o
from robomotion_actors.roles.lchild import LChild
from robomotion_actors.roles.lmain import B_TELL, F_ASKED
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.scenario import Scenario

FRAME = (PX, PY, PZ)
NX_OF_PX = o.back(PX)  # INIT-LMAIN comes from behind


def _oracle(sim, sides, *, sideways: bool, nfwd: int | None = None):
    """A ``should_stop`` that checks, at every step boundary, every L-main's neighbour bits that
    matter then against the world, and writes down each disagreement (it never stops the run).
    ``sideways``: check left and right too (runs without a turn, where the lanes stay the start
    box's, side by side along ``y``).  ``nfwd``: after a turn to it, keep left and right of the
    new section's L-mains made by INIT-LMAIN (``beside``, checked by :func:`_beside` once the
    run is over: the new section's lanes are where its L-mains are at the end)."""
    _, b, c = sides
    lanes = {(y, z) for y in range(0, b, 2) for z in range(0, c, 2)}
    wrong: list[str] = []
    seen = {"steps": 0, "lmains": 0, "beside": []}

    def shift(cell, face, k=2):
        v = VECTORS[face]
        return (cell[0] + k * v[0], cell[1] + k * v[1], cell[2] + k * v[2])

    mains: dict[tuple, LMain] = {}
    at = mains.get

    def check() -> bool:
        seen["steps"] += 1
        mains.clear()
        for m in sim.runtime.modules:
            if isinstance(m.role, LMain):
                mains[unpack(sim.world.pos[m.id])] = m.role
        t = sim.runtime.t
        for cell, r in mains.items():
            seen["lmains"] += 1
            x, y, z = cell
            f = r.flags
            # Below: sensed where it is made, right at every step.
            if bool(f & o.HAS_BELOW) != (z > 0):
                wrong.append(f"t={t} {cell}: HAS_BELOW {bool(f & o.HAS_BELOW)}")
            if f & o.START or not r.complete:
                continue  # (the reports not in: nothing uses above or right yet)
            if type(r) is LMain and r.fwd == nfwd:
                seen["beside"].append((t, cell, r.side, f & (o.HAS_LEFT | o.HAS_RIGHT)))
            # Above: a level above exists (turns keep the levels).
            if bool(f & o.HAS_ABOVE) != (z + 2 < c):
                wrong.append(f"t={t} {cell} {type(r).__name__}: HAS_ABOVE {bool(f & o.HAS_ABOVE)}")
            if sideways and type(r) is LMain:
                # Left and right: the start box's lanes, side by side along the side axis.
                for face, bit in ((r.side, o.HAS_RIGHT), (o.back(r.side), o.HAS_LEFT)):
                    n = shift(cell, face)
                    if bool(f & bit) != ((n[1], n[2]) in lanes):
                        wrong.append(f"t={t} {cell}: bit {bit} {bool(f & bit)}")
            if type(r) is not LMain:
                continue
            # At the back: coming apart only after the L-groups above and to the right have
            # started to (DIS_UP, DIS_SIDE right); an L-child place left empty, or held by a
            # free module, has nobody beyond it to wait for (an L-group taken apart before it
            # was complete, after a reversal).
            faces = (r.up, r.side) if sideways else (r.up,)
            if r.phase >= B_TELL and r.status in (o.BACKEND, o.BACKEND_CLEAR):
                for face in faces:
                    child = sim.world.occ.get(pack(*shift(cell, face, 1)))
                    if child is None or not isinstance(sim.runtime.modules[child].role, LChild):
                        continue
                    n = at(shift(cell, face))
                    if n is None or type(n) is not LMain or n.fwd != r.fwd or n.rev != r.rev:
                        continue
                    if not (n.status in (o.BACKEND, o.BACKEND_CLEAR) and n.phase >= B_TELL):
                        wrong.append(f"t={t} {cell}: came apart before {shift(cell, face)}")
            # At the front: INIT-LMAIN asked only on the L-groups below and to the left.
            if r.status == o.TRUE_FRONT and r.phase == F_ASKED:
                checks = [(o.back(r.up), z > 0)]
                if sideways:
                    left = shift(cell, o.back(r.side))
                    checks.append((o.back(r.side), (left[1], left[2]) in lanes))
                for face, needed in checks:
                    if needed and at(shift(cell, face)) is None:
                        wrong.append(f"t={t} {cell}: built ahead with nobody at {face}")
        return False

    return check, wrong, seen


def _beside(sim, seen, nfwd: int) -> list[str]:
    """Left and right of the new section's L-mains made by INIT-LMAIN, at every step: a lane of
    the new section (where its L-mains stand along the new side axis at the end) two cells
    along ``-side`` (left), ``side`` (right)."""
    axis = 0 if VECTORS[nfwd][0] == 0 else 1  # the new side axis: x for a section along y
    rows = {
        unpack(sim.world.pos[m.id])[axis]
        for m in sim.runtime.modules
        if isinstance(m.role, LMain) and m.role.fwd == nfwd
    }
    wrong = []
    for t, cell, side, f in seen["beside"]:
        v = VECTORS[side][axis]
        right = o.HAS_RIGHT if cell[axis] + 2 * v in rows else 0
        left = o.HAS_LEFT if cell[axis] - 2 * v in rows else 0
        if f != right | left:
            wrong.append(f"t={t} {cell}: left/right {f}, lanes at {sorted(rows)}")
    return wrong


def _run(
    sides,
    tmp_path,
    *,
    model="serial",
    drop=0.0,
    seed=1,
    route=None,
    control=(),
    goal=None,
    sideways=True,
    nfwd=None,
):
    spec = {
        "world": {"shape": "box", "sides": list(sides)},
        "run": {"model": model, "seed": seed, "max_steps": 3000},
        "faults": {"drop": drop} if drop else {},
        "control": list(control),
    }
    if route:
        spec["route"] = route
    if goal is not None:
        spec["run"]["goal"] = goal
    sim = Scenario.from_dict(spec).to_simulation()
    check, wrong, seen = _oracle(sim, sides, sideways=sideways, nfwd=nfwd)
    outcome = asyncio.run(sim.run(should_stop=check))
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1, m
    assert seen["steps"] > 20 and seen["lmains"] > 0
    if nfwd is not None:
        assert seen["beside"], "no L-main of the new section seen"
        wrong += _beside(sim, seen, nfwd)
    assert wrong == [], wrong[:10]
    return m


MODELS = [("serial", 0.0), ("synchronous", 0.3), ("asynchronous", 0.3)]
MODEL_IDS = ["serial", "synchronous-drop", "asynchronous-drop"]


@pytest.mark.parametrize(("model", "drop"), MODELS, ids=MODEL_IDS)
def test_forward_every_l_main_knows_its_neighbours_at_every_step(model, drop, tmp_path):
    """Box 6 x 4 x 4 (two by two tunnels) forward: every bit that matters agrees with the
    geometry at every step, in every model, with message loss too."""
    _run((6, 4, 4), tmp_path, model=model, drop=drop, goal=4)


@pytest.mark.parametrize(("model", "drop"), MODELS, ids=MODEL_IDS)
def test_reversals_keep_every_l_main_s_neighbours_right(model, drop, tmp_path):
    """Box 6 x 4 x 4 reversed twice: after each reversal the backs and fronts swap, and the
    bits still agree with the geometry at every step."""
    control = [{"request": "reverse", "at": 15}, {"request": "reverse", "at": 45}]
    _run((6, 4, 4), tmp_path, model=model, drop=drop, goal=3, control=control)


TURN_RUNS = [
    ((8, 2, 2), "turn-left", "+y", 7, "serial", 0.0),  # configs/lroute.toml
    ((8, 4, 4), "turn-left", "+y", 5, "serial", 0.0),  # configs/lroute_2x2.toml
    ((8, 4, 4), "turn-right", "-y", 3, "synchronous", 0.3),
    ((8, 6, 2), "turn-left", "+y", 3, "serial", 0.3),  # three side by side
    ((8, 2, 4), "turn-right", "-y", 3, "asynchronous", 0.3),
]


@pytest.mark.parametrize(
    ("sides", "kind", "leg", "first", "model", "drop"),
    TURN_RUNS,
    ids=["lroute", "lroute_2x2", "2x2-right", "3-wide", "stacked-right"],
)
def test_turns_give_the_new_section_s_l_mains_the_right_neighbours(
    sides, kind, leg, first, model, drop, tmp_path
):
    """L-shaped routes: below and above agree with the geometry at every step for every L-main
    of either section and of the junction; the backs come apart top-down and the fronts build
    bottom-up in the new frame as in the old; left and right of the new section's L-mains made
    by INIT-LMAIN are its lanes (the junction's own rows and the old section's inner L-groups
    keep what the turn protocol gives them, docs/turns.md)."""
    route = [{"direction": "+x", "length": first}, {"direction": leg, "length": 8}]
    control = [{"request": kind, "at_distance": first - 1}]
    nfwd = PY if leg == "+y" else NY
    m = _run(
        sides,
        tmp_path,
        model=model,
        drop=drop,
        route=route,
        control=control,
        sideways=False,
        nfwd=nfwd,
    )
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]


def test_the_cube_of_side_8_turns_with_every_l_main_knowing_its_neighbours(tmp_path):
    """The cube of side 8 (four by four tunnels) turns left: the oracle holds at every step."""
    route = [{"direction": "+x", "length": 3}, {"direction": "+y", "length": 8}]
    control = [{"request": "turn-left", "at_distance": 2}]
    m = _run((8, 8, 8), tmp_path, route=route, control=control, sideways=False, nfwd=PY)
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]


# -- the rules, one message at a time -----------------------------------------------------------


def test_the_builder_gives_no_l_main_any_neighbour():
    """The start box: every L-main starts with no neighbour bit and no check passed, only
    ``START`` (its own senses and its L-children's reports to come)."""
    layout = box(4, 4, 4)
    mains = [r for r in layout.roles if isinstance(r, LMain)]
    assert len(mains) == 16 and all(r.flags == o.START for r in mains)


def test_an_l_main_of_the_start_box_senses_left_and_below_and_asks_its_l_children():
    """Above the ground, with a module at its left face: HAS_BELOW and HAS_LEFT (told: what
    touches it there in the start box is the left neighbour); both L-children asked for their
    report, the L-group staying complete."""
    main = LMain(*FRAME, o.MIDDLE, o.START, initialized=True)
    ctx = FakeContext(touching={NY, PY, PZ}, ground=False)
    main.on_start(ctx)
    f = main.flags
    assert f & o.HAS_BELOW and not f & o.ASM_BELOW
    assert f & o.HAS_LEFT and f & o.LEFT_TOLD and not f & o.ASM_LEFT
    assert sorted(asks_of(ctx, o.INIT_LCHILD)) == [PY, PZ] and main.complete
    main.on_reply(ctx, PZ, o.INIT_LCHILD, (0,))  # nobody above L-child-1
    main.on_reply(ctx, PY, o.INIT_LCHILD, (1,))  # somebody beside L-child-2
    f = main.flags
    assert not f & o.HAS_ABOVE and f & o.DIS_UP and f & o.HAS_RIGHT and not f & o.DIS_SIDE
    assert not f & o.START


def test_a_start_front_builds_nothing_before_its_l_children_have_reported():
    """A true-frontend of the start box on the ground, the leftmost, a module ahead: no
    INIT-LMAIN (nor hint) until both reports are in, then INIT-LMAIN with what they said."""
    main = LMain(*FRAME, o.TRUE_FRONT, o.START, initialized=True)
    ctx = FakeContext(touching={PX, PY, PZ})
    main.on_start(ctx)
    main.on_tick(ctx)
    assert asks_of(ctx, o.INIT_LMAIN) == []
    main.on_reply(ctx, PZ, o.INIT_LCHILD, (1,))
    main.on_reply(ctx, PY, o.INIT_LCHILD, (0,))
    later = FakeContext(touching={PX, PY, PZ})
    main.on_tick(later)
    (body,) = [a[2] for a in later.asked if a[1] == o.INIT_LMAIN]
    assert body[3] == o.HAS_ABOVE  # above: the report; no right; no left; below: not handed on


def test_a_new_l_main_senses_below_whatever_its_builder_said():
    """INIT-LMAIN saying HAS_BELOW to a module on the ground, or nothing to one above it: the
    new L-main knows which it is (it waits for a column below only where there is one)."""
    for neighbours, ground in ((o.HAS_BELOW, True), (0, False)):
        free = Free()
        ctx = FakeContext(ground=ground)
        free.on_question(ctx, NX_OF_PX, o.INIT_LMAIN, (*FRAME, neighbours, 0))
        (main,) = ctx.became
        main.on_start(ctx)
        assert bool(main.flags & o.HAS_BELOW) is not ground
        assert bool(main.flags & o.ASM_BELOW) is ground


def test_left_is_handed_on_only_as_the_left_neighbour_told_it():
    """A true-frontend with HAS_LEFT whose ASM_LEFT was not told by the left (here: set by hand)
    hands on no HAS_LEFT; told by the left neighbour (its reply), it does."""
    flags = o.initial_flags(o.HAS_LEFT) | o.ASM_LEFT  # as if inherited, never confirmed
    main = LMain(*FRAME, o.TRUE_FRONT, flags, initialized=True)
    ctx = FakeContext(touching={PX, PY, PZ})
    main.on_tick(ctx)
    (body,) = [a[2] for a in ctx.asked if a[1] == o.INIT_LMAIN]
    assert not body[3] & o.HAS_LEFT
    told = LMain(*FRAME, o.TRUE_FRONT, o.initial_flags(o.HAS_LEFT), initialized=True)
    ctx = FakeContext(touching={PX, PY, PZ})
    told.on_tick(ctx)
    assert asks_of(ctx, o.INIT_LMAIN) == [] and asks_of(ctx, o.ASM_READY) == [NY]
    told.on_reply(ctx, NY, o.ASM_READY, (0,))
    again = FakeContext(touching={PX, PY, PZ})
    told.on_tick(again)
    (body,) = [a[2] for a in again.asked if a[1] == o.INIT_LMAIN]
    assert body[3] & o.HAS_LEFT


def test_a_backend_hears_from_its_l_children_who_is_beyond_them():
    """Made a backend, an L-main given HAS_ABOVE and HAS_RIGHT where nobody is (a wrong
    inheritance) learns it from the INIT-LCHILD replies: nothing to wait for; one given
    neither, with the level above there, learns that one (and waits for it)."""
    main = LMain(*FRAME, o.MIDDLE, o.initial_flags(o.HAS_ABOVE | o.HAS_RIGHT), initialized=True)
    ctx = FakeContext(touching={PY, PZ})
    main.on_question(ctx, o.back(PX), o.BECOME_BACKEND, (0,))
    assert main.status == o.BACKEND and not main.flags & (o.DIS_UP | o.DIS_SIDE)
    main.on_reply(ctx, PZ, o.INIT_LCHILD, (0,))
    main.on_reply(ctx, PY, o.INIT_LCHILD, (0,))
    assert main.flags & o.DIS_UP and main.flags & o.DIS_SIDE
    lone = LMain(*FRAME, o.MIDDLE, o.initial_flags(0), initialized=True)
    assert lone.flags & o.DIS_UP
    lone.on_question(ctx, o.back(PX), o.BECOME_BACKEND, (0,))
    lone.on_reply(ctx, PZ, o.INIT_LCHILD, (1,))
    assert lone.flags & o.HAS_ABOVE and not lone.flags & o.DIS_UP


def test_an_l_child_reports_what_touches_it_outward():
    """The INIT-LCHILD reply: L-child-1 senses up, L-child-2 to the side."""
    body = (o.LCHILD1, o.MIDDLE, *FRAME, 0)
    assert LChild1(o.MIDDLE, *FRAME).on_question(
        FakeContext(touching={PZ}), NZ, o.INIT_LCHILD, body
    ) == (1,)
    assert LChild2(o.MIDDLE, *FRAME).on_question(
        FakeContext(touching={PZ}), NY, o.INIT_LCHILD, body
    ) == (0,)


def test_a_question_from_above_tells_an_l_main_of_the_level_above():
    """ASM-READY relayed down by L-child-1: the level above is there, whatever the L-main was
    given."""
    main = LMain(*FRAME, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    main.on_question(FakeContext(touching={PY, PZ}), PZ, o.ASM_READY, (0,))
    assert main.flags & o.HAS_ABOVE and not main.flags & o.DIS_UP


def test_an_l_child_place_left_empty_counts_as_its_report():
    """A start-box L-main reversed before its L-children reported, one place left empty: that
    report will never come, and it does not wait for it."""
    main = LMain(*FRAME, o.ALT_FRONT, o.START, initialized=True, rev=1)
    main.phase = 2  # F_REVERSED: was a backend
    ctx = FakeContext(touching={PY})
    main._reverse(ctx, 2, -1)
    assert main.status == o.BACKEND and not main.flags & o.START_UP and main.flags & o.START_SIDE
