"""robomotion trace verify trusts nothing: every figure of the end record is recomputed,
every reader refuses the same records, and the binary trace reads back to the same bytes."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.render import load_replay
from robomotion_actors.output.trace import (
    TraceError,
    TraceWriter,
    convert_trace,
    read_trace,
    trace_hash,
)
from robomotion_actors.runs.scenario import Scenario

runner = CliRunner()


def invoke(*args: str) -> Any:
    return runner.invoke(app, list(args))


def run_trace(path: Path, **overrides: Any) -> Path:
    """The trace of a cube of side 4 (serial, seed 1 unless overridden), written to ``path``."""
    s = Scenario.default().override({"world.size": 4, **overrides})
    asyncio.run(s.to_simulation(trace_path=path).run())
    return path


@pytest.fixture(scope="module")
def cube4(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_trace(tmp_path_factory.mktemp("verify") / "cube4.jsonl")


def lines_of(path: Path) -> list[str]:
    return path.read_text().splitlines()


def rewrite(src: Path, dest: Path, edit_end: Any = None, lines: list[str] | None = None) -> Path:
    """``src`` written to ``dest`` with its end record passed through ``edit_end``."""
    text = lines if lines is not None else lines_of(src)
    end = json.loads(text[-1])
    if edit_end is not None:
        edit_end(end)
    dest.write_text("\n".join([*text[:-1], json.dumps(end, separators=(",", ":"))]) + "\n")
    return dest


def mismatched(summary: dict[str, Any]) -> set[str]:
    return {m["metric"] for m in summary["metrics_mismatch"]}


# --- every figure of the end record is recomputed ---------------------------------------------


def test_an_honest_run_verifies_with_every_figure_recomputed(cube4: Path) -> None:
    """The replay finds the run's own figures: the end record and the recomputation agree."""
    summary = verify_trace(cube4)
    assert summary["ok"] and summary["complete"], summary
    end = json.loads(lines_of(cube4)[-1])["metrics"]
    for key, value in summary["recomputed"].items():
        assert end[key] == pytest.approx(value), key
    assert summary["reached_at"] == end["steps"]


@pytest.mark.parametrize(
    ("change", "metric"),
    [
        ({"violations": 5}, "violations"),
        ({"violations_by_kind": {"stability": 1}}, "violations_by_kind"),
        ({"reached": False}, "reached"),
        ({"sam": 0.5}, "sam"),
        ({"moves_granted": 1}, "moves_granted"),
        ({"modules": 65}, "modules"),
        ({"goal": 2}, "goal"),
        ({"actuations": 1}, "actuations"),
        ({"moves_by_kind": {"slide": 1}}, "moves_by_kind"),
        ({"seed": 2}, "seed"),
    ],
)
def test_a_figure_of_the_end_record_that_disagrees_fails(
    cube4: Path, tmp_path: Path, change: dict[str, Any], metric: str
) -> None:
    """A claimed violation count, reached, SAM, moves granted, module count or goal that
    the replay contradicts fails verify (exit 1), naming the figure."""
    path = rewrite(cube4, tmp_path / "t.jsonl", lambda end: end["metrics"].update(change))
    summary = verify_trace(path)
    assert not summary["ok"]
    assert metric in mismatched(summary)
    result = invoke("trace", "verify", str(path))
    assert result.exit_code == 1


def test_a_T_raised_past_the_step_that_reached_the_goal_fails(cube4: Path, tmp_path: Path) -> None:
    """T is the FIRST step at which the goal is reached, not a later one."""

    def later(end: dict[str, Any]) -> None:
        end["t"] += 5
        end["metrics"]["steps"] += 5

    summary = verify_trace(rewrite(cube4, tmp_path / "t.jsonl", later))
    assert not summary["ok"]
    assert "T" in mismatched(summary) and "sam" in mismatched(summary)


