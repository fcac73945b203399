"""``robomotion serve authority|host|router``: the processes of a multi-host run
over Eclipse Zenoh (``robomotion run --transport zenoh --hosts N`` starts them
on one machine).  The run's secret key comes from ``--key-file`` or the
environment variable ``ROBOMOTION_ZENOH_KEY`` (hex); it is never printed."""

from __future__ import annotations

import asyncio
import json
import signal
from pathlib import Path
from typing import Annotated, Any

import typer

from robomotion_actors.runs.scenario import Scenario, ScenarioError, load_scenario
from robomotion_actors.transport.zenoh import FabricError

from .common import fail, one_line_json, write_json_atomically

FABRIC = 3  # exit status when the fabric fails (a process died, did not join, ...)
LISTED = 10

app = typer.Typer(
    help="The processes of a multi-host run over Eclipse Zenoh.", no_args_is_help=True
)

RunId = Annotated[str | None, typer.Option(help="Run id; key expressions sit under it.")]
Mode = Annotated[str | None, typer.Option(help="Zenoh mode: peer or client.")]
Listen = Annotated[list[str] | None, typer.Option(help="Endpoint to listen on (repeat).")]
Connect = Annotated[list[str] | None, typer.Option(help="Endpoint to connect to (repeat).")]
ConfigFile = Annotated[Path | None, typer.Option("--config", help="Zenoh JSON5 config file.")]
KeyFile = Annotated[Path | None, typer.Option(help="File holding the run's secret key.")]
JoinTimeout = Annotated[float | None, typer.Option(help="Seconds to wait for the others.")]


def _terminate_as_interrupt() -> None:
    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _load(path: Path) -> Scenario:
    try:
        if path.suffix == ".json":
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError) as e:
                fail(f"{path}: cannot read the scenario: {e}")
            return Scenario.from_dict(data, str(path))
        return load_scenario(path)
    except ScenarioError as e:
        fail(str(e))


def _node(s_zenoh: Any, name: str, run_id, mode, listen, connect, config, key_file, n_hosts):
    from robomotion_actors.services.authority import describe
    from robomotion_actors.services.fabric import Node
    from robomotion_actors.transport.zenoh import read_key, session_config

    run = run_id or (s_zenoh.run_id if s_zenoh else None)
    if not run:
        fail("no run id: give --run-id (or zenoh.run_id in the scenario)")
    if "/" in run or "*" in run or "$" in run:
        fail(f"run id {run!r}: no '/', '*' or '$' allowed")
    key = read_key(str(key_file) if key_file else (s_zenoh.key_file if s_zenoh else None))
    conf = session_config(
        mode=mode or (s_zenoh.mode if s_zenoh else "peer"),
        listen=listen or (s_zenoh.listen if s_zenoh else None) or ["tcp/127.0.0.1:0"],
        connect=connect or (s_zenoh.connect if s_zenoh else None) or [],
        config_file=str(config) if config else (s_zenoh.config if s_zenoh else None),
    )
    return Node(conf, run, name, key, describe(n_hosts))


@app.command("authority")
def authority(
    scenario: Annotated[Path, typer.Argument(help="Scenario file (TOML, or JSON).")],
    hosts: Annotated[int, typer.Option(min=1, help="Number of actor hosts.")] = 1,
    run_id: RunId = None,
    mode: Mode = None,
    listen: Listen = None,
    connect: Connect = None,
    config: ConfigFile = None,
    key_file: KeyFile = None,
    join_timeout: JoinTimeout = None,
    trace: Annotated[Path | None, typer.Option(help="Write the trace here.")] = None,
    result: Annotated[Path | None, typer.Option(help="Write the result (JSON) here.")] = None,
) -> None:
    """Own the world, the authority, the monitors, the trace and the metrics; drive
    the rounds of HOSTS hosts.  Exit 0 if the run reached its goal cleanly."""
    from robomotion_actors.services.authority import serve_authority

    _terminate_as_interrupt()
    s = _load(scenario)
    trace_path = str(trace) if trace else s.output.trace
    node = None
    try:
        node = _node(s.zenoh, "authority", run_id, mode, listen, connect, config, key_file, hosts)
        timeout = join_timeout if join_timeout is not None else s.zenoh.join_timeout
        outcome, fabric = asyncio.run(
            serve_authority(s, node, hosts, trace_path=trace_path, join_timeout=timeout)
        )
    except FabricError as e:
        fail(str(e), FABRIC)
    except KeyboardInterrupt:
        fail("interrupted", 130)
    except OSError as e:
        fail(f"{e.filename or 'output'}: {e.strerror or e}")
    finally:
        if node is not None:
            node.close()
    doc = {
        "metrics": outcome.metrics,
        "violations": [list(v) for v in outcome.violations[:LISTED]],
        "violations_total": len(outcome.violations),
        "deadlock": outcome.deadlock,
        "zenoh": fabric,
    }
    if result is not None:
        write_json_atomically(result, doc)
    else:
        typer.echo(one_line_json(doc))
    refused = fabric.get("live_control_requests", {}).get("refused", [])
    if refused:  # said where the one running it sees it, not only in the result
        typer.echo(f"robomotion: {len(refused)} live request(s) not taken: {refused[0]}", err=True)
    from robomotion_actors.runs.sim import succeeded

    if not succeeded(outcome.metrics):  # the rule of robomotion run (a baseline's too)
        raise typer.Exit(1)


@app.command("host")
def host(
    shard: Annotated[str, typer.Option(help="This host's share: I/N (I from 1 to N).")],
    run_id: RunId = None,
    mode: Mode = None,
    listen: Listen = None,
    connect: Connect = None,
    config: ConfigFile = None,
    key_file: KeyFile = None,
    join_timeout: JoinTimeout = None,
) -> None:
    """Run share I of N of the modules, following the authority's rounds."""
    from robomotion_actors.services.host import Host

    i, sep, n = shard.partition("/")
    if not (sep and i.isdigit() and n.isdigit() and 1 <= int(i) <= int(n)):
        fail(f"--shard: must be I/N with 1 <= I <= N, got {shard!r}")
    _terminate_as_interrupt()
    node = None
    try:
        node = _node(None, f"h{i}", run_id, mode, listen, connect, config, key_file, int(n))
        Host(node, int(i) - 1, int(n), join_timeout or 10.0).serve()
    except FabricError as e:
        fail(str(e), FABRIC)
    except KeyboardInterrupt:
        fail("interrupted", 130)
    finally:
        if node is not None:
            node.close()


@app.command("router")
def router(
    listen: Listen = None,
    config: ConfigFile = None,
) -> None:
    """A Zenoh router (router mode, from Python) for machines that do not see each
    other: the authority and the hosts connect to it.  Runs until Ctrl-C."""
    from robomotion_actors.services.router import serve_router

    _terminate_as_interrupt()
    try:
        serve_router(listen or ["tcp/127.0.0.1:7447"], config_file=str(config) if config else None)
    except FabricError as e:
        fail(str(e), FABRIC)
    except KeyboardInterrupt:
        pass
