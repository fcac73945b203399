"""``robomotion run``: one scenario, with a progress bar and a summary table."""

from __future__ import annotations

import asyncio
import os
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from robomotion_actors.checks.monitors.process import MonitorError
from robomotion_actors.runs.checkpoint import (
    CheckpointError,
    Checkpoints,
    read_checkpoint,
    resume,
)
from robomotion_actors.runs.scenario import Scenario, ScenarioError

from .common import (
    FAILED,
    STDOUT,
    distinct_paths,
    err,
    fail,
    one_line_json,
    out,
    output_path,
    scenario_or_default,
    write_json_atomically,
)
from .interrupt import StopOnSignal

LISTED = 10  # violations listed in the summary


class Algorithm(StrEnum):
    robomotion = "robomotion"
    waterflow = "waterflow"


class Model(StrEnum):
    serial = "serial"
    synchronous = "synchronous"
    asynchronous = "asynchronous"
    wallclock = "wallclock"


class Transport(StrEnum):
    inprocess = "inprocess"
    zenoh = "zenoh"


def run(
    scenario: Annotated[
        Path | None,
        typer.Argument(help="Scenario file (TOML, see configs/); default: a cube of side 6."),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Random seed (run.seed).")] = None,
    algorithm: Annotated[
        Algorithm | None, typer.Option(help="robomotion, or the waterflow baseline (algorithm).")
    ] = None,
    model: Annotated[Model | None, typer.Option(help="Execution model (run.model).")] = None,
    size: Annotated[
        int | None, typer.Option(help="Run a cube of this side instead (goal: size - 1).")
    ] = None,
    drop_rate: Annotated[
        float | None, typer.Option(help="Module-to-module message drop probability.")
    ] = None,
    trace: Annotated[
        Path | None,
        typer.Option(
            help="Write the trace here (output.trace): JSON Lines; binary if it ends in .rmt;"
            " - for standard output."
        ),
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print the metrics as one JSON object, nothing else.")
    ] = False,
    monitor_every: Annotated[
        int | None, typer.Option(help="Check the invariants every K steps; 0: off.")
    ] = None,
    max_steps: Annotated[int | None, typer.Option(help="Stop after this many steps.")] = None,
    goal: Annotated[
        int | None,
        typer.Option(help="Distance to travel along x (run.goal); default: the length - 1."),
    ] = None,
    transport: Annotated[
        Transport, typer.Option(help="inprocess, or zenoh: the authority and --hosts hosts.")
    ] = Transport.inprocess,
    hosts: Annotated[
        int, typer.Option(min=1, help="Actor host processes (--transport zenoh).")
    ] = 1,
    checkpoint_every: Annotated[
        int | None,
        typer.Option(help="Write a checkpoint every K steps (and where interrupted)."),
    ] = None,
    checkpoint: Annotated[
        Path | None,
        typer.Option(help="The checkpoint file (default: the trace's path + .checkpoint)."),
    ] = None,
    resume_from: Annotated[
        Path | None,
        typer.Option("--resume", help="Continue the run saved in this checkpoint."),
    ] = None,
) -> None:
    """Run a scenario; exit 0 if it reached its goal with no violation and no deadlock.

    Ctrl-C or SIGTERM stops it at the next step boundary: the trace and the metrics
    so far are written, marked incomplete (a second Ctrl-C stops at once)."""
    params = dict(locals())
    with StopOnSignal() as stop:  # from the start: a stop asked while setting up is kept
        _run(stop, **params)


def _run(
    stop: StopOnSignal,
    scenario: Path | None,
    seed: int | None,
    algorithm: Algorithm | None,
    model: Model | None,
    size: int | None,
    drop_rate: float | None,
    trace: Path | None,
    json_out: bool,
    monitor_every: int | None,
    max_steps: int | None,
    goal: int | None,
    transport: Transport,
    hosts: int,
    checkpoint_every: int | None,
    checkpoint: Path | None,
    resume_from: Path | None,
) -> None:
    ck = None
    if resume_from is not None:
        try:
            ck = read_checkpoint(resume_from)
            s = scenario_or_default(scenario) if scenario is not None else ck.scenario()
        except CheckpointError as e:
            fail(str(e))
    else:
        s = scenario_or_default(scenario)
    changes: dict[str, Any] = {
        key: value
        for key, value in (
            ("run.seed", seed),
            ("algorithm", algorithm.value if algorithm is not None else None),
            ("run.model", model.value if model is not None else None),
            ("world.size", size),
            ("faults.drop", drop_rate),
            ("output.trace", os.fspath(trace) if trace is not None else None),
            ("run.monitor_every", monitor_every),
            ("run.max_steps", max_steps),
            ("run.goal", goal),  # after world.size, which resets the goal to its default
        )
        if value is not None
    }
    try:
        s = s.override(changes)
    except ScenarioError as e:
        fail(_with_options(str(e)))
    unsteered = s.unsteered_leg()
    if unsteered is not None:
        fail(f"{scenario if scenario is not None else 'scenario'}: {unsteered}")

    # Every output checked before the run: a regular file or a new one, writable, no
    # two on one path, never the scenario itself; "-" is standard output.
    trace_path = output_path(s.output.trace, "trace", stdout=True) if s.output.trace else None
    json_path = (
        output_path(s.output.json_path, "metrics file", stdout=True) if s.output.json_path else None
    )
    if json_path is not None and json_path == Path(STDOUT):
        json_out, json_path = True, None  # the metrics printed, as with --json
    printed = Path(STDOUT) if json_out else None
    distinct_paths(
        {
            "scenario file": scenario,
            "trace": trace_path,
            "metrics file": json_path,
            "printed metrics": printed,
        }
    )
    # With the trace on standard output, the summary goes to standard error.
    console = err if trace_path == Path(STDOUT) else out
    show_progress = not json_out and err.is_terminal and transport is Transport.inprocess
    if transport is Transport.zenoh and (checkpoint_every is not None or ck is not None):
        fail("--checkpoint-every and --resume: in-process runs only, not --transport zenoh")
    checkpoints = _checkpoints(s, checkpoint_every, checkpoint, trace_path)
    try:
        if transport is Transport.zenoh:
            outcome = _over_zenoh(s, hosts, trace_path, stop)
        elif show_progress:
            with ProgressBar(s) as update:
                sim = _simulation(s, ck, trace_path, update)
                sim.checkpoints = checkpoints
                outcome = asyncio.run(sim.run(should_stop=stop.requested))
        else:
            sim = _simulation(s, ck, trace_path, None)
            sim.checkpoints = checkpoints
            outcome = asyncio.run(sim.run(should_stop=stop.requested))
    except KeyboardInterrupt:
        fail("interrupted twice; stopped at once, no results written", 130)
    except CheckpointError as e:
        fail(str(e))
    except MonitorError as e:  # the invariant checks' process died
        fail(str(e))
    except OSError as e:  # the trace could not be written (disk full, permissions)
        fail(f"{e.filename or 'output'}: {e.strerror or e}")

    result = _result(s, outcome)
    if getattr(outcome, "fabric", None) is not None:  # --transport zenoh
        result["zenoh"] = outcome.fabric
    if json_path is not None:
        try:
            write_json_atomically(json_path, result)
        except OSError as e:
            fail(f"metrics file {json_path}: cannot write: {e.strerror or e}")
    if json_out:
        typer.echo(one_line_json(result))
    else:
        _summary(s, outcome, result, trace_path, json_path, console)
    if getattr(outcome, "interrupted", False):
        written = ", ".join(str(p) for p in (trace_path, json_path) if p is not None)
        fail(
            f"interrupted ({stop.name}) at step {result['steps']}"
            + (f"; written so far, marked incomplete: {written}" if written else ""),
            stop.exit_code,
        )
    if not _succeeded(result):
        raise typer.Exit(FAILED)


def _over_zenoh(s: Scenario, hosts: int, trace_path: Path | None, stop: StopOnSignal) -> Any:
    """The run over Zenoh, the authority and the hosts as local processes; a Ctrl-C
    or SIGTERM stops every one of them (no results are written)."""
    from robomotion_actors.services.launcher import zenoh_outcome
    from robomotion_actors.transport.zenoh import FabricError

    try:
        return zenoh_outcome(
            s,
            hosts,
            trace_path=os.fspath(trace_path) if trace_path else None,
            should_stop=stop.requested,
        )
    except KeyboardInterrupt:
        fail("interrupted; no results written", stop.exit_code if stop.signum else 130)
    except FabricError as e:  # a process died, did not join, ...: one line, non-zero exit
        fail(str(e), FAILED)


def _checkpoints(
    s: Scenario, every: int | None, path: Path | None, trace_path: Path | None
) -> Checkpoints | None:
    """Where and how often the run writes its checkpoint (``None``: it does not)."""
    if every is None:
        if path is not None:
            fail("--checkpoint: give --checkpoint-every K too")
        return None
    if every < 1:
        fail(f"--checkpoint-every: must be an integer >= 1, got {every}")
    if s.run.model == "wallclock":
        fail("--checkpoint-every: a wall-clock run is not reproducible, so it cannot be resumed")
    if path is None:
        base = os.fspath(trace_path) if trace_path is not None else f"{s.name}.jsonl"
        path = Path(base + ".checkpoint")
    if path.exists() and not path.is_file():
        fail(f"checkpoint {path}: is not a regular file")
    return Checkpoints(output_path(os.fspath(path), "checkpoint"), every, s)


def _simulation(s: Scenario, ck: Any, trace_path: Path | None, progress: Any) -> Any:
    """A fresh simulation of ``s``, or the one saved in the checkpoint ``ck``."""
    if ck is None:
        return s.to_simulation(trace_path=trace_path, progress=progress)
    return resume(ck, s, trace_path=trace_path, progress=progress)



_OPTIONS = {
    "run.seed": "--seed",
    "algorithm": "--algorithm",
    "run.model": "--model",
    "world.size": "--size",
    "faults.drop": "--drop-rate",
    "output.trace": "--trace",
    "run.monitor_every": "--monitor-every",
    "run.max_steps": "--max-steps",
    "run.goal": "--goal",
}


def _with_options(message: str) -> str:
    """Name the option beside the scenario key it sets: ``world.size (--size): ...``."""
    for key, option in _OPTIONS.items():
        message = message.replace(f"{key}:", f"{key} ({option}):")
    return message


def _succeeded(result: dict[str, Any]) -> bool:
    from robomotion_actors.runs.sim import succeeded  # (loads the runtime)

    return succeeded(result)  # a baseline's stability violations are its result


def _result(s: Scenario, outcome: Any) -> dict[str, Any]:
    """The metrics, with the scenario's name and what went wrong, if anything."""
    result: dict[str, Any] = {"scenario": s.name, **outcome.metrics}
    result["first_violations"] = [
        {"step": v.step, "kind": v.kind, "modules": list(v.modules[:20]), "detail": v.detail}
        for v in outcome.violations[:LISTED]
    ]
    result["deadlock_report"] = outcome.deadlock
    return result


class ProgressBar:
    """A rich progress bar on stderr: distance travelled out of the goal."""

    def __init__(self, s: Scenario) -> None:
        self.goal = s.goal
        self.bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:.2f}/{task.total:.0f} units"),
            TextColumn("step {task.fields[step]}"),
            TimeElapsedColumn(),
            console=err,
        )
        self.task = self.bar.add_task(f"{s.name} ({s.run.model})", total=self.goal, step=0)

    def __enter__(self):
        self.bar.start()
        return self.update

    def update(self, step: int, distance: float) -> None:
        self.bar.update(self.task, completed=min(max(distance, 0.0), self.goal), step=step)

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()