def test_moves_recorded_after_the_goal_was_reached_fail(cube4: Path, tmp_path: Path) -> None:
    """A step after the goal step (so the run went on) is a run that did not stop at T."""
    text = lines_of(cube4)
    end = json.loads(text[-1])
    last = json.loads(text[-2])
    last_move = last["moves"][-1]
    back = [last_move[0], last_move[2], last_move[1], last_move[3], *last_move[4:]]
    extra = {"type": "step", "t": end["t"] + 1, "moves": [back]}
    text = [*text[:-1], json.dumps(extra), text[-1]]

    def at_new_end(e: dict[str, Any]) -> None:
        e["t"] = e["metrics"]["steps"] = end["t"] + 1

    summary = verify_trace(rewrite(cube4, tmp_path / "t.jsonl", at_new_end, text))
    assert not summary["ok"]
    assert "T" in mismatched(summary)


def test_an_end_record_without_metrics_fails(cube4: Path, tmp_path: Path) -> None:
    """Empty metrics state nothing: every required figure is reported missing (exit 1)."""
    path = rewrite(cube4, tmp_path / "t.jsonl", lambda end: end.update(metrics={}))
    summary = verify_trace(path)
    assert not summary["ok"]
    assert {"steps", "reached", "violations", "sam", "moves_granted", "modules", "goal"} <= (
        mismatched(summary)
    )
    assert invoke("trace", "verify", str(path)).exit_code == 1


def test_an_end_record_with_no_metrics_object_is_not_a_trace(cube4: Path, tmp_path: Path) -> None:
    """No metrics at all is a malformed end record: one line, exit 1."""
    path = rewrite(cube4, tmp_path / "t.jsonl", lambda end: end.pop("metrics"))
    result = invoke("trace", "verify", str(path))
    assert result.exit_code == 1
    assert result.stderr.count("\n") == 1 and "no metrics object" in result.stderr


def test_a_run_that_neither_reached_nor_deadlocked_must_end_at_max_steps(tmp_path: Path) -> None:
    """A run stopped at max_steps verifies; one claiming to stop earlier without cause does not."""
    path = run_trace(tmp_path / "short.jsonl", **{"run.max_steps": 10})
    assert verify_trace(path)["ok"]
    text = lines_of(path)
    while json.loads(text[-2])["t"] > 6:  # drop the steps after 6 and end there
        text.pop(-2)

    def at_six(end: dict[str, Any]) -> None:
        end["t"] = 6

    summary = verify_trace(rewrite(path, tmp_path / "cut.jsonl", at_six, text))
    assert not summary["ok"]
    assert "steps" in mismatched(summary)


def test_a_deadlock_claim_needs_watchdog_steps_without_a_move(cube4: Path, tmp_path: Path) -> None:
    """deadlock = true with a move only a few steps before the end is not a deadlock."""

    def deadlocked(end: dict[str, Any]) -> None:
        end["metrics"].update(deadlock=True, reached=False)

    summary = verify_trace(rewrite(cube4, tmp_path / "t.jsonl", deadlocked))
    assert "deadlock" in mismatched(summary) or "reached" in mismatched(summary)
    assert not summary["ok"]


# --- violations: counted as the monitors sampled them ----------------------------------------


def disconnecting_trace(path: Path, algorithm: str, every: int, claimed: int) -> Path:
    """Three modules in a row; at step 2 the last slides away and stays cut off to step 5."""
    scenario = {"algorithm": algorithm, "run": {"goal": 100, "monitor_every": every}}
    with TraceWriter(path, seed=1, scenario=scenario) as w:
        w.init([(0, 0, 0, 0, "waterflow"), (1, 1, 0, 0, "waterflow"), (2, 2, 0, 0, "waterflow")])
        w.step(2, [[2, [2, 0, 0], [2, 1, 0], "slide"]])
        by_kind = {"connectivity": claimed} if claimed else {}
        w.end(5, {"steps": 5, "reached": False, "distance": 0.0, "actuations": 1,
                  "sam": 1 / 15, "moves_granted": 1, "modules": 3, "goal": 100,
                  "violations": claimed, "violations_by_kind": by_kind})  # fmt: skip
    return path


