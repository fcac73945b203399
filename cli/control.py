"""``robomotion control``: send the external controller's requests live (SPEC 6, 10).

    robomotion control reverse [SCENARIO] --after 1.5 [--every 2.0 --times 2]
    robomotion control turn left|right [SCENARIO] --after 1.0   (a robot one tunnel wide)

For now the controller is in-process: the scenario is run in the wall-clock model and, beside
it on the same asyncio loop, a task calls ``Controller.request`` after ``--after`` seconds of
wall time (and again every ``--every`` seconds, ``--times`` in all), just as a service
listening on a Zenoh key would once that transport exists.  The run ends at its goal or at
``run.max_steps``; the summary says when each request was sent and acknowledged.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from robomotion_actors.runs.controller import ControlError
from robomotion_actors.runs.scenario import Scenario, ScenarioError

from .common import FAILED, fail, one_line_json, out, scenario_or_default

app = typer.Typer(
    help="Send REVERSE-DIRECTION (or CHANGE-DIRECTION) live to a wall-clock run.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

SCENARIO = Annotated[
    Path | None,
    typer.Argument(help="Scenario file (TOML, see configs/); default: a cube of side 6."),
]
AFTER = Annotated[float, typer.Option(help="Seconds of wall time before the first request.")]
EVERY = Annotated[float, typer.Option(help="Seconds between requests, if more than one.")]
TIMES = Annotated[int, typer.Option(help="How many requests to send.")]
STEP_SECONDS = Annotated[
    float, typer.Option(help="Wall time of one time step (runtime.seconds_per_step).")
]
MAX_STEPS = Annotated[int | None, typer.Option(help="Stop after this many steps.")]
JSON_OUT = Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")]


@app.command("reverse")
def reverse(
    scenario: SCENARIO = None,
    after: AFTER = 1.0,
    every: EVERY = 2.0,
    times: TIMES = 1,
    seconds_per_step: STEP_SECONDS = 0.01,
    max_steps: MAX_STEPS = None,
    json_out: JSON_OUT = False,
) -> None:
    """REVERSE-DIRECTION, live: the robot goes back the way it came."""
    _live("reverse", scenario, after, every, times, seconds_per_step, max_steps, json_out)


@app.command("turn")
def turn(
    side: Annotated[str, typer.Argument(help="left or right")],
    scenario: SCENARIO = None,
    after: AFTER = 1.0,
    seconds_per_step: STEP_SECONDS = 0.01,
    max_steps: MAX_STEPS = None,
    json_out: JSON_OUT = False,
) -> None:
    """CHANGE-DIRECTION, live: the robot (one tunnel wide) turns left or right."""
    if side not in ("left", "right"):
        fail(f"turn {side}: choose left or right")
    _live(f"turn-{side}", scenario, after, 1.0, 1, seconds_per_step, max_steps, json_out)


def _live(
    request: str,
    path: Path | None,
    after: float,
    every: float,
    times: int,
    seconds_per_step: float,
    max_steps: int | None,
    json_out: bool,
) -> None:
    if after < 0 or every <= 0:
        fail("--after must be >= 0 and --every > 0 (seconds)")
    if times < 1:
        fail("--times must be at least 1")
    s = scenario_or_default(path)
    changes: dict[str, Any] = {
        "run.model": "wallclock",
        "runtime.seconds_per_step": seconds_per_step,
    }
    if max_steps is not None:
        changes["run.max_steps"] = max_steps
    try:
        s = s.override(changes, source="command-line options")
    except ScenarioError as e:
        fail(str(e))
    try:
        metrics = asyncio.run(_run(s, request, after, every, times))
    except KeyboardInterrupt:
        fail("interrupted; no results written", 130)
    except ControlError as e:
        fail(str(e))
    ok = metrics["violations"] == 0 and not metrics["deadlock"]
    if json_out:
        typer.echo(one_line_json(metrics))
    else:
        _summary(s, metrics, ok)
    if not ok:
        raise typer.Exit(FAILED)


async def _run(s: Scenario, request: str, after: float, every: float, times: int) -> dict:
    sim = s.to_simulation()
    controller = sim.controller
    controller.check(request)  # refused at once, not after the run

    async def send() -> None:
        await asyncio.sleep(after)
        for i in range(times):
            if i:
                await asyncio.sleep(every)
            controller.request(request)

    sender = asyncio.create_task(send())
    try:
        outcome = await sim.run()
    finally:
        sender.cancel()
        try:
            await sender
        except asyncio.CancelledError:
            pass
    return {"scenario": s.name, **outcome.metrics}



def _summary(s: Scenario, m: dict[str, Any], ok: bool) -> None:
    table = Table(
        title=f"robomotion control: {s.name}",
        caption="no violation, no deadlock" if ok else "FAILED",
        show_header=False,
    )
    table.add_column("what")
    table.add_column("value", justify="right")
    table.add_row("world", f"{s.world.describe()} ({m['modules']} modules)")
    table.add_row("steps", str(m["steps"]))
    table.add_row("distance travelled", f"{m['distance']:.3f}")
    for r in m["control"]:
        sent = r["first_sent"] if r["first_sent"] is not None else "not yet"
        ack = r["acknowledged"] if r["acknowledged"] is not None else "not yet"
        table.add_row(f"{r['request']} #{r['count']}", f"sent at step {sent}, acknowledged {ack}")
    table.add_row("violations", str(m["violations"]))
    table.add_row("front skew", str(m["front_skew"]))
    out.print(table)
