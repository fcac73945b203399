"""The soak: seeded faulty runs, a safety phase then a liveness phase; its table,
replay and shrinking."""

from __future__ import annotations

import asyncio
import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.output.trace import read_trace, trace_hash
from robomotion_actors.runs import soak
from robomotion_actors.runs.builders import cube
from robomotion_actors.runs.scenario import load_scenario
from robomotion_actors.runs.shrink import shrink, write_scenario
from robomotion_actors.runs.sim import Simulation
from robomotion_actors.runs.soak import (
    DEADLOCK,
    DETERMINED,
    OK,
    SLOW,
    Case,
    CaseResult,
    draw_case,
    liveness_bound,
    run_case,
    run_soak,
)
from robomotion_actors.transport import Faults

SUITE_SEED = 7  # the seed of the committed 1,000-run soak (docs/soak/): these are its first runs
runner = CliRunner()


def rows_of(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def robomotion() -> list[str]:
    """The console script as a user runs it (the same entry point)."""
    script = Path(sys.executable).with_name("robomotion")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from cli.entry import main; main()"]


def test_a_case_depends_only_on_the_soak_seed_and_its_index() -> None:
    """Drawn twice, the same; another index or seed, another case."""
    assert draw_case(7, 3) == draw_case(7, 3)
    assert draw_case(7, 3) != draw_case(7, 4)
    assert draw_case(7, 3) != draw_case(8, 3)


def test_drawn_cases_keep_to_the_ranges_of_the_issue() -> None:
    """Sizes 4 to 12 (most small), every model, drop up to 0.5, every kind of fault."""
    cases = [draw_case(1, i) for i in range(400)]
    assert {c.model for c in cases} == {"serial", "synchronous", "asynchronous"}
    for c in cases:
        a, b, h = c.sides
        assert 4 <= a <= 12 and 2 <= b <= 12 and 2 <= h <= 12
        assert a % 2 == b % 2 == h % 2 == 0
        assert 0 <= c.drop <= 0.5 and 0 <= c.duplicate <= 0.3 and 0 <= c.skip_turn <= 0.3
        assert 1 <= c.heal_at <= 30 * (a - 1) and c.bound > 0  # drawn before any turn
    small = sum(c.modules <= 216 for c in cases)  # no more than a cube of side 6
    assert small > len(cases) / 2
    assert any(max(c.sides) == 12 for c in cases)
    for fault in ("drop", "duplicate", "delay_max", "mailbox_capacity", "skip_turn", "pause"):
        assert any(getattr(c, fault) for c in cases), fault
    assert any(c.move_delay_max > 1 for c in cases)
    assert all(max(draw_case(1, i, max_side=6).sides) <= 6 for i in range(50))


def test_drawn_controller_requests_keep_to_their_ranges() -> None:
    """0 to 3 reversals (most runs 0 or 1) at distinct steps of the safety phase; a
    steered run's reach in (0, 1] and controller loss up to 0.5; an odd number gets
    one more at heal_at + 1; the bound counts the reversals and the steps gone -x."""
    cases = [c for c in (draw_case(1, i) for i in range(400)) if not c.turn]
    counts = Counter(len(c.reversals) for c in cases)
    assert set(counts) == {0, 1, 2, 3}
    assert counts[0] + counts[1] > 0.7 * len(cases) and counts[0] > counts[1] > counts[3]
    for c in cases:
        assert list(c.reversals) == sorted(set(c.reversals))
        assert all(1 <= r <= c.heal_at for r in c.reversals)
        assert 0 < c.reach <= 1 and 0 <= c.controller_drop <= 0.5
        if not c.reversals:
            assert (c.reach, c.controller_drop, c.requests) == (1.0, 0.0, ())
        assert len(c.requests) % 2 == 0  # the robot ends going +x
        if len(c.reversals) % 2:
            assert c.requests == (*c.reversals, c.heal_at + 1)
        assert c.bound == liveness_bound(c.goal, len(c.requests), c.reversed_steps)
        assert c.bound >= liveness_bound(c.goal)
    steered = [c for c in cases if c.reversals]
    assert any(c.reach < 1 for c in steered) and any(c.reach == 1 for c in steered)
    assert any(c.controller_drop for c in steered) and any(not c.controller_drop for c in steered)


def test_drawing_controller_requests_shifts_no_other_parameter(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The requests come from a stream of their own: with the hook drawing nothing, every
    other parameter (shape, model, seed, faults, heal_at) is drawn as with it."""
    with_requests = [draw_case(7, i) for i in range(60)]
    monkeypatch.setattr(soak, "draw_controller_requests", lambda rng, case: {})
    without = [draw_case(7, i) for i in range(60)]
    assert all(not c.reversals and c.bound == c.drawn_bound for c in without)
    assert all(c.bound == liveness_bound(c.goal) for c in without if not c.turn)
    assert any(c.reversals for c in with_requests)
    for a, b in zip(with_requests, without, strict=True):
        if a.turn:  # a turning run draws its own controller figures, with or without
            assert a == b
            continue
        assert replace(a, reversals=(), reach=1.0, controller_drop=0.0, bound=b.bound) == b


def test_some_runs_turn_on_an_l_shaped_route() -> None:
    """About TURN_SHARE of the runs turn: a box of each cross-section of TURN_SECTIONS (one
    tunnel up to four by four), of the drawn length, at least eight slices with four or more
    tunnels side by side; left and right; after 1 to length / 2 units along +x, then 2 to length
    along +y or -y; no reversal; the bound adds TURN_COST, k - 1 times it for k > 2 tunnels the
    wider way; the scenario is the route."""
    cases = [draw_case(1, i) for i in range(1000)]
    turning = [c for c in cases if c.turn]
    assert 0.08 * len(cases) < len(turning) < 0.25 * len(cases)
    assert {c.turn for c in turning} == {"left", "right"}
    assert {c.sides[1:] for c in turning} == set(soak.TURN_SECTIONS)
    assert {(2, 2), (4, 4), (6, 2), (2, 8), (8, 8)} <= set(soak.TURN_SECTIONS)
    for c in turning:
        a, b, h = c.sides
        assert c.reversals == () and c.requests == ()
        assert a >= 8 or b < 8
        assert 1 <= c.turn_at <= max(1, a // 2) and 2 <= c.leg2 <= a
        assert c.goal == c.turn_at + c.leg2
        cost = soak.TURN_COST * max(1, max(b, h) // 2 - 1)
        assert c.bound == liveness_bound(c.goal) + cost
        s = c.scenario()
        way = "+y" if c.turn == "left" else "-y"
        assert [(leg.direction, leg.length) for leg in s.route] == [
            ("+x", c.turn_at), (way, c.leg2)
        ]  # fmt: skip
        assert [(r.request, r.at_distance) for r in s.control] == [(f"turn-{c.turn}", c.turn_at)]
    assert replace(turning[0], sides=(4, 8, 2)).sides == (4, 8, 2)  # four long: a turn, too
    with pytest.raises(ValueError, match="a box that turns, with no reversal"):
        replace(turning[0], sides=(8, 258, 2))  # 129 side by side: not built
    with pytest.raises(ValueError, match="with no reversal"):
        replace(turning[0], reversals=(1,))


def test_drawing_turns_shifts_no_other_parameter(monkeypatch: pytest.MonkeyPatch) -> None:
    """Turns come from a stream of their own: without them every run that does not turn is
    drawn the same, and one that does keeps its model, seed, faults and phases."""
    with_turns = [draw_case(7, i) for i in range(80)]
    monkeypatch.setattr(soak, "draw_turn", lambda rng, case, max_side: {})
    without = [draw_case(7, i) for i in range(80)]
    assert any(c.turn for c in with_turns) and not any(c.turn for c in without)
    for a, b in zip(with_turns, without, strict=True):
        if not a.turn:
            assert a == b
        else:
            assert (a.model, a.seed, a.faults() | {"controller_drop": 0}, a.heal_at) == (
                b.model, b.seed, b.faults() | {"controller_drop": 0}, b.heal_at
            )  # fmt: skip


def test_a_turning_soak_case_is_a_scenario_that_robomotion_run_replays(tmp_path: Path) -> None:
    """A turning case under faults (and a partial, lossy first broadcast): the soak's run and
    ``robomotion run`` of its scenario file give the same trace; both legs of the route are
    done, the turn acknowledged, nothing violated."""
    case = next(
        c
        for c in (draw_case(3, i, max_side=6) for i in range(400))
        if c.turn and c.drop and c.reach < 1
    )
    soak_trace, run_trace = tmp_path / "soak.jsonl", tmp_path / "run.jsonl"
    got = run_case(case, trace_path=str(soak_trace))
    assert got.outcome == OK, got.row
    path = write_scenario(case, tmp_path / "turn.toml")
    result = runner.invoke(app, ["run", str(path), "--json", "--trace", str(run_trace)])
    assert result.exit_code == 0, result.output
    assert trace_hash(soak_trace) == trace_hash(run_trace)
    m = json.loads(result.stdout.splitlines()[-1])
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    assert m["control"][0]["request"] == f"turn-{case.turn}" and m["control"][0]["acknowledged"]
    assert m["violations"] == 0 and str(m["steps"]) == str(got.row["steps"])


def test_controller_requests_depend_only_on_the_soak_seed_and_the_index() -> None:
    """The same (seed, index): the same requests; over other seeds and indices, others."""
    for i in range(40):
        a, b = draw_case(7, i), draw_case(7, i)
        assert (a.reversals, a.reach, a.controller_drop) == (
            b.reversals,
            b.reach,
            b.controller_drop,
        )
    drawn = {(draw_case(s, i).reversals, draw_case(s, i).reach) for s in (7, 8) for i in range(40)}
    assert len(drawn) > 20


def test_the_reversed_steps_and_the_requests_of_a_case() -> None:
    """Reversals at 10 and 30 of a safety phase to 50: going -x for 20 steps, no request
    added; one at 10: going -x from 10 to 51, where a reversal is added."""
    two = Case(sides=(6, 4, 4), model="serial", seed=1, heal_at=50, reversals=(10, 30))
    assert two.requests == (10, 30) and two.reversed_steps == 20
    one = replace(two, reversals=(10,))
    assert one.requests == (10, 51) and one.reversed_steps == 41
    assert one.drawn_bound == 40 * (5 + 6) + 200 + 2 * 100
    for bad in ((30, 10), (0,), (51,), (10, 10)):
        with pytest.raises(ValueError, match="reversals"):
            replace(two, reversals=bad)


def test_faults_that_heal_let_a_run_reach_the_goal_that_total_loss_prevents(model: str) -> None:
    """Every message lost: no move, a deadlock.  The same faults healed at step 5:
    from step 6 the robot moves and reaches its goal, in every model."""
    lost = Faults(drop=1.0)
    options = {"model": model, "seed": 3, "goal": 3, "faults": lost, "max_steps": 400}
    stuck = asyncio.run(Simulation(cube(4), watchdog=50, **options).run())
    assert stuck.deadlock is not None and not stuck.metrics["reached"]
    healed = Simulation(cube(4), heal_at=5, **options)
    outcome = asyncio.run(healed.run())
    assert outcome.metrics["reached"] and outcome.metrics["violations"] == 0
    assert healed.runtime.policy is None


def test_a_run_that_misses_its_liveness_bound_is_reported_with_its_lgroups() -> None:
    """Not a crash, not a pass: ``too slow``, with the L-groups at the tunnel ends."""
    case = Case(sides=(4, 4, 4), model="serial", seed=1, heal_at=1, bound=5)
    result = run_case(case)
    assert result.outcome == SLOW
    assert result.row["steps"] == 6 and not result.row["reached"]
    assert result.stuck is not None and result.stuck["lgroups"]
    assert result.stuck["phase"] == "liveness"


def test_a_soak_case_is_a_scenario_that_robomotion_run_replays_to_the_same_trace(
    tmp_path: Path,
) -> None:
    """The soak's run and ``robomotion run`` on the case's scenario file: the same bytes,
    for a steered case too (an odd number of reversals drawn, lossy and partial
    broadcasts): the requests are ``[[control]]`` entries, every one acted on."""
    plain = next(c for c in (draw_case(3, i, max_side=6) for i in range(50)) if c.drop)
    steered = next(
        c
        for c in (draw_case(3, i, max_side=6) for i in range(200))
        if len(c.reversals) % 2 and c.controller_drop and c.reach < 1 and c.drop
    )
    for name, case in (("plain", plain), ("steered", steered)):
        soak_trace, run_trace = tmp_path / f"{name}-soak.jsonl", tmp_path / f"{name}-run.jsonl"
        got = run_case(case, trace_path=str(soak_trace))
        path = write_scenario(case, tmp_path / f"{name}.toml")
        result = runner.invoke(app, ["run", str(path), "--json", "--trace", str(run_trace)])
        assert result.exit_code in (0, 1), result.output
        assert trace_hash(soak_trace) == trace_hash(run_trace)
        header = next(read_trace(run_trace))
        assert header["scenario"]["run"]["heal_at"] == case.heal_at
        metrics = json.loads(result.stdout.splitlines()[-1])
        assert [c["queued"] for c in metrics["control"]] == list(case.requests)
        assert str(metrics["steps"]) == str(got.row["steps"])
    assert metrics["reached"] and all(c["acknowledged"] for c in metrics["control"])
    assert header["scenario"]["controller"]["reach"] == steered.reach
    assert header["scenario"]["faults"]["controller_drop"] == steered.controller_drop


def test_rows_come_in_index_order_and_do_not_depend_on_the_number_of_jobs() -> None:
    """One worker or two: the same rows (but for wall times), in the same order."""
    one = run_soak(5, 5, jobs=1, max_side=4)
    two = run_soak(5, 5, jobs=2, max_side=4)
    assert list(one) == list(two) == list(range(5))
    for a, b in zip(one.values(), two.values(), strict=True):
        assert {k: a.row[k] for k in DETERMINED} == {k: b.row[k] for k in DETERMINED}


def _dies_on_run_2(conn) -> None:  # a soak worker that crashes on run 2 (spawned: module level)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while (task := conn.recv()) is not None:
        soak_seed, index, max_side = task
        if index == 2:
            os._exit(7)
        conn.send((index, soak.soak_run(soak_seed, index, max_side)))


def test_a_worker_that_dies_makes_its_run_an_error_row_and_a_fresh_worker_goes_on() -> None:
    """A worker process killed by a bug of its own: its run is an error row naming the exit
    code, every other run is the run it would have been, and no worker is left behind."""
    import multiprocessing

    before = {p.pid for p in multiprocessing.active_children()}
    crashed = run_soak(5, 4, jobs=1, max_side=4, worker=_dies_on_run_2)
    plain = run_soak(5, 4, jobs=1, max_side=4)
    assert list(crashed) == [0, 1, 2, 3]
    assert crashed[2].outcome == soak.ERROR
    assert crashed[2].details["error"] == "the worker process died (exit code 7)"
    assert crashed[2].row["command"] == soak.replay_command(5, 2, 4)
    for i in (0, 1, 3):
        assert {k: crashed[i].row[k] for k in DETERMINED} == {
            k: plain[i].row[k] for k in DETERMINED
        }
    assert {p.pid for p in multiprocessing.active_children()} <= before


@pytest.mark.slow
def test_the_suite_soak_of_30_runs_has_no_violation_and_no_deadlock(tmp_path: Path) -> None:
    """The first 30 runs of the committed soak, in worker processes, as a user runs
    it (steered ones among them): all reach their goal, and the table lists every run
    with its command."""
    out = tmp_path / "soak"
    done = subprocess.run(
        [*robomotion(), "soak", "--runs", "30", "--seed", str(SUITE_SEED), "--out", str(out),
         "--jobs", "2", "--json"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr + done.stdout
    summary = json.loads(done.stdout.splitlines()[-1])
    assert summary["finished"] == 30 and summary["complete"]
    assert summary["outcomes"][OK] == 30 and summary["violations"] == 0
    assert summary["deadlocks"] == 0
    rows = rows_of(out / "results.csv")
    assert [int(r["index"]) for r in rows] == list(range(30))
    assert all(r["command"] == f"robomotion soak --seed 7 --replay {i}" for i, r in enumerate(rows))
    assert {r["model"] for r in rows} == {"serial", "synchronous", "asynchronous"}
    steered = [r for r in rows if r["requests"]]  # controller requests among them, all reached
    assert len(steered) >= 8 and all(len(r["requests"].split()) % 2 == 0 for r in steered)
    turns = [r["turn"] for r in rows if r["turn"]]
    assert turns[:2] == ["right at 2, then 3", "right at 2, then 8"]
    assert any(float(r["reach"]) < 1 for r in steered)
    assert any(float(r["controller_drop"]) > 0 for r in steered)
    page = (out / "soak.md").read_text()
    assert "robomotion soak --runs 30 --seed 7" in page and "None." in page
    # The same runs as the first 30 rows of the committed 1,000-run table.
    committed = rows_of(Path(__file__).resolve().parent.parent / "docs/soak/results.csv")[:30]
    assert [{k: r[k] for k in DETERMINED} for r in rows] == [
        {k: r[k] for k in DETERMINED} for r in committed
    ]
    # A row's command replays it: the same determined figures.
    replayed = runner.invoke(app, ["soak", "--seed", "7", "--replay", "4", "--json"])
    assert replayed.exit_code == 0, replayed.output
    again = json.loads(replayed.stdout.splitlines()[-1])
    for key in ("steps", "moves_granted", "messages_dropped", "heal_at", "outcome"):
        assert str(again[key]) == rows[4][key], key


def test_soak_seed_7_run_111_reaches_its_goal() -> None:
    """Run 111 of seed 7 (a serial cube of 6) deadlocked 48 steps after the faults
    healed, before front assembly became bottom-up (Algorithm 5) and the fault draws
    were keyed per module; kept as a check of the case the soak draws there now."""
    assert run_case(draw_case(7, 111)).outcome == OK


@pytest.mark.parametrize("index", [957, 969])
def test_soak_seed_7_runs_957_and_969_with_two_reversals_reach_their_goal(index: int) -> None:
    """The two deadlocks of the committed soak, as shrunk (``robomotion soak --seed 7
    --shrink I --out docs/soak``): each reaches its goal.  Both stalled because a free
    module took an L-child's place (INIT-LCHILD, from an L-main of the first reversal's
    direction) while its own slow move was under way: the move then carried it, freed
    with no order, behind an empty path space where nobody directs it."""
    path = Path(__file__).resolve().parent.parent / f"docs/soak/shrunk-seed7-run{index}.toml"
    outcome = asyncio.run(load_scenario(path).to_simulation().run())
    assert outcome.metrics["reached"] and not outcome.metrics["deadlock"]


def test_soak_seed_11_run_52_with_two_reversals_reaches_its_goal() -> None:
    """Run 52 of seed 11 (two tunnels side by side, serial, duplicates and delays), as
    shrunk: it stalled in the liveness phase, because a late copy of an INIT-LCHILD of
    the first reversal's direction, read from the mailbox after its L-main had reversed,
    gone free and moved away, made a free module the L-child-2 of nobody, behind the
    backend of tunnel y = 2, which waited for it for ever.  It reaches its goal now."""
    path = Path(__file__).resolve().parent.parent / "docs/soak/shrunk-seed11-run52.toml"
    outcome = asyncio.run(load_scenario(path).to_simulation().run())
    assert outcome.metrics["reached"] and not outcome.metrics["deadlock"]
    assert outcome.metrics["violations"] == 0 and outcome.violations == []


def test_shrinking_keeps_the_smallest_case_that_fails_the_same_way() -> None:
    """A failure that needs at least 32 modules and a drop above 0.1: the shrinker
    ends at a 4x4x2 box with every other fault off, and the drop halved to 0.2."""
    big = Case(
        sides=(8, 6, 6), model="serial", seed=1, drop=0.4, duplicate=0.2, delay_max=3,
        mailbox_capacity=2, skip_turn=0.1, pause=0.02, pause_max=4, move_delay_max=3,
        heal_at=80,
    )  # fmt: skip

    def fake(c: Case) -> CaseResult:
        fails = c.modules >= 32 and c.drop > 0.1
        return CaseResult({}, DEADLOCK if fails else OK)

    smallest, result, tries = shrink(big, fake(big), run=fake, attempts=200)
    assert result.outcome == DEADLOCK
    assert smallest.modules == 32 and smallest.sides[0] == 4
    assert smallest.drop == 0.2
    others = (smallest.duplicate, smallest.delay_max, smallest.skip_turn, smallest.pause)
    assert others == (0, 0, 0, 0)
    assert smallest.move_delay_max == 1 and smallest.heal_at == 1
    assert tries < 200


def test_shrinking_a_steered_failure_keeps_one_reversal_and_a_drawn_bound() -> None:
    """A failure that needs a reversal: the shrinker ends with the first one only, the
    controller's loss off and full reach, and the bound drawn for what is left."""
    big = Case(sides=(6, 4, 4), model="serial", seed=1, drop=0.2, heal_at=60,
               reversals=(5, 20, 40), reach=0.3, controller_drop=0.4)  # fmt: skip
    big = replace(big, bound=big.drawn_bound)

    def fake(c: Case) -> CaseResult:
        return CaseResult({}, DEADLOCK if c.reversals else OK)

    smallest, result, _ = shrink(big, fake(big), run=fake, attempts=200)
    assert result.outcome == DEADLOCK
    assert smallest.reversals == (5,) and smallest.requests == (5, smallest.heal_at + 1)
    assert (smallest.reach, smallest.controller_drop, smallest.drop) == (1.0, 0.0, 0.0)
    assert smallest.heal_at < big.heal_at and smallest.bound == smallest.drawn_bound


def test_shrinking_a_real_failure_prints_a_command_that_fails_again(tmp_path: Path) -> None:
    """A real run that misses a tight bound: shrunk with real runs to a smaller robot
    with no faults, written as a scenario that ``robomotion run`` fails on too."""
    case = Case(sides=(6, 4, 4), model="synchronous", seed=2, drop=0.3, skip_turn=0.2,
                heal_at=20, bound=10)  # fmt: skip
    smallest, result, tries = shrink(case, run_case(case), attempts=25)
    assert result.outcome == SLOW
    assert smallest.modules < case.modules and smallest.drop == 0 and smallest.skip_turn == 0
    path = write_scenario(smallest, tmp_path / "shrunk.toml")
    again = runner.invoke(app, ["run", str(path), "--json"])
    assert again.exit_code == 1
    assert not json.loads(again.stdout.splitlines()[-1])["reached"]


def test_a_soak_that_is_interrupted_keeps_its_finished_rows_and_stops_its_workers(
    tmp_path: Path,
) -> None:
    """Ctrl-C (a real SIGINT to the command): the finished rows are written, marked
    interrupted; exit 130; no worker process is left behind."""
    out = tmp_path / "soak"
    proc = subprocess.Popen(
        [*robomotion(), "soak", "--runs", "200", "--seed", "3", "--out", str(out),
         "--jobs", "2", "--max-side", "6"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (out / "results.csv").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert (out / "results.csv").exists()
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "robomotion: interrupted (SIGINT)" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert 0 < summary["finished"] < 200 and not summary["complete"]
    rows = rows_of(out / "results.csv")
    assert len(rows) == summary["finished"]
    assert "interrupted:" in (out / "soak.md").read_text()
    # The workers were stopped and reaped by the command; multiprocessing's resource
    # tracker ends by itself when the command's end closes its pipe: allow it a moment.
    deadline = time.monotonic() + 10
    while running_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert running_in_group(proc.pid) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_replay_stops_at_the_next_step_boundary_on_a_signal(
    tmp_path: Path, sig: signal.Signals
) -> None:
    """A real Ctrl-C (or SIGTERM) to ``robomotion soak --replay`` of a long run (a
    synchronous cube of 12): it stops at a step boundary long before the end, one
    line, exit 128 + the signal; its trace is whole and marked incomplete at that step."""
    index = 12
    case = draw_case(SUITE_SEED, index)
    assert case.modules == 1728 and case.model == "synchronous"
    trace = tmp_path / "t.jsonl"
    proc = subprocess.Popen(
        [*robomotion(), "soak", "--seed", str(SUITE_SEED), "--replay", str(index),
         "--trace", str(trace)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not Path(f"{trace}.part").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert Path(f"{trace}.part").exists(), "the run never began"
        time.sleep(0.3)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr and stdout == ""
    records = list(read_trace(trace))
    end = records[-1]
    assert end["type"] == "end" and end["incomplete"] is True
    assert not end["metrics"]["reached"] and end["t"] < case.max_steps
    assert stderr.strip().splitlines() == [
        f"robomotion: interrupted ({sig.name}) at step {end['t']}; "
        f"written so far, marked incomplete: {trace}"
    ]
    assert not Path(f"{trace}.part").exists()


@pytest.mark.parametrize("after", [0.0, 0.05, 0.15, 0.4, 0.8])
def test_a_replay_interrupted_at_any_moment_from_start_up_on_gives_one_line(
    tmp_path: Path, after: float
) -> None:
    """A Ctrl-C while the command still starts up (from its first line, once the
    console script holds the signals), or once the run goes: never a traceback, exit
    130, one ``robomotion: interrupted (SIGINT) ...`` line."""
    trace = tmp_path / "t.jsonl"
    proc = subprocess.Popen(
        [*robomotion(), "soak", "--seed", str(SUITE_SEED), "--replay", "12",
         "--trace", str(trace)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while not holds_signals(proc.pid) and proc.poll() is None:
            assert time.monotonic() < deadline, "the command never started"
            time.sleep(0.001)
        time.sleep(after)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    (line,) = stderr.strip().splitlines()
    assert line.startswith("robomotion: interrupted (SIGINT)")
    assert not Path(f"{trace}.part").exists()


def holds_signals(pid: int) -> bool:
    """Has the console script's first line run (a handler for SIGTERM installed)?
    Before it Python itself still starts, and no code of ours runs."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) >> (signal.SIGTERM - 1) & 1)


def running_in_group(pgid: int) -> list[int]:
    """Processes of the group still running (a zombie has ended: it only waits to be
    reaped by init, the command's own children all were)."""
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(stat.parent.name))
    return alive


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--runs", "-1"], "--runs: must be an integer >= 0"),
        (["--max-side", "5"], "--max-side: must be an even number from 4 to 12"),
        (["--jobs", "0"], "--jobs: must be an integer >= 1"),
        (["--trace", "x.jsonl"], "--trace: only with --replay"),
        (["--replay", "1", "--shrink", "1"], "give one of them"),
    ],
)
def test_bad_soak_options_are_one_line_usage_errors(args: list[str], message: str) -> None:
    """Exit 2 and one ``robomotion: ...`` line."""
    result = runner.invoke(app, ["soak", *args])
    assert result.exit_code == 2
    assert result.stderr.startswith("robomotion: ") and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_shrinking_a_run_that_passes_says_there_is_nothing_to_shrink(tmp_path: Path) -> None:
    """No failure, no file: exit 0 and a sentence."""
    result = runner.invoke(app, ["soak", "--seed", "7", "--shrink", "0", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "nothing to shrink" in result.stdout
    assert not list(tmp_path.iterdir())


def test_a_replayed_case_is_the_same_as_a_changed_one_is_not() -> None:
    """Replay determinism at the case level: the same row twice; a case with another
    seed gives another run."""
    case = draw_case(11, 2, max_side=4)
    first, second = run_case(case).row, run_case(case).row
    assert {k: first[k] for k in DETERMINED} == {k: second[k] for k in DETERMINED}
    other = run_case(replace(case, seed=case.seed + 1)).row
    assert (other["moves_granted"], other["steps"]) != (first["moves_granted"], first["steps"])
