"""``robomotion sweep``: the cube test over a grid of sizes, algorithms, models, scenario
parameters and seeds, in parallel worker processes; CSV files and plots."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from robomotion_actors.runs.scenario import Scenario, ScenarioError, load_scenario
from robomotion_actors.runs.sweep import (
    Plan,
    RunError,
    SweepError,
    growth,
    kept_rows,
    output_names,
    parse_ints,
    parse_names,
    parse_param,
    read_rows,
    run_sweep,
    stale_outputs,
    succeeded,
    summarise,
    with_kept,
    write_csv,
    write_plots,
)

from .common import FAILED, err, fail, one_line_json, out, write_json_atomically

TABLE_WIDTH = 180

# the scenario keys the fault options set, and the option named in an error message
_FAULT_OPTIONS = {
    "faults.drop": "--drop-rate",
    "faults.duplicate": "--duplicate",
    "faults.delay_max": "--delay-max",
    "faults.skip_turn": "--skip-turn",
    "faults.move_delay_max": "--move-delay-max",
    "run.monitor_every": "--monitor-every",
    "run.max_steps": "--max-steps",
}


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def sweep(
    sizes: Annotated[str, typer.Option(help="Cube sides, comma-separated (even, >= 4).")] = (
        "4,6,8,10"
    ),
    seeds: Annotated[str, typer.Option(help="Seeds, comma-separated.")] = "1,2,3",
    models: Annotated[
        str, typer.Option(help="Execution models, comma-separated.")
    ] = "serial,synchronous,asynchronous",
    algorithms: Annotated[
        str, typer.Option(help="robomotion and/or the waterflow baseline, comma-separated.")
    ] = "robomotion",
    param: Annotated[
        list[str] | None,
        typer.Option(
            help="KEY=V1,V2,...: sweep any scenario key too (repeatable), "
            "such as faults.drop=0,0.1,0.2."
        ),
    ] = None,
    scenario: Annotated[
        Path | None,
        typer.Option(help="Take faults, limits and runtime options from this scenario file."),
    ] = None,
    drop_rate: Annotated[
        float | None, typer.Option(help="Module-to-module message drop probability.")
    ] = None,
    duplicate: Annotated[
        float | None, typer.Option(help="Message duplication probability.")
    ] = None,
    delay_max: Annotated[
        int | None, typer.Option(help="Extra message delay, uniform in [0, N] steps.")
    ] = None,
    skip_turn: Annotated[
        float | None, typer.Option(help="Probability that a module skips its turn.")
    ] = None,
    move_delay_max: Annotated[
        int | None, typer.Option(help="A granted move takes uniform [1, N] steps.")
    ] = None,
    monitor_every: Annotated[
        int | None, typer.Option(help="Check the invariants every K steps; 0: off.")
    ] = None,
    max_steps: Annotated[int | None, typer.Option(help="Stop each run after N steps.")] = None,
    jobs: Annotated[
        int | None,
        typer.Option(help="Runs at a time, each in its own process (default: the cores)."),
    ] = None,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Keep the finished rows of --out's results.csv (those of other sizes, "
            "seeds, models or values too: a sweep is extended); run the rest.",
        ),
    ] = False,
    out_dir: Annotated[
        Path, typer.Option("--out", help="Directory for results.csv, summary.csv and plots.")
    ] = Path("out/sweep"),
    json_out: Annotated[
        bool, typer.Option("--json", help="Print the rows and summary as one JSON object.")
    ] = False,
) -> None:
    """Run the cube test for every size x algorithm x model x parameter x seed; write CSV
    files and plots.

    Exit 0 if every run in results.csv (kept ones included) reached its goal with no
    deadlock and no violation (for the Waterflow baseline, stability violations are
    counted, not failed), 1 if not.
    """
    changes = {
        key: value
        for key, value in (
            ("faults.drop", drop_rate),
            ("faults.duplicate", duplicate),
            ("faults.delay_max", delay_max),
            ("faults.skip_turn", skip_turn),
            ("faults.move_delay_max", move_delay_max),
            ("run.monitor_every", monitor_every),
            ("run.max_steps", max_steps),
        )
        if value is not None
    }
    jobs = _cores() if jobs is None else jobs
    if jobs < 1:
        fail(f"--jobs: must be at least 1, got {jobs}")
    base = _base(scenario)
    try:
        params = [parse_param(p, base) for p in param or ()]
        plan = Plan.build(
            sizes=parse_ints(sizes, "--sizes"),
            seeds=parse_ints(seeds, "--seeds"),
            models=parse_names(models),
            algorithms=parse_names(algorithms),
            params=params,
            base=base,
            changes=changes,
        )
    except SweepError as e:
        fail(_with_options(str(e)))
    _prepare(out_dir, plan)
    results, summary_path = out_dir / "results.csv", out_dir / "summary.csv"
    settings_path = out_dir / "sweep.json"
    done = _resumed(out_dir, plan) if resume else {}
    try:
        # Nothing of an earlier sweep stays beside this one's rows: its summary and
        # plots go now, and results.csv holds only this plan's rows from the start.
        for stale in stale_outputs(out_dir):
            if not (resume and stale.name in ("results.csv", "sweep.json")):
                stale.unlink()
        write_json_atomically(settings_path, plan.settings())
        rows_done = [r for r in (done.get(run.key()) for run in plan.runs) if r is not None]
        kept = kept_rows(plan, done)  # runs of an earlier grid: kept, not run again
        write_csv(results, plan.columns, with_kept(kept, rows_done))
    except OSError as e:
        fail(f"--out {out_dir}: {e.strerror or e}")

    def save(rows: list[dict[str, Any]]) -> None:
        write_csv(results, plan.columns, with_kept(kept, rows))

    old_term = signal.signal(signal.SIGTERM, _interrupt)
    try:
        if not json_out and err.is_terminal:
            with _progress(len(plan.runs), len(rows_done)) as on_start:
                rows = run_sweep(plan, jobs, done, on_start=on_start, on_row=save)
        else:
            rows = run_sweep(plan, jobs, done, on_row=save)
    except KeyboardInterrupt:
        fail(f"interrupted; {results} holds the runs that finished (--resume goes on)", 130)
    except RunError as e:
        fail(f"{e}; {results} holds the runs that finished before it", FAILED)
    except OSError as e:
        fail(f"{e.filename or out_dir}: {e.strerror or e}")
    finally:
        signal.signal(signal.SIGTERM, old_term)
    rows = with_kept(kept, rows)
    summary = summarise(plan, rows)
    write_csv(summary_path, plan.summary_columns, summary)
    plots = write_plots(plan, summary, out_dir)
    fits = growth(summary, plan)
    ok = succeeded(rows)
    files = [results, summary_path, settings_path, *plots]
    if json_out:
        typer.echo(
            one_line_json(
                {
                    "ok": ok,
                    "runs": rows,
                    "summary": summary,
                    "growth": fits,
                    "resumed": len(rows_done),
                    "kept": len(kept),
                    "files": [str(f) for f in files],
                }
            )  # fmt: skip
        )
    else:
        # rich assumes 80 columns when stdout is not a terminal; this table needs more
        console = out if out.is_terminal else Console(width=TABLE_WIDTH, highlight=False)
        console.print(_table(plan, summary, ok))
        for fit in fits:
            console.print(_fit_line(plan, fit), soft_wrap=True)
        if rows_done:
            console.print(f"resumed: {len(rows_done)} of {len(plan.runs)} runs were already done")
        if kept:
            console.print(
                f"kept: {len(kept)} rows of {results} from other sizes, seeds, models or "
                "values (in the table, the summary and the plots)",
                soft_wrap=True,
            )
        console.print("wrote " + ", ".join(str(f) for f in files), soft_wrap=True)
    if not ok:
        raise typer.Exit(FAILED)


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # SIGTERM stops a sweep as Ctrl-C does


def _base(path: Path | None) -> Scenario | None:
    if path is None:
        return None
    try:
        return load_scenario(path)
    except ScenarioError as e:
        fail(str(e))


def _with_options(message: str) -> str:
    if message.startswith("--param"):
        return message  # a key given with --param, not by its own option
    for key, option in _FAULT_OPTIONS.items():
        message = message.replace(f"{key}:", f"{key} ({option}):")
    return message


def _prepare(directory: Path, plan: Plan) -> None:
    if directory.exists() and not directory.is_dir():
        fail(f"--out {directory}: is not a directory")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        fail(f"--out {directory}: cannot create the directory: {e.strerror or e}")
    for name in output_names(plan):
        path = directory / name
        if path.exists() and not path.is_file():
            fail(f"--out {directory}: {name} is not a regular file")


def _resumed(directory: Path, plan: Plan) -> dict[tuple[str, ...], dict[str, Any]]:
    """The finished rows of an earlier run of this sweep, by run key."""
    results, settings = directory / "results.csv", directory / "sweep.json"
    if not results.is_file():
        return {}  # nothing to resume: a fresh sweep
    try:
        earlier = json.loads(settings.read_text(encoding="utf-8"))
    except FileNotFoundError:
        fail(f"--resume: {settings} is missing: cannot tell how {results} was made")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        fail(f"--resume: {settings}: unreadable: {e}")
    if earlier != plan.settings():
        fail(
            f"--resume: {results} was made with other settings (faults, limits, runtime "
            f"options or swept keys; see {settings}): start a fresh sweep, or another --out"
        )
    try:
        return read_rows(results, plan)
    except SweepError as e:
        fail(str(e))
    except OSError as e:
        fail(f"--resume: {results}: {e.strerror or e}")


class _progress:
    """One rich progress bar on stderr over the runs of the sweep."""

    def __init__(self, total: int, done: int) -> None:
        self.bar = Progress(
            TextColumn("[bold]sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.description}"),
            TimeElapsedColumn(),
            console=err,
        )
        self.task = self.bar.add_task("", total=total, completed=done)

    def __enter__(self):
        self.bar.start()
        return self.start

    def start(self, finished: int, running: list[Any]) -> None:
        what = "; ".join(r.describe() for r in running[:3])
        more = f" (+{len(running) - 3})" if len(running) > 3 else ""
        self.bar.update(self.task, completed=finished, description=escape(what + more))

    def __exit__(self, *exc: object) -> None:
        if exc[0] is None:
            self.bar.update(self.task, completed=self.bar.tasks[0].total)
        self.bar.stop()


def _table(plan: Plan, summary: list[dict[str, Any]], ok: bool) -> Table:
    table = Table(
        title="robomotion sweep: the cube test, mean over seeds \\[min, max]",
        caption=_caption(ok, summary),
    )
    columns = ["side", "n", "algorithm", "model", *plan.params, "reached", "T", "T/D", "SAM",
               "msgs/D", "violations", "stability", "deadlocks", "wall", "memory"]  # fmt: skip
    for column in columns:
        left = column in ("algorithm", "model")
        table.add_column(column, justify="left" if left else "right")
    for s in summary:
        table.add_row(
            str(s["size"]),
            f"{s['modules']:,}",
            s["algorithm"],
            s["model"],
            *(str(s[k]) for k in plan.params),
            f"{s['reached']}/{s['runs']}",
            _spread(s, "steps", "{:.1f}", "{:.0f}"),
            _spread(s, "steps_per_unit", "{:.2f}"),
            _spread(s, "sam", "{:.2%}", "{:.1%}"),
            _spread(s, "messages_per_unit", "{:,.0f}"),
            str(s["violations"]),
            str(s["stability_violations"]),
            str(s["deadlocks"]),
            f"{s['wall_seconds_mean']:.2f} s",
            f"{s['peak_rss_bytes_max'] / 2**20:.0f} MiB",
        )
    return table


def _caption(ok: bool, summary: list[dict[str, Any]]) -> str:
    if not ok:
        return "FAILED"
    if any(s["violations"] for s in summary):
        return "every run reached its goal, no deadlock; Waterflow's stability violations counted"
    return "every run reached its goal, no violation, no deadlock"


def _fit_line(plan: Plan, fit: dict[str, Any]) -> str:
    what = ", ".join(str(fit[k]) for k in plan.groups if k != "size")
    return (
        f"{what}: steps per unit = {fit['intercept']:.2f} + {fit['slope']:.3f} x side "
        f"(least squares over {fit['sizes']} sizes, r^2 = {fit['r2']:.4f})"
    )


def _spread(s: dict[str, Any], metric: str, fmt: str, bound: str | None = None) -> str:
    """``mean [min, max]`` (the brackets escaped for rich), or the mean alone."""
    mean, lo, hi = s[f"{metric}_mean"], s[f"{metric}_min"], s[f"{metric}_max"]
    if mean is None:
        return "-"
    b = bound or fmt
    low, high = b.format(lo), b.format(hi)
    if low == high:
        return fmt.format(mean)
    return escape(f"{fmt.format(mean)} [{low}, {high}]")
