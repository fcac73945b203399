"""``robomotion control``: send the external controller's requests live (SPEC 6, 10).

    robomotion control reverse [SCENARIO] --after 1.5 [--every 2.0 --times 2]
    robomotion control turn left|right [SCENARIO] --after 1.0   (boxes a x 2 x 2|4|6, a x 4 x 2|4)

In-process, the scenario is run in the wall-clock model and, beside it on the same asyncio
loop, a task calls ``Controller.request`` after ``--after`` seconds of wall time (and again
every ``--every`` seconds, ``--times`` in all).  The run ends at its goal or at
``run.max_steps``; the summary says when each request was sent and acknowledged.

Over Zenoh, the controller lives beside the authority and the request travels the fabric:

    robomotion control reverse [SCENARIO] --transport zenoh --hosts 2 --after 1.5
        (starts the authority and the hosts, as ``run --transport zenoh`` does, and sends
        the request from a session of its own, ``--after`` seconds after the authority is up)
    robomotion control reverse --run-id R --connect tcp/HOST:PORT [--key-file K]
        (sends it to the authority of a running ``serve authority`` of run R, and exits)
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
TRANSPORT = Annotated[
    str, typer.Option(help="inprocess, or zenoh: the authority and --hosts host processes.")
]
HOSTS = Annotated[int, typer.Option(min=1, help="Actor host processes (--transport zenoh).")]
RUN_ID = Annotated[
    str | None, typer.Option(help="Send to the running authority of this run (Zenoh).")
]
CONNECT = Annotated[
    list[str] | None, typer.Option(help="Endpoint of that authority or a router (repeat).")
]
KEY_FILE = Annotated[Path | None, typer.Option(help="File holding that run's secret key.")]


@app.command("reverse")
def reverse(
    scenario: SCENARIO = None,
    after: AFTER = 1.0,
    every: EVERY = 2.0,
    times: TIMES = 1,
    seconds_per_step: STEP_SECONDS = 0.01,
    max_steps: MAX_STEPS = None,
    json_out: JSON_OUT = False,
    transport: TRANSPORT = "inprocess",
    hosts: HOSTS = 2,
    run_id: RUN_ID = None,
    connect: CONNECT = None,
    key_file: KEY_FILE = None,
) -> None:
    """REVERSE-DIRECTION, live: the robot goes back the way it came."""
    _send("reverse", scenario, after, every, times, seconds_per_step, max_steps, json_out,
          transport, hosts, run_id, connect, key_file)  # fmt: skip


@app.command("turn")
def turn(
    side: Annotated[str, typer.Argument(help="left or right")],
    scenario: SCENARIO = None,
    after: AFTER = 1.0,
    seconds_per_step: STEP_SECONDS = 0.01,
    max_steps: MAX_STEPS = None,
    json_out: JSON_OUT = False,
    transport: TRANSPORT = "inprocess",
    hosts: HOSTS = 2,
    run_id: RUN_ID = None,
    connect: CONNECT = None,
    key_file: KEY_FILE = None,
) -> None:
    """CHANGE-DIRECTION, live: the robot (up to five tunnels wide and five high, or a line of
    eight; a box a x 2 x 2 to the cube of side 10) turns left or right."""
    if side not in ("left", "right"):
        fail(f"turn {side}: choose left or right")
    _send(f"turn-{side}", scenario, after, 1.0, 1, seconds_per_step, max_steps, json_out,
          transport, hosts, run_id, connect, key_file)  # fmt: skip


def _send(
    request: str,
    scenario: Path | None,
    after: float,
    every: float,
    times: int,
    seconds_per_step: float,
    max_steps: int | None,
    json_out: bool,
    transport: str,
    hosts: int,
    run_id: str | None,
    connect: list[str] | None,
    key_file: Path | None,
) -> None:
    """One request, ``times`` times: to a running authority (``run_id``), or with a
    wall-clock run of the scenario started here, in-process or over Zenoh."""
    if transport not in ("inprocess", "zenoh"):
        fail(f"--transport: choose inprocess or zenoh, not {transport!r}")
    if run_id is not None:
        if scenario is not None:
            fail("--run-id sends to a running authority: give no scenario")
        _to_running(request, run_id, connect, key_file, after, every, times)
    elif transport == "zenoh":
        _live_zenoh(
            request, scenario, hosts, after, every, times, seconds_per_step, max_steps, json_out
        )
    else:
        _live(request, scenario, after, every, times, seconds_per_step, max_steps, json_out)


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
    _check_times(after, every, times)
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


def _check_times(after: float, every: float, times: int) -> None:
    if after < 0 or every <= 0:
        fail("--after must be >= 0 and --every > 0 (seconds)")
    if times < 1:
        fail("--times must be at least 1")


def _to_running(
    request: str,
    run_id: str,
    connect: list[str] | None,
    key_file: Path | None,
    after: float,
    every: float,
    times: int,
) -> None:
    """Send the request to the authority of a running run over Zenoh, and exit."""
    from robomotion_actors.services.remote import RequestSender
    from robomotion_actors.transport.zenoh import FabricError, read_key, session_config

    _check_times(after, every, times)
    if not connect:
        fail("--run-id needs --connect ENDPOINT (the authority's, or a router's)")
    if "/" in run_id or "*" in run_id or "$" in run_id:
        fail(f"run id {run_id!r}: no '/', '*' or '$' allowed")
    try:
        key = read_key(str(key_file) if key_file else None)
        conf = session_config(listen=["tcp/127.0.0.1:0"], connect=connect)
        sender = RequestSender(conf, run_id, key, request, after=after, every=every, times=times)
        sender.send_all()
    except FabricError as e:
        fail(str(e))
    except KeyboardInterrupt:
        fail("interrupted", 130)
    for t in sender.sent:
        typer.echo(f"{request}: sent to the authority of run {run_id} at {t:.2f} s")


def _live_zenoh(
    request: str,
    path: Path | None,
    hosts: int,
    after: float,
    every: float,
    times: int,
    seconds_per_step: float,
    max_steps: int | None,
    json_out: bool,
) -> None:
    """The wall-clock run over Zenoh (authority and hosts as local processes), with the
    request sent live from a Zenoh session of this process."""
    import secrets
    import tempfile

    from robomotion_actors.services.authority import host_name
    from robomotion_actors.services.launcher import free_port, zenoh_outcome
    from robomotion_actors.services.remote import RequestSender
    from robomotion_actors.transport.zenoh import FabricError, read_key, session_config

    _check_times(after, every, times)
    s = scenario_or_default(path)
    with tempfile.TemporaryDirectory(prefix="robomotion-control-") as tmp:
        key_path = Path(tmp) / "key"
        key_path.write_text(secrets.token_hex(32))
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        z = s.zenoh
        changes: dict[str, Any] = {
            "run.model": "wallclock",
            "runtime.seconds_per_step": seconds_per_step,
            "zenoh.run_id": z.run_id or "control" + secrets.token_hex(6),
            "zenoh.listen": z.listen or [endpoint],
            "zenoh.key_file": z.key_file or str(key_path),
        }
        if max_steps is not None:
            changes["run.max_steps"] = max_steps
        try:
            s = s.override(changes, source="command-line options")
        except ScenarioError as e:
            fail(str(e))
        zz = s.zenoh
        sender = None
        try:
            key = read_key(zz.key_file)
            conf = session_config(
                listen=["tcp/127.0.0.1:0"], connect=zz.connect or zz.listen, mode=zz.mode
            )
            sender = RequestSender(
                conf, zz.run_id, key, request, after=after, every=every, times=times,
                join_timeout=zz.join_timeout + 10,
                wait_for=tuple(host_name(i) for i in range(hosts)),
            )  # fmt: skip
            sender.start()
            outcome = zenoh_outcome(s, hosts)
        except FabricError as e:
            fail(str(e), FAILED)
        except KeyboardInterrupt:
            fail("interrupted; no results written", 130)
        finally:
            if sender is not None:
                sender.stop()
    if sender.error:
        fail(sender.error, FAILED)
    metrics = {"scenario": s.name, **outcome.metrics, "zenoh": outcome.fabric}  # type: ignore[attr-defined]
    ok = metrics["violations"] == 0 and not metrics["deadlock"]
    if json_out:
        typer.echo(one_line_json(metrics))
    else:
        _summary(s, metrics, ok)
    if not ok:
        raise typer.Exit(FAILED)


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