def test_a_baselines_violations_verify_when_counted_as_its_monitors_sampled(
    tmp_path: Path,
) -> None:
    """Waterflow's violations are counted as its monitors sampled them (every 2 steps:
    steps 2 and 4); its figures agree. A baseline's stability violations are a result,
    but a robot that comes apart is not: this one is not ok, as its run was not."""
    summary = verify_trace(disconnecting_trace(tmp_path / "w.jsonl", "waterflow", 2, 2))
    assert summary["metrics_mismatch"] == [], summary
    assert summary["illegal_count"] == 0
    assert summary["violations"]["connectivity"] == 4  # steps 2..5, replayed every step
    assert summary["recomputed"]["violations"] == 2
    assert not summary["ok"]


def test_a_baselines_violation_count_that_disagrees_fails(tmp_path: Path) -> None:
    """A baseline must count its violations right: claiming 4 when monitors saw 2 fails."""
    summary = verify_trace(disconnecting_trace(tmp_path / "w.jsonl", "waterflow", 2, 4))
    assert not summary["ok"]
    assert "violations" in mismatched(summary)


def test_a_robomotion_trace_with_violations_fails_even_if_counted(tmp_path: Path) -> None:
    """Robomotion must have none (SPEC 3): right counts do not make it ok."""
    path = tmp_path / "r.jsonl"
    disconnecting_trace(path, "robomotion", 1, 4)
    path.write_text(path.read_text().replace('"waterflow"', '"free"'))
    summary = verify_trace(path)
    assert summary["metrics_mismatch"] == []
    assert not summary["ok"]


# --- a run stopped early -----------------------------------------------------------------------


def test_an_incomplete_trace_verifies_what_it_has(cube4: Path, tmp_path: Path) -> None:
    """An end record marked incomplete: checked in full, "complete": false, exit 0."""
    source = run_trace(tmp_path / "ten.jsonl", **{"run.max_steps": 10})
    path = rewrite(source, tmp_path / "stopped.jsonl", lambda end: end.update(incomplete=True))
    result = invoke("trace", "verify", str(path))
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["ok"] is True and summary["complete"] is False
    tampered = rewrite(path, tmp_path / "bad.jsonl", lambda end: end["metrics"].update(sam=0.9))
    assert invoke("trace", "verify", str(tampered)).exit_code == 1


def test_the_writer_marks_an_incomplete_end(tmp_path: Path) -> None:
    """TraceWriter.end(..., incomplete=True) writes "incomplete": true before the metrics."""
    with TraceWriter(tmp_path / "t.jsonl", seed=1, scenario={}) as w:
        w.init([(0, 0, 0, 0, "free")])
        w.end(3, {"steps": 3}, incomplete=True)
    assert lines_of(tmp_path / "t.jsonl")[-1] == (
        '{"type":"end","t":3,"incomplete":true,"metrics":{"steps":3}}'
    )


# --- one reader: the same records refused by every command -------------------------------------


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda text: text[:-1], "no end record"),
        (lambda text: [*text[:-1], '{"type":"checkpoint","t":1}', text[-1]], "unknown record type"),
        (lambda text: [text[0], text[1].replace('"lmain"', '"wizard"'), *text[2:]], "unknown role"),
        (lambda text: [text[0], '{"type":"init","modules":[]}', *text[2:]], "non-empty list"),
        (lambda text: [*text[:2], '{"type":"step","t":1,"moves":[[0,[0,0,0]]]}', *text[2:]],
         "a move must be"),
        (lambda text: [text[0].replace('"seed":1', '"seed":true'), *text[1:]], "integer seed"),
        (lambda text: [*text, text[-1]], "after the end record"),
        (lambda text: [text[0], text[1].replace("[0,0,0,0,", "[0,9999999,0,0,"), *text[2:]],
         "outside the lattice"),
        (lambda text: [*text[:-1], '{"type":"roles","t":1,"changes":[[0,"ghost"]]}', text[-1]],
         "roles record for step 1 after step"),
    ],
)  # fmt: skip
def test_verify_and_render_refuse_the_same_records_with_the_same_message(
    cube4: Path, tmp_path: Path, edit: Any, message: str
) -> None:
    """The one reader: verify (exit 1) and render (exit 2) say the same one line."""
    path = tmp_path / "bad.jsonl"
    path.write_text("\n".join(edit(lines_of(cube4))) + "\n")
    with pytest.raises(TraceError, match=message):
        verify_trace(path)
    with pytest.raises(TraceError, match=message):
        load_replay(path)
    verified = invoke("trace", "verify", str(path))
    rendered = invoke("trace", "render", str(path), "--out", str(tmp_path / "bad.png"))
    assert (verified.exit_code, rendered.exit_code) == (1, 2)
    assert verified.stderr == rendered.stderr
    assert verified.stderr.count("\n") == 1 and message in verified.stderr
    assert not (tmp_path / "bad.png").exists()


