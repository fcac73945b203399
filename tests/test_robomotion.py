"""The acceptance test of the issue (SPEC 7): a Robomotion cube of side s travels D = s - 1 in +x
with zero violations of SPEC 3 (monitors on every step), in each execution model, with and without
faults, and its trace replays as legal (SPEC 8).
"""

from __future__ import annotations

import pytest

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.trace import read_trace
from robomotion_actors.runs.builders import box, cube
from robomotion_actors.transport import Faults

EVERY_FAULT = Faults(drop=0.3, duplicate=0.1, delay_max=3, skip_turn=0.2, move_delay_max=3)


def check_locomotion(outcome, trace, goal: int, n: int) -> None:
    """The robot got there, nothing was violated or stuck, and the trace agrees."""
    m = outcome.metrics
    assert outcome.violations == []
    assert outcome.deadlock is None and not m["deadlock"]
    assert m["reached"] and m["distance"] >= goal
    assert m["modules"] == n and m["goal"] == goal
    assert m["actuations"] >= n * goal  # the robot's mass moved D
    assert m["steps_per_unit"] * m["sam"] >= 1  # the sanity bound of SPEC 7
    assert m["sam"] == pytest.approx(m["actuations"] / (m["steps"] * n))
    assert m["steps_per_unit"] == pytest.approx(m["steps"] / goal)
    summary = verify_trace(trace)
    assert summary["ok"], summary
    assert summary["steps"] == m["steps"] and summary["actuations"] == m["actuations"]
    assert summary["distance"] == pytest.approx(m["distance"])
    assert first_step_at(trace, goal) == m["steps"]


def first_step_at(trace, goal: int) -> int | None:
    """The first step at which the mean x, replayed from the trace, is ``goal`` past the start."""
    where: dict[int, int] = {}
    n = start = 0
    for record in read_trace(trace):
        if record["type"] == "init":
            where = {mid: x for mid, x, _, _, _ in record["modules"]}
            n, start = len(where), sum(where.values())
        elif record["type"] == "step":
            for move in record["moves"]:
                mid, src, dst, kind = move[:4]
                where[mid] = dst[0]
                if kind in ("push", "pull"):
                    where[move[4]] += dst[0] - src[0]
            if sum(where.values()) - start >= goal * n:
                return record["t"]
    return None


@pytest.mark.parametrize("side", [4, 6, 8, 10])
def test_a_cube_travels_its_side_less_one_without_violations(side, model, simulate, tmp_path):
    """A cube of side s covers D = s - 1 with no violation, and verify_trace says ok."""
    trace = tmp_path / "run.jsonl"
    _, outcome = simulate(
        cube(side), model=model, seed=1, goal=side - 1, monitor_every=1, trace_path=str(trace)
    )
    check_locomotion(outcome, trace, side - 1, side**3)


def test_a_box_travels_its_length_less_one_without_violations(model, simulate, tmp_path):
    """A box 4 x 6 x 8 works the same way and covers D = 3."""
    trace = tmp_path / "box.jsonl"
    _, outcome = simulate(
        box(4, 6, 8), model=model, seed=1, goal=3, monitor_every=1, trace_path=str(trace)
    )
    check_locomotion(outcome, trace, 3, 4 * 6 * 8)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("side", [4, 6])
def test_a_cube_keeps_going_under_every_fault(side, seed, model, simulate, tmp_path):
    """Drop 0.3, duplicate 0.1, delay up to 3, skip 0.2, move delay up to 3: no violation, no
    deadlock, and the cube still covers D = s - 1."""
    trace = tmp_path / "faulty.jsonl"
    _, outcome = simulate(
        cube(side),
        model=model,
        seed=seed,
        goal=side - 1,
        faults=EVERY_FAULT,
        monitor_every=1,
        max_steps=20_000,
        trace_path=str(trace),
    )
    check_locomotion(outcome, trace, side - 1, side**3)
    assert outcome.metrics["messages_dropped"] > outcome.metrics["messages_unroutable"]