def _leg_done(step: int | None) -> str:
    """A route leg's row in the summary: the step at which it was done."""
    return "not done" if step is None else f"done at step {step}"


def _summary(
    s: Scenario,
    outcome: Any,
    m: dict[str, Any],
    trace_path: Path | None,
    json_path: Path | None,
    console: Console = out,
) -> None:
    ok = _succeeded(m)
    caption = _caption(ok, m)
    if outcome.interrupted:
        caption = f"INTERRUPTED at step {m['steps']}: the figures so far"
    table = Table(
        title=f"robomotion run: {s.name}",
        caption=caption,
        show_header=False,
    )
    table.add_column("metric")
    table.add_column("value", justify="right")
    spu = m["steps_per_unit"]
    rows: list[tuple[str, str]] = [
        ("world", f"{s.world.describe()} ({m['modules']} modules)"),
        ("model, seed", f"{m['model']}, {m['seed']}"),
        ("goal D", f"{m['goal']} units"),
        *[
            (f"  leg {i}: {leg['direction']} {leg['length']}", _leg_done(leg["done_at"]))
            for i, leg in enumerate(m.get("route", ()), 1)
        ],
        ("steps T", str(m["steps"])),
        ("distance travelled", f"{m['distance']:.3f}"),
        ("reached", "yes" if m["reached"] else "no"),
        ("steps per unit T/D", f"{spu:.2f}" if spu is not None and m["reached"] else "-"),
        ("SAM rate", f"{m['sam']:.2%}"),
        ("actuations", str(m["actuations"])),
        ("messages sent", str(m["messages_sent"])),
        ("messages delivered", str(m["messages_delivered"])),
        ("messages dropped", str(m["messages_dropped"])),
    ]
    causes = {
        "no neighbour on that face": m.get("messages_unroutable", 0),
        "contact broken in flight": m.get("messages_link_broken", 0),
        "mailbox overflow": m.get("mailbox_overflow", 0),
    }
    causes["lost to faults"] = m["messages_dropped"] - sum(causes.values())
    rows += [(f"  dropped: {why}", str(k)) for why, k in causes.items() if k]
    rows += [
        ("moves granted", str(m["moves_granted"])),
        ("moves denied", str(m["moves_denied"])),
    ]
    rows += [(f"  denied: {why}", str(k)) for why, k in m["moves_denied_by_reason"].items()]
    by_kind = ", ".join(f"{k} {v}" for k, v in m.get("violations_by_kind", {}).items())
    k = s.run.monitor_every
    monitors = "off" if k == 0 else "every step" if k == 1 else f"every {k} steps"
    rows += [
        ("violations", f"{m['violations']}" + (f" ({by_kind})" if by_kind else "")),
        ("monitors", monitors),
        ("deadlock", _deadlock_text(outcome.deadlock)),
        ("wall time", f"{m['wall_seconds']:.2f} s"),
        ("peak memory", f"{m['peak_rss_bytes'] / 2**20:.1f} MiB"),
        ("messages delivered per second", f"{m['messages_per_second']:,.0f}"),
        ("moves per second", f"{m['moves_per_second']:,.0f}"),
    ]
    if "zenoh" in m:
        z = m["zenoh"]
        peaks = ", ".join(f"{(b or 0) / 2**20:.0f}" for b in z["host_peak_rss_bytes"].values())
        rows += [
            ("zenoh hosts", f"{z['hosts']} (peak memory {peaks} MiB)"),
            ("zenoh round, median", f"{z['round_seconds_median'] * 1e3:.2f} ms"),
            ("zenoh frames rejected", str(sum(z["frames_rejected"].values()))),
        ]
    if trace_path is not None:
        rows.append(("trace", str(trace_path)))
    if json_path is not None:
        rows.append(("metrics file", str(json_path)))
    for name, value in rows:
        table.add_row(name, value)
    console.print(table)
    if outcome.violations:
        console.print(_violations_table(outcome.violations))
    if outcome.deadlock:
        console.print(_stuck_table(outcome.deadlock))


