"""CHANGE-DIRECTION of four or more tunnels side by side in a short robot (docs/turns.md, "Four or
more side by side in a short robot", "Swept again: stacked tunnels around a turn, and short
robots").  A right turn of box 4 x 8 x 4 (four by two tunnels, four slices long) stopped: the
inner lanes of a right turn run ahead of the outer one, their backs too, and in a short robot an
inner lane's L-group at the decider's slice can be its backend, which said no to the prep across;
the decider passed slice after slice, and a tentative hold left by a prep of a slice passed kept
an upper lane's front short of the next.  A backend now passes the prep on to its front as a
middle L-group does (tests/test_steer_around_turns.py, one message at a time).

A robot shorter than six slices or than its tunnels side by side was refused a turn of four or
more side by side (box 4 x 8 x 8, serial, drop 0.3, seed 2, right, had stopped: an inner lane's
back past the slice where it was asked across).  With the later fixes a line turned clean at
any length (four to sixteen side by side, four and six slices long) and so did four by two four
long, but twelve by two four and six long stopped (boxes 4 x 24 x 4, 6 x 24 x 4), and so did a
second turn of six side by side four long; so a line turns at any length, and a robot two or
more high, or around its turn, in one at least as long as its tunnels side by side
(tests/test_turns.py, docs/turns.md "Swept again: stacked tunnels around a turn, and short
robots").

Whole runs in every execution model, with and without message loss, every move checked by the
authority and the monitors and the trace by ``robomotion trace verify`` (the checks:
tests/test_turns_wideN.py :func:`check_turned`).
"""

from __future__ import annotations

import pytest
from test_turns_wideN import IDS, MODELS, TURNS, check_turned, turned_route


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_four_by_two_tunnels_six_slices_long_turn_and_travel_on_aligned(
    model, faults, kind, leg, tmp_path
):
    """Box 6 x 8 x 4 (refused before: four or more side by side turned only in a robot eight
    slices long), +x 3, then 8 along the new axis: lane ``k``'s junctions at ``d + 2 k``, both
    levels of each at one slice, and afterwards each of the eight tunnels in its own
    cross-section of the new frame, their ends at most three rows apart."""
    sides = (6, 8, 4)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=3)


# The three models, message loss in one: the cheapest shape taken since (four by two, four long).
SHORT = [("serial", {}), ("synchronous", {}), ("asynchronous", {"drop": 0.3})]


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(
    ("model", "faults"), SHORT, ids=["serial", "synchronous", "asynchronous-drop-0.3"]
)
def test_four_by_two_tunnels_four_slices_long_turn_and_travel_on_aligned(
    model, faults, kind, leg, tmp_path
):
    """Box 4 x 8 x 4 (refused before: four or more side by side turned only in a robot at least
    six slices long; its right turn had stopped before the later fixes), +x 3,
    then 8 along the new axis: lane ``k``'s junctions at ``d + 2 k``, both levels of each at one
    slice, and afterwards each of the eight tunnels in its own cross-section of the new frame,
    their ends at most three rows apart."""
    sides = (4, 8, 4)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=3)
