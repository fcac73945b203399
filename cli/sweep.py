"""``robomotion sweep``: the cube test over sizes, seeds and models; CSV files and plots."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from robomotion_actors.runs.scenario import Scenario, ScenarioError, load_scenario
from robomotion_actors.runs.sweep import (
    PLOTS,
    RESULT_COLUMNS,
    SUMMARY_COLUMNS,
    Plan,
    RunError,
    SweepError,
    parse_ints,
    parse_names,
    run_sweep,
    succeeded,
    summarise,
    write_csv,
    write_plots,
)

from .common import FAILED, err, fail, one_line_json, out

TABLE_WIDTH = 160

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


def sweep(
    sizes: Annotated[str, typer.Option(help="Cube sides, comma-separated (even, >= 4).")] = (
        "4,6,8,10"
    ),
    seeds: Annotated[str, typer.Option(help="Seeds, comma-separated.")] = "1,2,3",
    models: Annotated[
        str, typer.Option(help="Execution models, comma-separated.")
    ] = "serial,synchronous,asynchronous",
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
    out_dir: Annotated[
        Path, typer.Option("--out", help="Directory for results.csv, summary.csv and plots.")
    ] = Path("out/sweep"),
    json_out: Annotated[
        bool, typer.Option("--json", help="Print the rows and summary as one JSON object.")
    ] = False,
) -> None:
    """Run the cube test for every size x seed x model; write CSV files and plots.

    Exit 0 if every run reached its goal with no violation and no deadlock, 1 if not.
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
    try:
        plan = Plan.build(
            sizes=parse_ints(sizes, "--sizes"),
            seeds=parse_ints(seeds, "--seeds"),
            models=parse_names(models),
            base=_base(scenario),
            changes=changes,
        )
    except SweepError as e:
        fail(_with_options(str(e)))
    _prepare(out_dir)
    results, summary_path = out_dir / "results.csv", out_dir / "summary.csv"

    def save(rows: list[dict[str, Any]]) -> None:
        write_csv(results, RESULT_COLUMNS, rows)

    try:
        if not json_out and err.is_terminal:
            with _progress(len(plan.runs)) as on_start:
                rows = run_sweep(plan, on_start=on_start, on_row=save)
        else:
            rows = run_sweep(plan, on_row=save)
    except KeyboardInterrupt:
        fail(f"interrupted; {results} holds the runs that finished", 130)
    except RunError as e:
        fail(f"{e}; {results} holds the runs that finished before it", FAILED)
    except OSError as e:
        fail(f"{e.filename or out_dir}: {e.strerror or e}")
    summary = summarise(rows)
    write_csv(summary_path, SUMMARY_COLUMNS, summary)
    plots = write_plots(summary, out_dir)
    ok = succeeded(rows)
    files = [results, summary_path, *plots]
    if json_out:
        typer.echo(
            one_line_json(
                {"ok": ok, "runs": rows, "summary": summary, "files": [str(f) for f in files]}
            )
        )
    else:
        # rich assumes 80 columns when stdout is not a terminal; this table needs more
        console = out if out.is_terminal else Console(width=TABLE_WIDTH, highlight=False)
        console.print(_table(summary, ok))
        console.print("wrote " + ", ".join(str(f) for f in files), soft_wrap=True)
    if not ok:
        raise typer.Exit(FAILED)


def _base(path: Path | None) -> Scenario | None:
    if path is None:
        return None
    try:
        return load_scenario(path)
    except ScenarioError as e:
        fail(str(e))


def _with_options(message: str) -> str:
    for key, option in _FAULT_OPTIONS.items():
        message = message.replace(f"{key}:", f"{key} ({option}):")
    return message


def _prepare(directory: Path) -> None:
    if directory.exists() and not directory.is_dir():
        fail(f"--out {directory}: is not a directory")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        fail(f"--out {directory}: cannot create the directory: {e.strerror or e}")
    for name in ("results.csv", "summary.csv", *PLOTS):
        if (directory / name).is_dir():
            fail(f"--out {directory}: {name} is a directory")


class _progress:
    """A rich progress bar on stderr over the runs of the sweep."""

    def __init__(self, total: int) -> None:
        self.bar = Progress(
            TextColumn("[bold]sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.description}"),
            TimeElapsedColumn(),
            console=err,
        )
        self.task = self.bar.add_task("", total=total)

    def __enter__(self):
        self.bar.start()
        return self.start

    def start(self, i: int, run: Any) -> None:
        self.bar.update(self.task, completed=i, description=run.describe())

    def __exit__(self, *exc: object) -> None:
        self.bar.update(self.task, completed=self.bar.tasks[0].total)
        self.bar.stop()


def _table(summary: list[dict[str, Any]], ok: bool) -> Table:
    table = Table(
        title="robomotion sweep: the cube test, mean over seeds \\[min, max]",
        caption="every run reached its goal, no violation, no deadlock" if ok else "FAILED",
    )
    for column in (
        "side",
        "n",
        "model",
        "reached",
        "T",
        "T/D",
        "SAM",
        "violations",
        "deadlocks",
        "wall",
        "memory",
    ):
        table.add_column(column, justify="left" if column == "model" else "right")
    for s in summary:
        table.add_row(
            str(s["size"]),
            f"{s['modules']:,}",
            s["model"],
            f"{s['reached']}/{s['runs']}",
            _spread(s, "steps", "{:.1f}", "{:.0f}"),
            _spread(s, "steps_per_unit", "{:.2f}"),
            _spread(s, "sam", "{:.2%}", "{:.1%}"),
            str(s["violations"]),
            str(s["deadlocks"]),
            f"{s['wall_seconds_mean']:.2f} s",
            f"{s['peak_rss_bytes_max'] / 2**20:.0f} MiB",
        )
    return table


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
