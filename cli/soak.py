"""``robomotion soak``: many seeded faulty runs, safety then liveness; a table of
every run with the command that replays it; ``--replay`` and ``--shrink`` one run."""

from __future__ import annotations

import csv
import io
import json
import os
import shlex
import time
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from robomotion_actors.output.files import atomic_path
from robomotion_actors.runs.shrink import shrink, write_scenario
from robomotion_actors.runs.soak import (
    MAX_SIDE,
    OK,
    ROW_COLUMNS,
    CaseResult,
    draw_case,
    failures,
    markdown,
    replay_command,
    run_case,
    run_soak,
    summarise,
)

from .common import FAILED, err, fail, one_line_json, out
from .interrupt import StopOnSignal

SAVE_EVERY = 5.0  # seconds between rewrites of the table while the soak goes
OUTPUTS = ("results.csv", "summary.json", "soak.md")


def soak(
    runs: Annotated[int, typer.Option(help="Number of runs.")] = 100,
    seed: Annotated[int, typer.Option(help="The soak's seed: every run is drawn from it.")] = 1,
    out_dir: Annotated[
        Path, typer.Option("--out", help="Directory for results.csv, summary.json, soak.md.")
    ] = Path("out/soak"),
    jobs: Annotated[
        int | None, typer.Option(help="Worker processes (default: the number of cores).")
    ] = None,
    max_side: Annotated[int, typer.Option(help="Largest side drawn (even, 4 to 12).")] = MAX_SIDE,
    replay: Annotated[
        int | None, typer.Option(help="Replay this run of the soak only, in this process.")
    ] = None,
    shrink_row: Annotated[
        int | None,
        typer.Option("--shrink", help="Shrink this failing run; print the smaller case's command."),
    ] = None,
    trace: Annotated[
        Path | None, typer.Option(help="With --replay: write the run's trace here.")
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print the summary as one JSON object, nothing else.")
    ] = False,
) -> None:
    """Soak: N seeded faulty runs (sizes up to 12, every model); exit 0 if none failed.

    Ctrl-C or SIGTERM: a soak keeps its finished rows; a replay stops at the next step
    boundary, its trace marked incomplete (a second Ctrl-C stops at once)."""
    params = dict(locals())
    with StopOnSignal() as stop:  # from the start: a stop asked while setting up is kept
        _command(stop, **params)


def _command(
    stop: StopOnSignal,
    runs: int,
    seed: int,
    out_dir: Path,
    jobs: int | None,
    max_side: int,
    replay: int | None,
    shrink_row: int | None,
    trace: Path | None,
    json_out: bool,
) -> None:
    if runs < 0:
        fail(f"--runs: must be an integer >= 0, got {runs}")
    if seed < 0:
        fail(f"--seed: must be an integer >= 0, got {seed}")
    if jobs is not None and jobs < 1:
        fail(f"--jobs: must be an integer >= 1, got {jobs}")
    if max_side < 4 or max_side > MAX_SIDE or max_side % 2:
        fail(f"--max-side: must be an even number from 4 to {MAX_SIDE}, got {max_side}")
    if replay is not None and shrink_row is not None:
        fail("--replay and --shrink: give one of them")
    for option, value in (("--replay", replay), ("--shrink", shrink_row)):
        if value is not None and value < 0:
            fail(f"{option}: a run index is an integer >= 0, got {value}")
    if trace is not None and replay is None:
        fail("--trace: only with --replay")
    if replay is not None:
        _replay(stop, seed, replay, max_side, trace, json_out)
    elif shrink_row is not None:
        _shrink(stop, seed, shrink_row, max_side, out_dir, json_out)
    else:
        _soak(stop, runs, seed, out_dir, jobs, max_side, json_out)


# -- the soak -------------------------------------------------------------------------------