@pytest.mark.parametrize(
    "content",
    [
        b"[" * 100_000 + b"\n",
        b'{"type":"header","format":"robomotion-trace","version":1,"seed":' + b"9" * 5000 + b"}\n",
        b'{"type":"header","x":NaN}\n',
        b"\xff\xfe not text\n",
        b"\x89RMTRACE\r\n\x1a\n\x01\x02\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff",
        b"\x89RMTRACE\r\n\x1a\n\x01\x01\x05{}",
    ],
    ids=["deep", "huge number", "NaN", "not UTF-8", "corrupt binary", "truncated binary"],
)
def test_hostile_files_give_one_line_and_exit_1_or_2(tmp_path: Path, content: bytes) -> None:
    """However deep or strange the input: one line, exit 1 (verify) or 2 (render)."""
    path = tmp_path / "hostile.jsonl"
    path.write_bytes(content)
    verified = invoke("trace", "verify", str(path))
    rendered = invoke("trace", "render", str(path), "--out", str(tmp_path / "h.png"))
    converted = invoke("trace", "convert", str(path), str(tmp_path / "h.rmt"))
    for result, code in ((verified, 1), (rendered, 2), (converted, 1)):
        assert result.exit_code == code, result.output
        assert result.stderr.startswith("robomotion: not a valid trace: ")
        assert result.stderr.count("\n") == 1


def test_a_record_longer_than_the_limit_is_refused(tmp_path: Path, monkeypatch) -> None:
    """A line past MAX_LINE is refused without reading it whole."""
    from robomotion_actors.output import trace

    monkeypatch.setattr(trace, "MAX_LINE", 1000)
    path = tmp_path / "long.jsonl"
    path.write_text('{"type":"header","pad":"' + "x" * 5000 + '"}\n')
    with pytest.raises(TraceError, match="longer than 1000 bytes"):
        list(read_trace(path))


# --- the compact binary trace ------------------------------------------------------------------


@pytest.mark.parametrize("scenario", ["clean", "faults"])
def test_a_binary_trace_verifies_and_converts_back_byte_for_byte(
    tmp_path: Path, scenario: str
) -> None:
    """The same run written as .rmt and as .jsonl: the binary one verifies with the same
    summary, converts back to exactly the JSON Lines bytes, and is much smaller."""
    extra = {"faults.drop": 0.3, "faults.move_delay_max": 3} if scenario == "faults" else {}
    text = run_trace(tmp_path / "run.jsonl", **extra)
    binary = run_trace(tmp_path / "run.rmt", **extra)
    assert verify_trace(binary) == {**verify_trace(text)}
    assert verify_trace(binary)["ok"]
    back = tmp_path / "back.jsonl"
    result = invoke("trace", "convert", str(binary), str(back))
    assert result.exit_code == 0, result.output
    assert back.read_bytes() == text.read_bytes()
    assert trace_hash(back) == trace_hash(text)
    assert binary.stat().st_size * 3 < text.stat().st_size
    again = tmp_path / "again.rmt"
    convert_trace(text, again)
    assert again.read_bytes() == binary.read_bytes()


