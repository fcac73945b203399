"""CHANGE-DIRECTION of four or more tunnels side by side in a short robot (docs/turns.md, "Four or
more side by side in a short robot").  A right turn of box 4 x 8 x 4 (four by two tunnels, four
slices long) stopped: the inner lanes of a right turn run ahead of the outer one, their backs too,
and in a short robot an inner lane's L-group at the decider's slice can be its backend, which said
no to the prep across; the decider passed slice after slice, and a tentative hold left by a prep
of a slice passed kept an upper lane's front short of the next.  A backend now passes the prep on
to its front as a middle L-group does (tests/test_steer_around_turns.py, one message at a time).

A robot at least six slices long and at least as long as its tunnels side by side is taken
(swept clean); a shorter one is still refused: an inner lane's back can then pass the slices
where the lanes are asked across, and nobody of that lane answers (box 4 x 8 x 8, serial, drop
0.3, seed 2, right).

Whole runs in every execution model, with and without message loss, every move checked by the
authority and the monitors and the trace by ``robomotion trace verify`` (the checks:
tests/test_turns_wideN.py :func:`check_turned`).
"""

from __future__ import annotations

import pytest
from test_turns_wideN import IDS, MODELS, TURNS, check_turned, turned_route

from robomotion_actors.runs.scenario import Scenario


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


def test_a_robot_shorter_than_six_slices_or_its_tunnels_side_by_side_is_refused_a_turn():
    """Four side by side six long, six side by side six long, eight side by side eight long:
    taken; four by one to four four long, five side by side four long, eight six long, six
    four long: refused, in one line, whichever way the turn goes."""
    for sides in ([6, 8, 2], [6, 8, 8], [6, 12, 4], [8, 16, 2], [10, 8, 4]):
        for request in ("turn-left", "turn-right"):
            Scenario.from_dict(
                {
                    "world": {"shape": "box", "sides": sides},
                    "control": [{"request": request, "at": 3}],
                }
            )
    for sides, words in (
        ([4, 8, 2], "six"),
        ([4, 8, 8], "six"),
        ([4, 10, 4], "six"),
        ([6, 16, 2], "eight"),
        ([4, 12, 2], "six"),
    ):
        for request in ("turn-left", "turn-right"):
            with pytest.raises(ValueError) as info:
                Scenario.from_dict(
                    {
                        "world": {"shape": "box", "sides": sides},
                        "control": [{"request": request, "at": 3}],
                    }
                )
            message = str(info.value)
            assert f"at least {words} slices long" in message and "\n" not in message
