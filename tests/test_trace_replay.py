"""The trace (SPEC 8) and its independent replay against SPEC 2 and SPEC 3."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.trace import TraceError, TraceWriter, read_trace, trace_hash

Cell = tuple[int, int, int]


def write(
    path: Path,
    cells: list[Cell],
    steps: list[tuple[int, list[Any]]],
    *,
    scenario: dict[str, Any] | None = None,
    end: int | None = None,
    metrics: dict[str, Any] | None = None,
    incomplete: bool = False,
) -> Path:
    """A trace of ``cells`` and ``steps``; its end metrics are ``metrics`` if given,
    else the figures the replay recomputes (so that a test of the moves is one of
    the moves alone)."""
    scenario = {"name": "tiny", "run": {"goal": 100, "monitor_every": 1}, **(scenario or {})}
    t_end = end if end is not None else (steps[-1][0] if steps else 0)

    def put(figures: dict[str, Any]) -> None:
        with TraceWriter(path, seed=7, scenario=scenario) as w:
            w.init([(i, *c, "free") for i, c in enumerate(cells)])
            for t, moves in steps:
                w.step(t, moves)
            w.end(t_end, figures, incomplete=incomplete)

    put(metrics or {})
    if metrics is None:
        try:
            put(verify_trace(path)["recomputed"])
        except TraceError:
            pass  # a test of a broken file: no figures to state
    return path


def replay(tmp_path: Path, cells: list[Cell], steps: list[tuple[int, list[Any]]], **kw: Any):
    return verify_trace(write(tmp_path / "run.jsonl", cells, steps, **kw))


def tamper(path: Path, *, t: int | None = None, **changes: Any) -> Path:
    """The trace at ``path`` with its end record's metrics (and ``t``) changed."""
    lines = path.read_text().splitlines()
    end = json.loads(lines[-1])
    end["metrics"].update(changes)
    if t is not None:
        end["t"] = t
    lines[-1] = json.dumps(end)
    path.write_text("\n".join(lines) + "\n")
    return path


def reasons(summary: dict[str, Any]) -> list[str]:
    return [m["reason"] for m in summary["illegal_moves"]]


# --- the trace file -----------------------------------------------------------------------------


def test_the_writer_produces_the_records_of_spec_8_in_compact_json(tmp_path: Path) -> None:
    """Header, init, steps with moves, roles and end, one compact object per line."""
    path = tmp_path / "t.jsonl"
    with TraceWriter(path, seed=7, scenario={"size": 4}) as w:
        w.init([(0, 0, 0, 0, "lmain"), (1, 1, 0, 0, "free")])
        w.step(1, [])
        w.step(2, [(1, (1, 0, 0), (1, 1, 0), "slide")])
        w.roles(2, [(1, "lchild1")])
        w.end(3, {"steps": 3})
    lines = path.read_text().splitlines()
    assert lines[0] == (
        '{"type":"header","format":"robomotion-trace","version":1,"seed":7,"scenario":{"size":4}}'
    )
    assert lines[1] == '{"type":"init","modules":[[0,0,0,0,"lmain"],[1,1,0,0,"free"]]}'
    assert lines[2] == '{"type":"step","t":2,"moves":[[1,[1,0,0],[1,1,0],"slide"]]}'
    assert lines[3] == '{"type":"roles","t":2,"changes":[[1,"lchild1"]]}'
    assert lines[4] == '{"type":"end","t":3,"metrics":{"steps":3}}'
    assert [r["type"] for r in read_trace(path)] == ["header", "init", "step", "roles", "end"]
    assert not (tmp_path / "t.jsonl.part").exists()


def test_a_trace_appears_under_its_name_only_when_complete(tmp_path: Path) -> None:
    """While writing, and after a crash, there is no file under the final name."""
    path = tmp_path / "t.jsonl"
    with pytest.raises(RuntimeError):
        with TraceWriter(path, seed=1, scenario={}) as w:
            w.init([(0, 0, 0, 0, "free")])
            assert not path.exists()
            raise RuntimeError("crash")
    assert not path.exists()
    assert not (tmp_path / "t.jsonl.part").exists()


