"""``robomotion bench zenoh``: the fabric's figures, measured, never asserted.

- throughput: actor messages per second from one process to another, in sealed
  ``MAIL`` frames of ``encode_batch`` batches (encoded, sealed, put, received,
  MAC-checked and validated message by message), for a few batch sizes;
- round latency: a ``GO`` to a peer process and its ``REQ`` back (median, p99);
- the cube of side ``s`` (synchronous) over 2 host processes against in-process,
  with the wall-time ratio, and a larger cube over 2 hosts with each process's
  peak memory.

Each process's peak memory is its own high-water mark (``VmHWM``): the in-process
run, too, runs in a fresh process of its own, so no figure carries the memory of
the process that started it.  The peer process and the in-process run are this
module run as a script (``python -m robomotion_actors.services.bench echo|send|
inprocess ...``), stopped on every path.
"""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import subprocess
import sys
import time
from typing import Any

from ..runs.scenario import Scenario
from ..transport.zenoh import (
    GO,
    KEY_ENV,
    MAIL,
    REQ,
    STOP,
    FabricError,
    pack_mail,
    read_key,
    session_config,
)
from .fabric import Node
from .launcher import free_port, run_local

PEER = "peer"
ME = "bench"


def _letters(batch: int) -> list:
    # (sent, src, stamp, dest, face, envelope, due): a TELL with a 3-int body
    return [(1, i, 0, i + 1, i % 6, (0, 17, 0, (i, 2, 3)), 2) for i in range(batch)]


def _peer(endpoint: str, run: str, mode: str, count: int, batch: int) -> None:
    """The other process: ``send`` mail frames, or ``echo`` each GO back as a REQ."""
    node = Node(session_config(listen=["tcp/127.0.0.1:0"], connect=[endpoint]), run, PEER,
                read_key())  # fmt: skip
    try:
        while not node.reachable([ME]):
            time.sleep(0.002)
        node.watch(ME)
        node.send(ME, REQ, (0,))  # here
        if mode == "send":
            letters = _letters(batch)
            for k in range(count // batch):
                node.send(ME, MAIL, (k, pack_mail(letters)))
        while True:
            sender, kind, payload = node.recv()  # type: ignore[misc]
            if kind == STOP:
                return
            if kind == GO:
                node.send(ME, REQ, (payload[0], (), (), {}))
    finally:
        node.close()


def _spawn(endpoint: str, run: str, mode: str, count: int, batch: int) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "robomotion_actors.services.bench", mode, endpoint, run,
           str(count), str(batch)]  # fmt: skip
    return subprocess.Popen(cmd, env=dict(os.environ), stdin=subprocess.DEVNULL)