def _caption(ok: bool, m: dict[str, Any]) -> str:
    if not ok:
        return "FAILED"
    if m["violations"]:
        return "reached the goal, no deadlock; stability violations: the baseline's result"
    return "reached the goal, no violation, no deadlock"


def _deadlock_text(deadlock: dict[str, Any] | None) -> str:
    if not deadlock:
        return "no"
    return f"yes: no move for {deadlock['idle_steps']} steps, until step {deadlock['step']}"


def _violations_table(violations: list[Any]) -> Table:
    table = Table(title=f"first violations ({len(violations)} in all)")
    for col in ("step", "kind", "modules", "detail"):
        table.add_column(col)
    for v in violations[:LISTED]:
        mods = ", ".join(map(str, v.modules[:8])) + (" ..." if len(v.modules) > 8 else "")
        table.add_row(str(v.step), v.kind, mods, v.detail)
    return table


def _stuck_table(deadlock: dict[str, Any]) -> Table:
    groups = deadlock["lgroups"]
    table = Table(title=f"stuck L-groups at step {deadlock['step']} ({len(groups)})")
    for col in ("L-main", "cell", "status", "phase", "flags", "children acknowledged"):
        table.add_column(col)
    for g in groups:
        table.add_row(
            str(g["module"]),
            str(tuple(g["cell"])),
            str(g["status"]),
            str(g["phase"]),
            str(g["flags"]),
            str(g["children_acknowledged"]),
        )
    return table