def test_the_same_records_give_the_same_hash(tmp_path: Path) -> None:
    """The trace hash depends on the bytes only, so identical runs compare equal."""
    cells = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    steps = [(1, [[1, [1, 0, 0], [1, 1, 0], "slide"]])]
    a = write(tmp_path / "a.jsonl", cells, steps)
    b = write(tmp_path / "b.jsonl", cells, steps)
    assert trace_hash(a) == trace_hash(b)
    assert trace_hash(a) != trace_hash(write(tmp_path / "c.jsonl", cells, []))


def test_steps_out_of_order_are_refused_by_the_writer(tmp_path: Path) -> None:
    """The writer will not write a step at or before the previous one."""
    with TraceWriter(tmp_path / "t.jsonl", seed=1, scenario={}) as w:
        w.init([(0, 0, 0, 0, "free"), (1, 1, 0, 0, "free")])
        w.step(2, [(1, (1, 0, 0), (1, 1, 0), "slide")])
        with pytest.raises(ValueError):
            w.step(2, [(1, (1, 1, 0), (1, 0, 0), "slide")])
        w.end(2, {})


def test_a_malformed_line_is_reported_with_its_line_number(tmp_path: Path) -> None:
    """Reading stops at a line that is not a JSON object, naming the line."""
    path = write(tmp_path / "t.jsonl", [(0, 0, 0)], [])
    text = path.read_text().splitlines()
    path.write_text("\n".join([text[0], text[1], '{"type": "step", "t": 1,', text[2]]) + "\n")
    with pytest.raises(TraceError, match=r":3: malformed JSON"):
        verify_trace(path)


def test_a_truncated_trace_without_an_end_record_is_an_error(tmp_path: Path) -> None:
    """A trace must end with its end record."""
    path = write(tmp_path / "t.jsonl", [(0, 0, 0)], [])
    path.write_text("\n".join(path.read_text().splitlines()[:2]) + "\n")
    with pytest.raises(TraceError, match="no end record"):
        verify_trace(path)


def test_records_out_of_order_are_an_error(tmp_path: Path) -> None:
    """The header comes first, init second, and steps strictly increase."""
    path = write(tmp_path / "t.jsonl", [(0, 0, 0), (1, 0, 0)], [])
    header, init, end = path.read_text().splitlines()
    path.write_text("\n".join([init, header, end]) + "\n")
    with pytest.raises(TraceError, match="first record must be a robomotion-trace header"):
        verify_trace(path)
    step = json.dumps({"type": "step", "t": 1, "moves": []})
    path.write_text("\n".join([header, init, step, step, end]) + "\n")
    with pytest.raises(TraceError, match="does not follow step 1"):
        verify_trace(path)


def test_an_init_with_two_modules_in_one_cell_is_an_error(tmp_path: Path) -> None:
    """The init record must place each id 0..n-1 once, in distinct cells above ground."""
    with pytest.raises(TraceError, match="share"):
        verify_trace(write(tmp_path / "t.jsonl", [(0, 0, 0), (0, 0, 0)], []))
    with pytest.raises(TraceError, match="below the ground"):
        verify_trace(write(tmp_path / "u.jsonl", [(0, 0, -1)], []))


# --- moves (SPEC 2) ------------------------------------------------------------------------------


def test_a_slide_along_the_ground_is_legal(tmp_path: Path) -> None:
    """A module on the ground slides sideways and stays attached."""
    summary = replay(
        tmp_path, [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(1, [[1, [1, 0, 0], [1, 1, 0], "slide"]])]
    )
    assert summary["ok"], summary
    assert (summary["steps"], summary["moves"], summary["actuations"]) == (1, 1, 1)
    assert summary["distance"] == 0.0