def _stop(p: subprocess.Popen, node: Node | None) -> None:
    if node is not None and p.poll() is None:
        try:
            node.send(PEER, STOP, (0,))
        except Exception:
            pass
    try:
        p.wait(timeout=5)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def fabric_bench(
    batches: tuple[int, ...] = (1, 16, 64, 128), messages: int = 1_000_000, rounds: int = 2000
) -> dict[str, Any]:
    """Messages per second between two processes per batch size; round latency."""
    from ..transport.zenoh import unpack_mail

    os.environ.setdefault(KEY_ENV, secrets.token_hex(32))
    out: dict[str, Any] = {"messages_per_second": {}}
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    for batch in batches:
        count = max(batch, (messages if batch >= 16 else messages // 20) // batch * batch)
        run = "bench" + secrets.token_hex(4)
        node = Node(session_config(listen=[endpoint]), run, ME, read_key())
        p = _spawn(endpoint, run, "send", count, batch)
        try:
            node.watch(PEER)
            node.recv()  # the peer is here
            got = 0
            t0 = None
            while got < count:
                sender, kind, payload = node.recv()  # type: ignore[misc]
                if kind != MAIL:
                    continue
                got += len(unpack_mail(payload[1], 1 << 30))
                if t0 is None:  # timed from the first frame in
                    t0 = time.perf_counter()
            elapsed = time.perf_counter() - t0  # type: ignore[operator]
            out["messages_per_second"][str(batch)] = (count - batch) / elapsed if elapsed else 0.0
            if batch == batches[-1]:
                lat = []
                for k in range(rounds):
                    t = time.perf_counter()
                    node.send(PEER, GO, (k, (), True))
                    while True:
                        frame = node.recv()
                        if frame is not None and frame[1] == REQ and frame[2][0] == k:
                            break
                    lat.append(time.perf_counter() - t)
                lat.sort()
                out["round_latency_ms"] = {
                    "median": lat[len(lat) // 2] * 1e3,
                    "p99": lat[int(len(lat) * 0.99)] * 1e3,
                    "rounds": rounds,
                }
        finally:
            _stop(p, node)
            node.close()
    return out


def _cube(size: int, monitor_every: int) -> Scenario:
    return Scenario.default().override(
        {"world.size": size, "run.model": "synchronous", "run.monitor_every": monitor_every}
    )


def in_process_run(size: int, monitor_every: int) -> dict[str, Any]:
    """The synchronous cube in a fresh process of its own: its metrics, its peak."""
    cmd = [sys.executable, "-m", "robomotion_actors.services.bench", "inprocess", str(size),
           str(monitor_every)]  # fmt: skip
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    if p.returncode != 0:
        raise FabricError(f"the in-process run failed: {p.stderr.strip()[-300:]}")
    doc = json.loads(p.stdout)
    doc["command_seconds"] = time.perf_counter() - t
    return doc


def cube_over_hosts(size: int, hosts: int, monitor_every: int) -> dict[str, Any]:
    """The synchronous cube in-process and over ``hosts`` host processes."""
    s = _cube(size, monitor_every)
    inproc = in_process_run(size, monitor_every)
    t = time.perf_counter()
    doc = run_local(s, hosts)
    zenoh_wall = time.perf_counter() - t
    m, z = doc["metrics"], doc["zenoh"]
    rounds = m["wall_seconds"] - z["join_seconds"]
    return {
        "size": size,
        "hosts": hosts,
        "steps": m["steps"],
        "same_steps_and_moves": (m["steps"], m["actuations"])
        == (inproc["steps"], inproc["actuations"]),
        "in_process_run_seconds": inproc["wall_seconds"],
        "zenoh_run_seconds": m["wall_seconds"],
        "wall_ratio": m["wall_seconds"] / inproc["wall_seconds"],
        # the hosts' start-up (a fresh interpreter, a session, the layout) left out:
        "zenoh_join_seconds": z["join_seconds"],
        "zenoh_rounds_seconds": rounds,
        "rounds_ratio": rounds / inproc["wall_seconds"],
        "in_process_command_seconds": inproc["command_seconds"],
        "zenoh_command_seconds": zenoh_wall,
        "round_ms_median": z["round_seconds_median"] * 1e3,
        "round_ms_p99": z["round_seconds_p99"] * 1e3,
        "in_process_peak_rss_bytes": inproc["peak_rss_bytes"],
        "authority_peak_rss_bytes": z["authority_peak_rss_bytes"],
        "host_peak_rss_bytes": z["host_peak_rss_bytes"],
    }


def large_over_hosts(size: int, hosts: int, monitor_every: int) -> dict[str, Any]:
    """A large cube over ``hosts`` hosts: does it complete, and at what memory?"""
    s = _cube(size, monitor_every)
    t = time.perf_counter()
    doc = run_local(s, hosts)
    m, z = doc["metrics"], doc["zenoh"]
    return {
        "size": size,
        "modules": m["modules"],
        "hosts": hosts,
        "reached": m["reached"],
        "violations": m["violations"],
        "steps": m["steps"],
        "run_seconds": m["wall_seconds"],
        "join_seconds": z["join_seconds"],
        "command_seconds": time.perf_counter() - t,
        "round_ms_median": z["round_seconds_median"] * 1e3,
        "authority_peak_rss_bytes": z["authority_peak_rss_bytes"],
        "host_peak_rss_bytes": z["host_peak_rss_bytes"],
    }


def _in_process(size: int, monitor_every: int) -> None:
    """(The child of :func:`in_process_run`) run the cube, print its figures."""
    from ..runs.sim import peak_rss_bytes

    m = asyncio.run(_cube(size, monitor_every).to_simulation().run()).metrics
    keys = ("steps", "actuations", "wall_seconds", "reached", "violations")
    print(json.dumps({**{k: m[k] for k in keys}, "peak_rss_bytes": peak_rss_bytes()}))


if __name__ == "__main__":  # the peer process of fabric_bench, or the in-process run
    try:
        if sys.argv[1] == "inprocess":
            _in_process(int(sys.argv[2]), int(sys.argv[3]))
        else:
            mode, endpoint, run, count, batch = sys.argv[1:6]
            _peer(endpoint, run, mode, int(count), int(batch))
    except KeyboardInterrupt:
        sys.exit(130)