def test_the_start_is_a_solid_cube_with_the_roles_of_figure_3c():
    """In every slice, for even y and z: the L-main at (x, y, z), its children at (x, y + 1, z)
    and (x, y, z + 1), and a free module in the path space (x, y + 1, z + 1)."""
    s = 4
    layout = cube(s)
    assert sorted(layout.cells) == [(x, y, z) for x in range(s) for y in range(s) for z in range(s)]
    role_at = {cell: role.name for cell, role in zip(layout.cells, layout.roles, strict=True)}
    for x in range(s):
        for y in range(0, s, 2):
            for z in range(0, s, 2):
                assert role_at[(x, y, z)] == "lmain"
                assert {role_at[(x, y + 1, z)], role_at[(x, y, z + 1)]} == {"lchild1", "lchild2"}
                assert role_at[(x, y + 1, z + 1)] == "free"


@pytest.mark.parametrize("bad", [2, 3, 5])
def test_a_cube_needs_an_even_side_of_at_least_four(bad):
    """Odd or too small sides have no layout of tunnels."""
    with pytest.raises(ValueError):
        cube(bad)


def test_a_run_reports_the_figures_of_spec_7(simulate):
    """Wall time, peak memory, message and move counts (denials by reason), and violations."""
    _, outcome = simulate(cube(4), seed=2, goal=3)
    m = outcome.metrics
    for key in (
        "steps", "distance", "steps_per_unit", "sam", "actuations", "wall_seconds",
        "peak_rss_bytes", "messages_sent", "messages_delivered", "messages_dropped",
        "messages_per_second", "moves_granted", "moves_denied", "moves_denied_by_reason",
        "violations",
    ):  # fmt: skip
        assert key in m, key
    assert m["violations"] == 0 and m["wall_seconds"] > 0 and m["peak_rss_bytes"] > 0
    assert sum(m["moves_denied_by_reason"].values()) == m["moves_denied"]


def test_the_trace_starts_from_the_layout_with_its_role_names(simulate, tmp_path):
    """The init record lists every module in its start cell with its SPEC 8 role name."""
    trace = tmp_path / "init.jsonl"
    layout = cube(4)
    simulate(layout, seed=2, goal=3, trace_path=str(trace))
    init = next(r for r in read_trace(trace) if r["type"] == "init")
    assert [tuple(m[1:4]) for m in init["modules"]] == layout.cells
    assert [m[0] for m in init["modules"]] == list(range(layout.n))
    assert {m[4] for m in init["modules"]} == {"free", "lmain", "lchild1", "lchild2"}


def test_a_robomotion_run_moves_by_slides_pushes_and_pulls_only(model, simulate):
    """Robomotion never turns a corner: the moves of a run are slides, pushes and pulls."""
    _, outcome = simulate(cube(4), model=model, seed=3, goal=3)
    kinds = outcome.metrics["moves_by_kind"]
    assert set(kinds) <= {"slide", "push", "pull"} and kinds.get("slide")
    assert "convex" not in kinds


def test_a_module_pushed_while_its_own_move_was_denied_does_not_stall_the_front(
    simulate, tmp_path
):
    """Seed 27, a cube of side 10, the synchronous model, every fault: a path module was
    pushed out of a true-frontend in the round its own move was denied.  It used to hear
    only the denial, keep its old order, slide out ahead of the front and stall it (a
    deadlock after 677 steps); it now hears that it was pushed, and the cube arrives."""
    trace = tmp_path / "seed27.jsonl"
    _, outcome = simulate(
        cube(10),
        model="synchronous",
        seed=27,
        goal=9,
        faults=EVERY_FAULT,
        monitor_every=1,
        watchdog=400,
        max_steps=5_000,
        trace_path=str(trace),
    )
    check_locomotion(outcome, trace, 9, 1000)