def _soak(
    stop: StopOnSignal,
    runs: int,
    seed: int,
    out_dir: Path,
    jobs: int | None,
    max_side: int,
    json_out: bool,
) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        fail(f"--out {out_dir}: is not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        fail(f"--out {out_dir}: cannot create it: {e.strerror or e}")
    for name in OUTPUTS:
        if (out_dir / name).exists() and not (out_dir / name).is_file():
            fail(f"--out {out_dir}: {name} is there and is not a regular file")
    command = f"robomotion soak --runs {runs} --seed {seed}" + (
        f" --max-side {max_side}" if max_side != MAX_SIDE else ""
    )
    started = time.perf_counter()
    last_save = [started]

    def save(results: dict[int, CaseResult]) -> dict[str, Any]:
        summary = summarise(dict(sorted(results.items())), runs, time.perf_counter() - started)
        summary.update(seed=seed, max_side=max_side, command=command)
        _write_all(out_dir, dict(sorted(results.items())), summary, command)
        last_save[0] = time.perf_counter()
        return summary

    bar = None
    if not json_out and err.is_terminal:
        bar = Progress(
            TextColumn("[bold]soak"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failed]} failed"),
            TimeElapsedColumn(),
            console=err,
        )
        task = bar.add_task("soak", total=runs, failed=0)
        bar.start()

    def on_result(results: dict[int, CaseResult]) -> None:
        if bar is not None:
            bad = sum(r.outcome != OK for r in results.values())
            bar.update(task, completed=len(results), failed=bad)
        if time.perf_counter() - last_save[0] >= SAVE_EVERY:
            save(results)

    results: dict[int, CaseResult] = {}
    try:
        results = run_soak(
            seed,
            runs,
            jobs=jobs,
            max_side=max_side,
            on_result=lambda r: (results.update(r), on_result(r)),
            should_stop=stop.requested,
        )
    except KeyboardInterrupt:  # a second Ctrl-C: stop at once, keep the finished rows
        pass
    finally:
        if bar is not None:
            bar.stop()
    summary = save(results)
    if json_out:
        typer.echo(one_line_json(summary))
    else:
        _print_summary(summary, results, out_dir)
    if stop.signum:
        fail(
            f"interrupted ({stop.name}): {summary['finished']} of {runs} runs in {out_dir}",
            stop.exit_code,
        )
    if any(r.outcome != OK for r in results.values()):
        raise typer.Exit(FAILED)


def _write_all(
    out_dir: Path, results: dict[int, CaseResult], summary: dict[str, Any], command: str
) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(ROW_COLUMNS), lineterminator="\n")
    writer.writeheader()
    writer.writerows(r.row for r in results.values())
    report = {
        **summary,
        "failures": [
            {
                "row": r.row,
                "first_violation": r.first_violation,
                "stuck": r.stuck,
                **r.details,
            }
            for r in failures(results)
        ],
    }
    for name, text in (
        ("results.csv", buf.getvalue()),
        ("summary.json", json.dumps(report, indent=2) + "\n"),
        ("soak.md", markdown(results, summary, command)),
    ):
        with atomic_path(out_dir / name) as tmp:
            tmp.write_text(text, encoding="utf-8")


def _print_summary(summary: dict[str, Any], results: dict[int, CaseResult], out_dir: Path) -> None:
    o = summary["outcomes"]
    table = Table(title=f"robomotion soak: seed {summary['seed']}", show_header=False)
    table.add_column("what")
    table.add_column("value", justify="right")
    for name, value in (
        ("runs finished", f"{summary['finished']} of {summary['runs']}"),
        ("ok", o["ok"]),
        ("violations", summary["violations"]),
        ("deadlocks", o["deadlock"]),
        ("goal missed within the bound", o["too slow"]),
        ("errors", o["error"]),
        ("reached in the safety phase", summary["reached_in_safety"]),
        ("reached in the liveness phase", summary["reached_in_liveness"]),
        ("liveness steps / bound, max", summary["liveness_share_of_bound_max"]),
        ("wall time", f"{summary['wall_seconds']} s"),
        ("table", str(out_dir / "soak.md")),
    ):
        table.add_row(name, str(value))
    out.print(table)
    for r in failures(results):
        out.print(f"run {r.row['index']}: {r.outcome}; replay: {r.row['command']}", markup=False)


