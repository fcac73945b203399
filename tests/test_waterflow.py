"""The Waterflow baseline (paper sections 2 and 4.1): a surface flow in the same engine."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.trace import read_trace
from robomotion_actors.physics.lattice import NX, NZ, PX, PZ
from robomotion_actors.roles import waterflow as wf
from robomotion_actors.runs.builders import cube, waterflow_cube
from robomotion_actors.runs.scenario import Scenario, ScenarioError
from robomotion_actors.runs.sim import succeeded

runner = CliRunner()


def waterflow(size: int, **changes: Any) -> Scenario:
    return Scenario.default().override({"algorithm": "waterflow", "world.size": size, **changes})


def run(s: Scenario, trace: Path | None = None) -> Any:
    return asyncio.run(s.to_simulation(trace_path=trace).run())


def test_a_waterflow_cube_of_side_4_reaches_its_goal_with_legal_moves(tmp_path: Path) -> None:
    """Serial model: the goal in 37 steps, slides and convex moves only, a trace that verifies."""
    path = tmp_path / "w4.jsonl"
    outcome = run(waterflow(4), path)
    m = outcome.metrics
    assert (m["algorithm"], m["reached"], m["deadlock"], m["violations"]) == (
        "waterflow",
        True,
        False,
        0,
    )
    assert set(m["moves_by_kind"]) == {"slide", "convex"}  # no push, no pull: a surface flow
    assert m["steps_per_unit"] * m["sam"] >= 1  # SPEC 7's sanity bound
    assert succeeded(m)
    summary = verify_trace(path)
    assert summary["ok"] and summary["illegal_count"] == 0, summary
    records = list(read_trace(path))
    assert records[0]["scenario"]["algorithm"] == "waterflow"
    assert records[0]["scenario"]["convex_transitions"] is True
    assert {mod[4] for mod in records[1]["modules"]} == {"waterflow"}


@pytest.mark.parametrize("model", ["synchronous", "asynchronous"])
def test_waterflow_runs_in_the_other_models_too(model: str) -> None:
    """The same role code in bulk rounds and in virtual time: the goal, no violation."""
    m = run(waterflow(6, **{"run.model": model})).metrics
    assert (m["reached"], m["deadlock"], m["violations"]) == (True, False, 0)


def test_waterflow_steps_per_unit_grow_with_the_side() -> None:
    """Serial, sides 4, 6, 8: each larger cube needs more steps per unit (the paper's
    finding: about linear in n^(1/3)); the runs are deterministic."""
    spu = [run(waterflow(s)).metrics["steps_per_unit"] for s in (4, 6, 8)]
    assert spu[0] < spu[1] < spu[2]
    assert run(waterflow(6)).metrics["steps_per_unit"] == spu[1]


def test_the_waterflow_start_is_the_robomotion_cube_with_one_role() -> None:
    """Same cells in the same order; every module a body module of role "waterflow"."""
    robo, flow = cube(6), waterflow_cube(6)
    assert flow.cells == robo.cells
    assert {r.name for r in flow.roles} == {"waterflow"}
    assert all(r.state == wf.BODY for r in flow.roles)


def test_waterflow_turns_convex_transitions_on_and_refuses_them_off() -> None:
    """The scenario key: on by default for Waterflow; an explicit false is a clear error."""
    assert Scenario.from_dict({"algorithm": "waterflow"}).convex_transitions is True
    assert Scenario.from_dict({}).convex_transitions is False
    with pytest.raises(ScenarioError, match="needs convex_transitions = true"):
        Scenario.from_dict({"algorithm": "waterflow", "convex_transitions": False})
    with pytest.raises(ScenarioError, match="algorithm: must be one of"):
        Scenario.from_dict({"algorithm": "mmm"})
    back = waterflow(4).override({"algorithm": "robomotion"})
    assert back.convex_transitions is False  # each algorithm's own default


def test_a_waterflow_trace_with_violations_is_legal_and_verify_reports_them(
    tmp_path: Path,
) -> None:
    """Skipped turns leave a module hanging: counted by the run, reported by verify (exit 1),
    every move legal; the run itself fails only on its connectivity violations."""
    path = tmp_path / "w.jsonl"
    m = run(waterflow(4, **{"run.seed": 3, "faults.skip_turn": 0.2}), path).metrics
    assert m["reached"] and m["violations"] > 0
    result = runner.invoke(app, ["trace", "verify", str(path)])
    assert result.exit_code == 1
    summary = json.loads(result.stdout)
    assert summary["illegal_count"] == 0
    assert summary["violations"]["stability"] == m["violations_by_kind"]["stability"]
    assert not succeeded(m)  # connectivity is not a result a baseline may have
    only_stability = dict(m, violations_by_kind={"stability": 3}, violations=3)
    assert succeeded(only_stability)
    assert not succeeded(dict(only_stability, algorithm="robomotion"))


def test_robomotion_run_takes_algorithm_waterflow(tmp_path: Path) -> None:
    """robomotion run --algorithm waterflow --size 4 --json: one object, exit 0."""
    result = runner.invoke(app, ["run", "--algorithm", "waterflow", "--size", "4", "--json"])
    assert result.exit_code == 0, result.output
    m = json.loads(result.stdout)
    assert (m["algorithm"], m["reached"], m["violations"]) == ("waterflow", True, 0)
    bad = runner.invoke(app, ["run", "--algorithm", "mmm"])
    assert bad.exit_code == 2


# -- the role alone, through a stand-in context (no runtime, no world) ---------------------------


class Ctx:
    """What a role may see: which faces touch, the changes since its last turn, questions."""

    def __init__(self, touching: set[int], changes: int = 0) -> None:
        self.faces = touching
        self.changes = changes
        self.asked: list[tuple[int, int]] = []
        self.told: list[tuple[int, int, tuple]] = []
        self.requested = False

    def touching(self, face: int) -> bool:
        return face in self.faces

    def asking(self, face: int, kind: int) -> bool:
        return (face, kind) in self.asked

    def ask(self, face: int, kind: int, body: tuple = ()) -> None:
        self.asked.append((face, kind))

    def tell(self, face: int, kind: int, body: tuple = ()) -> None:
        self.told.append((face, kind, body))

    def watch(self, faces: int, gone: int | None = None) -> None:
        pass

    def stay_awake(self) -> None:
        pass


def test_a_wall_with_nothing_on_top_says_hop_over_me() -> None:
    """A body module asked from behind, nothing on top: HOP (convex over its top edge)."""
    role = wf.Waterflow()
    assert role.on_question(Ctx({NX, PX, NZ}), NX, wf.STATUS, ()) == (wf.CLIMB_HOP,)


def test_a_wall_asks_what_is_on_top_before_it_answers() -> None:
    """Unknown module on top: no answer yet, a question upwards; WALL on top: SLIDE."""
    role = wf.Waterflow()
    ctx = Ctx({NX, PX, NZ, PZ})
    assert role.on_question(ctx, NX, wf.STATUS, ()) is None
    assert ctx.asked == [(PZ, wf.STATUS)]
    role.on_reply(ctx, PZ, wf.STATUS, (wf.WALL,))
    assert role.on_question(ctx, NX, wf.STATUS, ()) == (wf.CLIMB_SLIDE,)
    role.on_tick(ctx)  # (the end of that turn)
    role.on_tick(Ctx({NX, PX, NZ, PZ}, changes=1 << PZ))  # next turn: another module on top
    assert role.above == 0


def test_a_module_with_nothing_behind_is_no_wall_and_starts_to_flow() -> None:
    """Its back face free, a body module answers nothing from below (it is leaving) and
    flows at its turn: a module ahead, so it asks that one how to get past."""
    role = wf.Waterflow()
    assert role.on_question(Ctx({PX, NZ}), NZ, wf.STATUS, ()) == (wf.FLOWING,)
    ctx = Ctx({PX, NZ})
    ctx.why_not = lambda face, kind="slide", b=None: "occupied"  # type: ignore[attr-defined]
    role.on_tick(ctx)
    assert role.state == wf.FLOW and ctx.asked == [(PX, wf.STATUS)]


def test_a_flowing_module_with_someone_behind_lets_it_climb_first() -> None:
    """At a wall but leaning on by a module behind: it stays (a wall) and says so."""
    role = wf.Waterflow()
    role.state, role.advice = wf.FLOW, wf.CLIMB_HOP
    ctx = Ctx({NX, PX, NZ})
    ctx.why_not = lambda face, kind="slide", b=None: "occupied"  # type: ignore[attr-defined]
    role.on_tick(ctx)
    assert ctx.told == [(NX, wf.STATUS, (wf.REASK,))]
    assert role.on_question(Ctx({NX, PX, NZ}), NX, wf.STATUS, ()) == (wf.CLIMB_HOP,)