def test_render_reads_the_binary_trace_as_the_text_one(tmp_path: Path) -> None:
    """render draws the same configuration from either form."""
    text = run_trace(tmp_path / "run.jsonl")
    binary = run_trace(tmp_path / "run.rmt")
    a, b = load_replay(text), load_replay(binary)
    assert a.at(a.last) == b.at(b.last) and a.last == b.last
    result = invoke("trace", "render", str(binary))
    assert result.exit_code == 0, result.output
    assert (tmp_path / "run.png").stat().st_size > 0


def test_any_valid_json_lines_trace_round_trips_through_binary(tmp_path: Path) -> None:
    """Lines the compact form cannot rebuild (spaces, extra fields, odd moves) are kept
    verbatim, so JSON Lines -> binary -> JSON Lines is the identity on every trace."""
    lines = [
        '{"type": "header", "format": "robomotion-trace", "version": 1, "seed": 3, '
        '"scenario": {"run": {"goal": 9}}}',
        '{"type":"init","modules":[[0,0,0,0,"free"],[1,1,0,0,"lmain"],[2,2,0,0,"free"]]}',
        '{"type":"step","t":2,"moves":[[1,[1,0,0],[1,1,0],"slide"]]}',
        '{"type":"step","t":3,"moves":[[2,[5,5,5],[7,5,5],"slide"]],"note":"illegal"}',
        '{"type":"step","t":4,"moves":[[0,[0,0,0],[1,0,1],"convex"],[2,[2,0,0],[3,0,0],"push",1]]}',
        '{"type":"roles","t":4,"changes":[[1,"waterflow"]]}',
        '{"type":"end","t":9,"metrics":{"steps":9,"x":[1,2.5,null]}}',
    ]
    src = tmp_path / "odd.jsonl"
    src.write_text("\n".join(lines) + "\n")
    binary, back = tmp_path / "odd.rmt", tmp_path / "back.jsonl"
    convert_trace(src, binary)
    convert_trace(binary, back)
    assert back.read_bytes() == src.read_bytes()
    assert list(read_trace(binary)) == list(read_trace(src))


def test_a_truncated_binary_trace_is_refused(tmp_path: Path) -> None:
    """Cut anywhere, a binary trace is an error naming the record (or the missing end)."""
    binary = run_trace(tmp_path / "run.rmt")
    data = binary.read_bytes()
    cut = tmp_path / "cut.rmt"
    for size in (12, len(data) // 3, len(data) // 2, len(data) - 1):
        cut.write_bytes(data[:size])
        with pytest.raises(TraceError, match="binary trace|no end record|init record"):
            verify_trace(cut)


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null"])
def test_a_device_is_not_a_trace_file(device: str) -> None:
    """verify and render refuse a device at once (exit 2) instead of reading it for ever."""
    for args in (["verify", device], ["render", device, "--out", "/tmp/never.png"]):
        result = invoke("trace", *args)
        assert result.exit_code == 2
        assert result.stderr == f"robomotion: {device}: is a device, not a trace file\n"


def test_a_run_that_moved_after_its_last_sample_is_checked_once_more_at_its_end(
    tmp_path: Path,
) -> None:
    """monitor_every 2, a cut at step 5 and the end at 5: the monitors' final check counts it."""
    path = tmp_path / "late.jsonl"
    scenario = {"algorithm": "waterflow", "run": {"goal": 100, "monitor_every": 2}}
    with TraceWriter(path, seed=1, scenario=scenario) as w:
        w.init([(0, 0, 0, 0, "waterflow"), (1, 1, 0, 0, "waterflow"), (2, 2, 0, 0, "waterflow")])
        w.step(5, [[2, [2, 0, 0], [2, 1, 0], "slide"]])
        w.end(5, {"steps": 5, "reached": False, "distance": 0.0, "actuations": 1,
                  "sam": 1 / 15, "moves_granted": 1, "modules": 3, "goal": 100,
                  "violations": 1, "violations_by_kind": {"connectivity": 1}})  # fmt: skip
    summary = verify_trace(path)
    assert summary["metrics_mismatch"] == [], summary
    assert summary["recomputed"]["violations_by_kind"] == {"connectivity": 1}
    assert not summary["ok"]  # counted right, but a baseline that comes apart fails