# -- one run: replay, shrink ---------------------------------------------------------------------


def _replay(
    stop: StopOnSignal, seed: int, index: int, max_side: int, trace: Path | None, json_out: bool
) -> None:
    case = draw_case(seed, index, max_side)
    trace_path = os.fspath(trace) if trace is not None else None
    if trace is not None and trace.is_dir():
        fail(f"--trace {trace}: is a directory")
    try:
        result = run_case(
            case,
            index=index,
            command=replay_command(seed, index, max_side),
            trace_path=trace_path,
            should_stop=stop.requested,
        )
    except KeyboardInterrupt:  # a second Ctrl-C: stop at once
        fail("interrupted twice; stopped at once, no results written", 130)
    if result.interrupted:
        written = f"; written so far, marked incomplete: {trace}" if trace is not None else ""
        fail(f"interrupted ({stop.name}) at step {result.row['steps']}{written}", stop.exit_code)
    report = {
        "case": case.describe(),
        **result.row,
        "first_violation": result.first_violation,
        "stuck": result.stuck,
    }
    if json_out:
        typer.echo(one_line_json(report))
    else:
        table = Table(title=f"soak seed {seed}, run {index}", show_header=False)
        table.add_column("what")
        table.add_column("value")
        table.add_row("case", case.describe())
        for key in ROW_COLUMNS:
            table.add_row(key, str(result.row[key]))
        if trace is not None:
            table.add_row("trace", str(trace))
        out.print(table)
        if result.first_violation:
            out.print(f"first violation: {result.first_violation}", markup=False)
        if result.stuck:
            out.print(
                f"stuck L-groups ({result.stuck['phase']} phase, step "
                f"{result.stuck['step']}): {result.stuck['lgroups']}",
                markup=False,
            )
    if result.outcome != OK:
        raise typer.Exit(FAILED)


def _shrink(
    stop: StopOnSignal, seed: int, index: int, max_side: int, out_dir: Path, json_out: bool
) -> None:
    case = draw_case(seed, index, max_side)
    first = run_case(case, index=index, should_stop=stop.requested)
    if first.interrupted:
        fail(f"interrupted ({stop.name}) before shrinking began; nothing written", stop.exit_code)
    if first.outcome == OK:
        if json_out:
            typer.echo(one_line_json({"shrunk": False, "outcome": OK}))
        else:
            out.print(f"run {index} of soak seed {seed} does not fail: nothing to shrink")
        return
    if out_dir.exists() and not out_dir.is_dir():
        fail(f"--out {out_dir}: is not a directory")
    out_dir.mkdir(parents=True, exist_ok=True)

    def on_try(cand: Any, got: CaseResult) -> None:
        if not json_out:
            err.print(f"  tried {cand.describe()}: {got.outcome}", markup=False)

    if not json_out:
        err.print(f"run {index} ({case.describe()}): {first.outcome}; shrinking", markup=False)
    smallest, result, tries = shrink(case, first, on_try=on_try, should_stop=stop.requested)
    smallest = replace(smallest, name=f"shrunk soak seed {seed} run {index}")
    path = write_scenario(smallest, out_dir / f"shrunk-seed{seed}-run{index}.toml")
    command = f"robomotion run {shlex.quote(os.fspath(path))}"
    if json_out:
        typer.echo(
            one_line_json(
                {
                    "shrunk": True,
                    "outcome": result.outcome,
                    "tries": tries,
                    "case": smallest.describe(),
                    "scenario": os.fspath(path),
                    "command": command,
                }
            )
        )
    else:
        out.print(
            f"{result.outcome} in {smallest.describe()} "
            f"(safety to step {smallest.heal_at}, stop at step {smallest.max_steps}; "
            f"{tries} runs tried)",
            markup=False,
        )
        out.print(command, markup=False)
    if stop.signum:
        raise typer.Exit(stop.exit_code)
    raise typer.Exit(FAILED)
