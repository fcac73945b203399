"""Front assembly bottom-up (paper, Algorithm 5 and Theorem 1) and the front-skew figure.

A true-frontend starts a new L-group ahead only once it rests on the ground or on a complete
column, and the column to its left is complete; a complete front L-group whose column below is
complete says so upwards and to the right.  The ``front_skew`` figure (checks/monitors/skew.py)
measures the result from the world alone: how far a tunnel's L-mains reach past those of any
tunnel below it.
"""

from __future__ import annotations

import pytest
from test_roles import FRAME, FakeContext, asks_of

from robomotion_actors.checks.monitors import FrontSkewMonitor
from robomotion_actors.physics.lattice import NY, NZ, PX, PY, PZ, pack
from robomotion_actors.roles import LChild1, LMain
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import box
from robomotion_actors.transport import Faults

UPPER = o.HAS_BELOW  # an L-group of the second floor of a lone stack


def told_of(ctx: FakeContext, kind: int) -> list[int]:
    return [face for face, k, _ in ctx.told if k == kind]


def test_a_true_frontend_above_an_unknown_column_asks_below_and_starts_nothing():
    """A module waits ahead, the L-group is complete, but whether the column below is complete
    is not known: it asks below (ASM-READY, with its count of reversals) and starts nothing."""
    main = LMain(*FRAME, o.TRUE_FRONT, o.initial_flags(UPPER), initialized=True)
    ctx = FakeContext(touching={PX, PY, PZ, NZ})
    main.on_tick(ctx)
    assert (NZ, o.ASM_READY, (0,)) in ctx.asked
    assert asks_of(ctx, o.INIT_LMAIN) == []


def test_a_true_frontend_on_a_complete_column_starts_a_new_l_group_ahead():
    """The answer from below: the module ahead is asked to become an L-main, in this frame."""
    main = LMain(*FRAME, o.TRUE_FRONT, o.initial_flags(UPPER), initialized=True)
    main.on_reply(FakeContext(), NZ, o.ASM_READY, (0,))
    ctx = FakeContext(touching={PX, PY, PZ, NZ})
    main.on_tick(ctx)
    assert asks_of(ctx, o.INIT_LMAIN) == [PX]


def test_an_answer_given_in_the_other_direction_is_not_taken():
    """ASM-READY answered by an L-main that has reversed once more means nothing here."""
    main = LMain(*FRAME, o.TRUE_FRONT, o.initial_flags(UPPER), initialized=True)
    main.on_reply(FakeContext(), NZ, o.ASM_READY, (1,))
    ctx = FakeContext(touching={PX, PY, PZ, NZ})
    main.on_tick(ctx)
    assert asks_of(ctx, o.INIT_LMAIN) == []