def test_a_slide_over_a_surface_of_two_modules_is_legal(tmp_path: Path) -> None:
    """A module on top slides along the two modules beneath its path."""
    summary = replay(
        tmp_path, [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [(1, [[2, [0, 0, 1], [1, 0, 1], "slide"]])]
    )
    assert summary["ok"], summary
    assert summary["distance"] == pytest.approx(1 / 3)


def test_a_slide_with_no_surface_is_illegal(tmp_path: Path) -> None:
    """A module on a single module cannot slide off its edge: that is a convex move."""
    summary = replay(
        tmp_path,
        [(0, 0, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0), (0, 1, 1)],
        [(1, [[2, [0, 0, 1], [-1, 0, 1], "slide"]])],
    )
    assert not summary["ok"]
    assert reasons(summary) == ["no surface to slide on"]
    assert summary["illegal_moves"][0]["step"] == 1


def test_a_push_moves_the_module_ahead_too(tmp_path: Path) -> None:
    """A push carries one module ahead into an empty cell and counts two actuations."""
    summary = replay(
        tmp_path,
        [(0, 0, 0), (1, 0, 0)],
        [(1, [[0, [0, 0, 0], [1, 0, 0], "push", 1]])],
    )
    assert summary["ok"], summary
    assert summary["actuations"] == 2


def test_a_push_into_an_occupied_cell_is_illegal(tmp_path: Path) -> None:
    """The pushed module needs an empty cell ahead: a module cannot carry two."""
    summary = replay(
        tmp_path, [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(1, [[0, [0, 0, 0], [1, 0, 0], "push", 1]])]
    )
    assert reasons(summary) == ["push: [2, 0, 0] holds module 2"]


def test_a_pull_brings_the_module_behind_along(tmp_path: Path) -> None:
    """A pull moves the module behind into the mover's old cell and counts two actuations."""
    summary = replay(
        tmp_path,
        [(0, 0, 0), (1, 0, 0)],
        [(1, [[1, [1, 0, 0], [2, 0, 0], "pull", 0]]), (2, [[1, [2, 0, 0], [3, 0, 0], "pull", 0]])],
    )
    assert summary["ok"], summary
    assert (summary["distance"], summary["actuations"]) == (2.0, 4)


def test_a_pull_of_a_module_that_is_not_behind_is_illegal(tmp_path: Path) -> None:
    """The pulled module must stand in the cell behind the mover."""
    summary = replay(
        tmp_path, [(0, 0, 0), (1, 0, 0), (1, 1, 0)], [(1, [[1, [1, 0, 0], [2, 0, 0], "pull", 2]])]
    )
    assert reasons(summary) == ["pull: module 2 is not in [0, 0, 0]"]


def test_pulling_one_and_pushing_another_in_one_step_is_illegal(tmp_path: Path) -> None:
    """A module carries at most one other per step: a second carrying move is refused."""
    row = [(x, 1, 0) for x in range(-1, 4)]
    summary = replay(
        tmp_path,
        [(0, 0, 0), (2, 0, 0), (-1, 0, 0), *row],
        [(1, [[0, [0, 0, 0], [1, 0, 0], "pull", 2], [0, [1, 0, 0], [2, 0, 0], "push", 1]])],
    )
    assert reasons(summary) == ["module 0 already took part in a move this step"]
    assert summary["violations"]["connectivity"] == 0


def test_moving_twice_in_one_step_is_illegal(tmp_path: Path) -> None:
    """A module takes part in at most one move per step, even two legal slides."""
    summary = replay(
        tmp_path,
        [(0, 0, 0), (1, 0, 0), (2, 0, 0)],
        [(1, [[2, [2, 0, 0], [2, 1, 0], "slide"], [2, [2, 1, 0], [1, 1, 0], "slide"]])],
    )
    assert reasons(summary) == ["module 2 already took part in a move this step"]
    assert summary["illegal_moves"][0]["index"] == 1


def test_a_move_below_the_ground_is_illegal(tmp_path: Path) -> None:
    """No module may go under z = 0."""
    summary = replay(tmp_path, [(0, 0, 0), (1, 0, 0)], [(1, [[1, [1, 0, 0], [1, 0, -1], "slide"]])])
    assert reasons(summary) == ["target [1, 0, -1] is below the ground"]


def test_a_move_from_the_wrong_cell_is_illegal(tmp_path: Path) -> None:
    """The recorded from-cell must be where the module is."""
    summary = replay(tmp_path, [(0, 0, 0), (1, 0, 0)], [(1, [[1, [2, 0, 0], [2, 1, 0], "slide"]])])
    assert reasons(summary) == ["module 1 is at [1, 0, 0], not at [2, 0, 0]"]


def test_a_convex_transition_is_legal_only_with_the_option(tmp_path: Path) -> None:
    """Rolling over the edge of a module is a baseline's move, off by default."""
    cells = [(0, 0, 0), (1, 0, 0)]
    steps = [(1, [[1, [1, 0, 0], [0, 0, 1], "convex"]])]
    allowed = replay(tmp_path, cells, steps, scenario={"convex_transitions": True})
    assert allowed["ok"], allowed
    refused = replay(tmp_path, cells, steps, scenario={"convex_transitions": False})
    assert reasons(refused) == ["convex transitions are not enabled in this scenario"]


def test_a_convex_transition_needs_a_module_to_turn_around(tmp_path: Path) -> None:
    """Without a pivot module, or with the corner cell filled, the transition is illegal."""
    scenario = {"convex_transitions": True}
    nothing = replay(
        tmp_path,
        [(0, 0, 0), (1, 0, 0)],
        [(1, [[1, [1, 0, 0], [2, 0, 1], "convex"]])],
        scenario=scenario,
    )
    assert reasons(nothing) == ["no module to turn around with an empty cell beside it"]


# --- invariants and metrics ----------------------------------------------------------------------


def test_a_trace_that_disconnects_counts_every_step_it_stays_so(tmp_path: Path) -> None:
    """A legal slide that leaves a module alone is a violation at each following step."""
    summary = replay(
        tmp_path,
        [(0, 0, 0), (1, 0, 0), (2, 0, 0)],
        [(2, [[2, [2, 0, 0], [2, 1, 0], "slide"]])],
        end=5,
    )
    assert summary["illegal_moves"] == []
    assert summary["violations"] == {"connectivity": 4, "stability": 0, "conservation": 0}
    [first] = summary["first_violations"]
    assert (first["step"], first["kind"], first["modules"]) == (2, "connectivity", [2])
    assert not summary["ok"]


def test_a_trace_that_becomes_unstable_is_reported(tmp_path: Path) -> None:
    """A fourth module joining an arm of three overloads the face holding the arm."""
    cells = [(0, 0, 0), (0, 0, 1), (0, 0, 2), (1, 0, 1), (2, 0, 1), (3, 0, 1)]
    summary = replay(tmp_path, cells, [(1, [[2, [0, 0, 2], [1, 0, 2], "slide"]])])
    assert summary["illegal_moves"] == []
    assert summary["violations"]["stability"] == 1
    assert summary["first_violations"][0]["modules"] == [2, 3, 4, 5]


def test_tampered_end_metrics_are_reported(tmp_path: Path) -> None:
    """The end record's distance must match the replay's."""
    path = write(
        tmp_path / "run.jsonl", [(0, 0, 0), (1, 0, 0), (0, 1, 0)],
        [(1, [[1, [1, 0, 0], [1, 1, 0], "slide"]])],
    )  # fmt: skip
    summary = verify_trace(tamper(path, distance=0.5))
    assert not summary["ok"]
    assert summary["metrics_mismatch"] == [{"metric": "distance", "recorded": 0.5, "replayed": 0.0}]
