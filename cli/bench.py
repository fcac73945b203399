"""``robomotion bench``: the benchmarks, as a rich table or one JSON line.

The work is done by :mod:`robomotion_actors.runs.bench`; this module only parses
options and prints.  With ``--json`` the last line of the output is one JSON
object with every figure.
"""

from __future__ import annotations

import json
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from robomotion_actors.runs import bench
from robomotion_actors.runtime import MODELS

app = typer.Typer(
    help="Benchmarks: runtime message throughput, VisibleSim's distance flood, "
    "the lattice authority and monitors, and the Robomotion cube test.",
    no_args_is_help=True,
)

JSON = typer.Option(
    False, "--json", help="Print one JSON object (the last line) instead of a table."
)
SEED = typer.Option(0, "--seed", help="Seed of every random stream.")
REPEAT = typer.Option(
    1, "--repeat", min=1, help="Run N times and report the median run (and every run's figure)."
)


def _flatten(data: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    rows: list[tuple[str, Any]] = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            rows += _flatten(value, name + ".")
        else:
            rows.append((name, value))
    return rows


def _show(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:,.4g}" if abs(value) < 1000 else f"{value:,.0f}"
    if isinstance(value, int):
        return f"{value:,}"
    return str(value)


def _emit(result: dict[str, Any], as_json: bool, title: str) -> None:
    if as_json:
        typer.echo(json.dumps(result, sort_keys=False))
        return
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key, value in _flatten(result):
        table.add_row(key, _show(value))
    Console().print(table)


@app.command()
def runtime(
    actors: int = typer.Option(100_000, "--actors", min=4, help="Actors on the ring (even)."),
    messages: int = typer.Option(2_000_000, "--messages", min=1, help="Messages to deliver."),
    tokens: int = typer.Option(1000, "--tokens", min=1, help="Tokens circulating at once."),
    synchronous: bool = typer.Option(
        True, "--synchronous/--serial-only", help="Also run the synchronous model."
    ),
    seed: int = SEED,
    repeat: int = REPEAT,
    as_json: bool = JSON,
) -> None:
    """Message throughput of the runtime: tokens relayed round a ring of actors."""
    models = ("serial", "synchronous") if synchronous else ("serial",)
    result = bench.runtime_bench(actors, messages, tokens, models, seed, repeat=repeat)
    _emit(result, as_json, f"runtime: {result['actors']:,} actors")


@app.command()
def flood(
    size: int = typer.Option(40, "--size", min=1, help="Side of the cube."),
    first_turns: bool = typer.Option(
        False,
        "--first-turns",
        help="Give every module its idle first turn, as a scenario run does.",
    ),
    reference: bool = typer.Option(
        False, "--reference", help="Also time the same flood as a bare Python heap loop."
    ),
    seed: int = SEED,
    repeat: int = REPEAT,
    as_json: bool = JSON,
) -> None:
    """VisibleSim's distanceSC: a distance flood from a corner, asynchronous virtual time."""
    result = bench.flood_bench(
        size, seed=seed, first_turns=first_turns, reference=reference, repeat=repeat
    )
    _emit(result, as_json, f"flood: cube of side {size}")


@app.command()
def authority(
    moves: int = typer.Option(400_000, "--moves", min=1, help="Moves for the rate."),
    moves_per_step: int = typer.Option(25, "--moves-per-step", min=1),
    steps: int = typer.Option(2000, "--steps", min=1, help="Steps for the monitor cost."),
    small: int = typer.Option(10, "--small", min=2, help="Side of the small cube."),
    large: int = typer.Option(40, "--large", min=2, help="Side of the large cube."),
    seed: int = SEED,
    as_json: bool = JSON,
) -> None:
    """Granted moves per second of the authority; monitor cost per step at two sizes."""
    result = bench.authority_bench(
        sizes=(small, large),
        moves=moves,
        moves_per_step=moves_per_step,
        monitor_steps=steps,
        seed=seed,
    )
    _emit(result, as_json, "authority and monitors")


@app.command()
def cube(
    size: int = typer.Option(10, "--size", min=4, help="Side of the cube (even)."),
    model: str = typer.Option("serial", "--model", help=f"One of {', '.join(MODELS)}."),
    monitor_every: int = typer.Option(
        1, "--monitor-every", min=0, help="Check the invariants every K steps (0: never)."
    ),
    max_steps: int = typer.Option(100_000, "--max-steps", min=1),
    seed: int = SEED,
    as_json: bool = JSON,
) -> None:
    """The Robomotion cube locomotion test (SPEC 7), timed."""
    if model not in MODELS:
        raise typer.BadParameter(f"unknown model {model!r}; choose from {', '.join(MODELS)}")
    result = bench.cube_bench(
        size, model=model, monitor_every=monitor_every, seed=seed, max_steps=max_steps
    )
    _emit(result, as_json, f"cube: side {size}, {model}")


@app.command()
def monitors(
    size: int = typer.Option(40, "--size", min=4, help="Side of the cube (even)."),
    monitor_every: int = typer.Option(10, "--monitor-every", min=1, help="Check every K steps."),
    max_steps: int = typer.Option(200, "--max-steps", min=1),
    seed: int = typer.Option(1, "--seed", help="Seed of every random stream."),
    as_json: bool = JSON,
) -> None:
    """A serial cube run with the time of each invariant check (in this process)."""
    result = bench.monitors_bench(size, monitor_every=monitor_every, max_steps=max_steps, seed=seed)
    _emit(result, as_json, f"monitors: side {size}")


@app.command()
def zenoh(
    messages: int = typer.Option(
        1_000_000, "--messages", min=1000, help="Messages per batch size."
    ),
    rounds: int = typer.Option(2000, "--rounds", min=10, help="Round trips for the latency."),
    size: int = typer.Option(
        20, "--size", min=0, help="Cube side, in-process vs 2 hosts (0: skip)."
    ),
    large: int = typer.Option(40, "--large", min=0, help="Larger cube over 2 hosts (0: skip)."),
    monitor_every: int = typer.Option(1, "--monitor-every", min=0, help="Invariant checks."),
    as_json: bool = JSON,
) -> None:
    """Eclipse Zenoh: messages per second between two processes, round latency, and
    the synchronous cube over 2 host processes against in-process."""
    from robomotion_actors.services import bench as zbench
    from robomotion_actors.transport.zenoh import FabricError

    try:
        result: dict[str, Any] = zbench.fabric_bench(messages=messages, rounds=rounds)
        if size:
            result["cube"] = zbench.cube_over_hosts(size, 2, monitor_every)
        if large:
            result["large"] = zbench.large_over_hosts(large, 2, monitor_every)
    except FabricError as e:
        raise typer.BadParameter(str(e)) from None
    _emit(result, as_json, "zenoh: two processes on loopback")


if __name__ == "__main__":
    app()