def test_a_true_frontend_on_the_ground_needs_no_word_from_below():
    """On the ground floor the column below is complete by definition."""
    main = LMain(*FRAME, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    ctx = FakeContext(touching={PX, PY, PZ})
    main.on_tick(ctx)
    assert asks_of(ctx, o.INIT_LMAIN) == [PX]


def test_a_true_frontend_waits_for_the_column_to_its_left():
    """With a tunnel to its left, the ground floor asks that column and waits for its answer."""
    main = LMain(*FRAME, o.TRUE_FRONT, o.initial_flags(o.HAS_LEFT), initialized=True)
    ctx = FakeContext(touching={PX, PY, PZ})
    main.on_tick(ctx)
    assert asks_of(ctx, o.ASM_READY) == [NY] and asks_of(ctx, o.INIT_LMAIN) == []
    main.on_reply(FakeContext(), NY, o.ASM_READY, (0,))
    ctx = FakeContext(touching={PX, PY, PZ})
    main.on_tick(ctx)
    assert asks_of(ctx, o.INIT_LMAIN) == [PX]


def test_an_l_main_says_its_column_is_complete_only_when_it_is():
    """Asked from above: silent while an L-child has not answered, or while the column below is
    not known to be complete (it asks below itself); then it answers with its count."""
    incomplete = LMain(*FRAME, o.MIDDLE, o.initial_flags(0))
    assert incomplete.on_question(FakeContext(), PZ, o.ASM_READY, (0,)) is None
    upper = LMain(*FRAME, o.MIDDLE, o.initial_flags(UPPER), initialized=True)
    ctx = FakeContext(touching={NZ})
    assert upper.on_question(ctx, PZ, o.ASM_READY, (0,)) is None
    assert asks_of(ctx, o.ASM_READY) == [NZ]
    upper.on_reply(ctx, NZ, o.ASM_READY, (0,))
    assert upper.on_question(FakeContext(), PZ, o.ASM_READY, (0,)) == (0,)


def test_a_complete_front_l_group_on_a_complete_column_tells_above_and_right_once():
    """Complete, on the ground: a hint up and to the right (the questions stay the rule), and
    not again next turn."""
    main = LMain(*FRAME, o.ALT_FRONT, o.initial_flags(o.HAS_ABOVE | o.HAS_RIGHT), True)
    ctx = FakeContext(touching={PY, PZ})
    main.on_tick(ctx)
    assert sorted(told_of(ctx, o.ASM_READY)) == [PY, PZ]
    again = FakeContext(touching={PY, PZ})
    main.dirty = True
    main.on_tick(again)
    assert told_of(again, o.ASM_READY) == []


def test_an_incomplete_front_l_group_tells_nobody():
    """Until both L-children have answered INIT-LCHILD, no ASM-READY and no STOP-BEING-FRONTEND."""
    main = LMain(*FRAME, o.ALT_FRONT, o.initial_flags(o.HAS_ABOVE))
    ctx = FakeContext(touching={PY, PZ})
    main.on_start(ctx)
    main.on_tick(ctx)
    assert told_of(ctx, o.ASM_READY) == [] and asks_of(ctx, o.STOP_BEING_FRONTEND) == []


def test_an_l_child_relays_the_column_question_inwards_and_keeps_the_answer():
    """ASM-READY from above reaches L-child-1, which asks its L-main; once answered, the next
    copy from above is answered at once."""
    child = LChild1(o.MIDDLE, *FRAME)
    ctx = FakeContext(touching={NZ, PZ})
    assert child.on_question(ctx, PZ, o.ASM_READY, (0,)) is None
    assert asks_of(ctx, o.ASM_READY) == [NZ]
    child.on_reply(ctx, NZ, o.ASM_READY, (0,))
    assert child.on_question(FakeContext(), PZ, o.ASM_READY, (0,)) == (0,)


def test_an_l_child_with_nobody_beyond_answers_the_disassembly_question_itself():
    """DIS-READY from the L-main, and no module above L-child-1: no L-group to wait for."""
    child = LChild1(o.BACKEND, *FRAME)
    assert child.on_question(FakeContext(touching={NZ}), NZ, o.DIS_READY, (0,)) == (0,)
    ctx = FakeContext(touching={NZ, PZ})
    assert child.on_question(ctx, NZ, o.DIS_READY, (0,)) is None
    assert asks_of(ctx, o.DIS_READY) == [PZ]


# -- the figure --------------------------------------------------------------------------------


def lmains(cells):
    """Positions and role names of a few L-mains (and one free module that must not count)."""
    pos = [pack(*c) for c in cells] + [pack(9, 0, 2)]
    return pos, ["lmain"] * len(cells) + ["free"]


def test_front_skew_is_the_lead_of_a_tunnel_over_any_tunnel_below_it_at_either_end():
    """Floor 0 spans x 0..3, floor 1 x 0..4 (lead 1 at +x), floor 2 x 2..6: it leads floor 0
    by 3 at +x (not only floor 1 by 2); the free module far ahead is not a tunnel's front."""
    cells = [(x, 0, 0) for x in range(4)] + [(x, 0, 2) for x in range(5)]
    cells += [(x, 0, 4) for x in range(2, 7)]
    pos, names = lmains(cells)
    assert FrontSkewMonitor(pos, names).worst == 3


def test_front_skew_counts_a_tunnel_reaching_back_past_the_one_below():
    """Floor 1 reaching one slice further back (x = -1) than floor 0 is a skew of 1."""
    cells = [(x, 0, 0) for x in range(4)] + [(x, 0, 2) for x in range(-1, 4)]
    pos, names = lmains(cells)
    assert FrontSkewMonitor(pos, names).worst == 1


def test_front_skew_follows_role_changes_and_keeps_the_worst():
    """An L-main added ahead on floor 1 raises the skew; its leaving lowers ``now`` only."""
    cells = [(x, 0, 0) for x in range(4)] + [(x, 0, 2) for x in range(4)]
    pos, names = lmains(cells)
    pos.append(pack(5, 0, 2))
    names.append("free")
    monitor = FrontSkewMonitor(pos, names)
    assert monitor.now == monitor.worst == 0
    new = len(pos) - 1
    assert monitor.update([(new, "lmain")]) == 2
    assert monitor.update([(new, "free")]) == 0
    assert monitor.worst == 2


def test_front_skew_of_side_by_side_tunnels_is_not_a_skew():
    """Tunnels beside each other (y = 0 and y = 2) on the ground do not lead one another."""
    cells = [(x, 0, 0) for x in range(4)] + [(x, 2, 0) for x in range(6)]
    pos, names = lmains(cells)
    assert FrontSkewMonitor(pos, names).worst == 0


def test_front_skew_of_tunnels_along_y_is_measured_along_y():
    """A robot that has turned: its L-mains in rows of one x, side by side along y.  Floor 1
    reaching 2 rows further along +y than floor 0 is a skew of 2 (read along y: taken as
    tunnels along x, each row would be a tunnel of its own and the lead unseen)."""
    cells = [(5, y, 0) for y in range(4)] + [(5, y, 2) for y in range(6)]
    pos, names = lmains(cells)
    assert FrontSkewMonitor(pos, names).worst == 2


def test_front_skew_of_side_by_side_tunnels_along_y_is_not_a_skew():
    """Two tunnels along y on the ground (x = 5 and x = 7), one longer: not a skew."""
    cells = [(5, y, 0) for y in range(4)] + [(7, y, 0) for y in range(7)]
    pos, names = lmains(cells)
    assert FrontSkewMonitor(pos, names).worst == 0


def test_front_skew_does_not_compare_two_columns_of_new_sections_with_each_other():
    """After a turn of two columns (rows along y at x = 5 and x = 7, two floors): the inner
    column's floor 1 reaching one row further back than its floor 0 is a skew of 1 (read along
    x, floor 1's row y = 1 would hold both columns and floor 0's only one: a skew of 2), and
    none once both floors of each column end alike."""
    cells = [(5, y, z) for y in range(8) for z in (0, 2)]
    cells += [(7, y, 0) for y in range(2, 8)] + [(7, y, 2) for y in range(1, 8)]
    pos, names = lmains(cells)
    assert FrontSkewMonitor(pos, names).worst == 1
    cells.remove((7, 1, 2))
    pos, names = lmains(cells)
    assert FrontSkewMonitor(pos, names).worst == 0


def test_front_skew_follows_a_tunnel_that_turns_from_x_to_y():
    """Floors 0 and 1 along x to x = 3; then rows along +y from (4, 0) on both floors, floor 1
    running two rows ahead of floor 0: the skew is seen as the rows are added, and an L-main
    that gains a neighbour along y moves to the tunnel along y."""
    cells = [(x, 0, z) for x in range(4) for z in (0, 2)]
    pos, names = lmains(cells)
    monitor = FrontSkewMonitor(pos, names)
    assert monitor.now == 0
    new = [(4, y, 0) for y in range(3)] + [(4, y, 2) for y in range(5)]
    ids = []
    for c in new:
        pos.append(pack(*c))
        names.append("free")
        ids.append(len(pos) - 1)
    monitor = FrontSkewMonitor(pos, names)  # built with the new ones not yet L-mains
    for mid in ids:
        monitor.update([(mid, "lmain")])
    assert monitor.now == 2
    for mid in ids[3:][::-1][:2]:  # floor 1's two leading rows leave
        monitor.update([(mid, "free")])
    assert monitor.now == 0 and monitor.worst == 2


TALL_PAUSES = Faults(pause=0.1, pause_max=30)


@pytest.mark.parametrize("seed", [1, 2])
def test_a_tall_box_with_pauses_keeps_its_tunnels_within_one_slice(model, seed, simulate):
    """A box 4 x 2 x 16 (eight floors) with long pauses: before assembly went bottom-up, the
    top floor's front ran 2 slices ahead of the ground's (serial, seeds 1 and 2); now the front
    skew is at most 1, nothing is violated and the box still gets there."""
    _, outcome = simulate(
        box(4, 2, 16), model=model, seed=seed, goal=3, faults=TALL_PAUSES, max_steps=20_000
    )
    m = outcome.metrics
    assert m["reached"] and not m["deadlock"] and outcome.violations == []
    assert m["front_skew"] is not None and m["front_skew"] <= 1


def test_the_cube_test_reports_its_front_skew(simulate):
    """A cube of side 6 reports ``front_skew``, at most 1; without monitors it is not measured."""
    from robomotion_actors.runs.builders import cube

    _, outcome = simulate(cube(6), seed=1, goal=5)
    assert outcome.metrics["front_skew"] <= 1
    _, unmonitored = simulate(cube(4), seed=1, goal=3, monitor_every=0)
    assert unmonitored.metrics["front_skew"] is None
