"""Multi-host runs over Eclipse Zenoh: the authority and the hosts as processes on
loopback.

Every test here bounds its waits (subprocess timeouts), uses free ports and a
run id of its own, and checks from ``/proc`` that no process of its run is left,
killing any it finds (and failing) so that nothing outlives the test.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import pytest

from robomotion_actors.services.launcher import free_port
from robomotion_actors.transport.zenoh import (
    GO,
    KEY_ENV,
    MAIL,
    REQ,
    FrameError,
    HostTransport,
    Sealer,
    alive_key,
    key,
    session_config,
)

ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "cli.app"]
RUN_TIMEOUT = 60  # seconds: any single Zenoh run in these tests


# -- processes: find, reap, prove nothing is left ------------------------------------------------


def processes_of(run_id: str) -> list[int]:
    """Pids of the live processes whose command line names ``run_id``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if run_id.encode() in cmd and state != "Z":
            pids.append(int(entry.name))
    return pids


def assert_nothing_left(run_id: str, wait: float = 3.0) -> None:
    """No process of the run is alive (after up to ``wait`` s); kill any that is."""
    deadline = time.monotonic() + wait
    while processes_of(run_id) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = processes_of(run_id)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, f"processes left behind: {left}"


def scenario_file(tmp_path: Path, run_id: str, *, size: int = 6, extra: str = "") -> Path:
    p = tmp_path / "scenario.toml"
    p.write_text(
        f"""
name = "zenoh-test"
[world]
size = {size}
[run]
model = "synchronous"
seed = 3
[faults]
drop = 0.2
duplicate = 0.1
[zenoh]
run_id = "{run_id}"
join_timeout = 10.0
{extra}
"""
    )
    return p


def new_run_id() -> str:
    return "t" + secrets.token_hex(6)


def trace_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_cli(args: list[str], run_id: str, **kw) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(
            [*CLI, *args], capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT, **kw
        )
    finally:
        assert_nothing_left(run_id)


# -- the trace: the in-process one, for any number of hosts ------------------------------------


@pytest.fixture(scope="module")
def in_process_trace(tmp_path_factory) -> str:
    tmp = tmp_path_factory.mktemp("inprocess")
    s = scenario_file(tmp, "unused")
    r = subprocess.run(
        [*CLI, "run", str(s), "--trace", str(tmp / "t.jsonl"), "--json"],
        capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return trace_hash(tmp / "t.jsonl")


@pytest.mark.slow
@pytest.mark.parametrize("hosts", [1, 2, 3])
def test_a_synchronous_run_over_zenoh_gives_the_in_process_trace(tmp_path, hosts, in_process_trace):
    """The s = 6 cube with drop 0.2 and duplicate 0.1 over 1, 2 and 3 host processes
    writes the in-process synchronous trace byte for byte, prints the same --json
    object (plus the fabric's figures), and leaves no process behind."""
    run_id = new_run_id()
    s = scenario_file(tmp_path, run_id)
    trace = tmp_path / "t.jsonl"
    r = run_cli(
        ["run", str(s), "--transport", "zenoh", "--hosts", str(hosts), "--trace", str(trace),
         "--json"], run_id,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["reached"] and result["violations"] == 0
    assert result["zenoh"]["hosts"] == hosts
    assert len(result["zenoh"]["host_peak_rss_bytes"]) == hosts
    assert sum(result["zenoh"]["frames_rejected"].values()) == 0
    assert trace_hash(trace) == in_process_trace


def test_a_waterflow_run_over_zenoh_gives_the_in_process_trace(tmp_path):
    """The hosts build the scenario's algorithm (here the Waterflow baseline), not
    Robomotion's roles: 2 hosts write the in-process synchronous trace."""
    run_id = new_run_id()
    s = scenario_file(tmp_path, run_id, size=4)
    s.write_text('algorithm = "waterflow"\n' + s.read_text())
    inproc = tmp_path / "in.jsonl"
    r = subprocess.run([*CLI, "run", str(s), "--trace", str(inproc), "--json"],
                       capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT)  # fmt: skip
    over = tmp_path / "z.jsonl"
    z = run_cli(["run", str(s), "--transport", "zenoh", "--hosts", "2", "--trace", str(over),
                 "--json"], run_id)  # fmt: skip
    assert z.returncode == r.returncode, z.stderr
    assert trace_hash(over) == trace_hash(inproc)


def test_a_zenoh_run_refuses_a_model_it_cannot_reproduce(tmp_path):
    """--transport zenoh with the serial model is a one-line error, and starts nothing."""
    run_id = new_run_id()
    s = scenario_file(tmp_path, run_id)
    r = run_cli(["run", str(s), "--model", "serial", "--transport", "zenoh"], run_id)
    assert r.returncode != 0
    assert r.stderr.strip().count("\n") == 0
    assert r.stderr.startswith("robomotion: ") and "synchronous" in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("hosts", [2, 3])
def test_controller_requests_over_zenoh_give_the_in_process_trace(tmp_path, hosts):
    """[[control]] over --transport zenoh: two REVERSE-DIRECTION requests, a first
    broadcast reaching 40% of the modules and controller copies lost with probability
    0.3 (on top of the message faults), over 2 and 3 hosts, write the in-process
    synchronous trace byte for byte, with the same requests, sent and acknowledged at
    the same steps, and the same controller counters."""
    run_id = new_run_id()
    s = scenario_file(tmp_path, run_id)
    text = s.read_text().replace("[faults]\n", "[faults]\ncontroller_drop = 0.3\n")
    text = "[controller]\nreach = 0.4\n" + text.replace('name = "zenoh-test"\n', "")
    text = 'name = "zenoh-test"\n' + text
    text += (
        '\n[[control]]\nrequest = "reverse"\nat = 8\n[[control]]\nrequest = "reverse"\nat = 30\n'
    )
    s.write_text(text)
    inproc = tmp_path / "in.jsonl"
    r = subprocess.run([*CLI, "run", str(s), "--trace", str(inproc), "--json"],
                       capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT)  # fmt: skip
    assert r.returncode == 0, r.stderr
    over = tmp_path / "z.jsonl"
    z = run_cli(["run", str(s), "--transport", "zenoh", "--hosts", str(hosts), "--trace",
                 str(over), "--json"], run_id)  # fmt: skip
    assert z.returncode == 0, z.stderr
    a, b = json.loads(r.stdout), json.loads(z.stdout)
    assert [c["count"] for c in a["control"]] == [1, 2]
    assert all(c["acknowledged"] is not None for c in a["control"])
    assert b["control"] == a["control"]
    assert a["controller_dropped"] > 0 and a["controller_delivered"] > 0
    for k in ("controller_delivered", "controller_dropped", "messages_sent", "turns"):
        assert b[k] == a[k], k
    assert trace_hash(over) == trace_hash(inproc)


def turn_scenario(tmp_path: Path, run_id: str, model: str, *, first: int, then: int,
                  at_distance: float | None = None, extra: str = "") -> Path:  # fmt: skip
    """A box one tunnel wide on an L-shaped route: ``first`` units along +x, then
    ``then`` along +y (turned by [[control]] at ``at_distance``, or live)."""
    control = (f'[[control]]\nrequest = "turn-left"\nat_distance = {at_distance}\n'
               if at_distance is not None else "")  # fmt: skip
    s = tmp_path / "turn.toml"
    s.write_text(
        f"""name = "zenoh-turn"
[world]
shape = "box"
sides = [8, 2, 2]
[run]
model = "{model}"
seed = 3
max_steps = 3000
{extra}[zenoh]
run_id = "{run_id}"
join_timeout = 10.0
[[route]]
direction = "+x"
length = {first}
[[route]]
direction = "+y"
length = {then}
{control}"""
    )
    return s


def test_a_turn_over_zenoh_gives_the_in_process_trace(tmp_path):
    """CHANGE-DIRECTION over --transport zenoh: a box one tunnel wide on an L-shaped route
    (+x 3, turn left, +y 4) with drop 0.2 and duplicate 0.1 writes the in-process
    synchronous trace byte for byte over 2 hosts, both legs done at the same steps."""
    run_id = new_run_id()
    s = turn_scenario(tmp_path, run_id, "synchronous", first=3, then=4, at_distance=2,
                      extra="[faults]\ndrop = 0.2\nduplicate = 0.1\n")  # fmt: skip
    inproc = tmp_path / "in.jsonl"
    r = subprocess.run([*CLI, "run", str(s), "--trace", str(inproc), "--json"],
                       capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT)  # fmt: skip
    assert r.returncode == 0, r.stderr
    over = tmp_path / "z.jsonl"
    z = run_cli(["run", str(s), "--transport", "zenoh", "--hosts", "2", "--trace", str(over),
                 "--json"], run_id)  # fmt: skip
    assert z.returncode == 0, z.stderr
    a, b = json.loads(r.stdout), json.loads(z.stdout)
    assert a["reached"] and [leg["done_at"] is not None for leg in a["route"]] == [True, True]
    assert b["route"] == a["route"] and b["control"] == a["control"]
    assert trace_hash(over) == trace_hash(inproc)


def test_faults_that_heal_mid_run_over_zenoh_give_the_in_process_trace(tmp_path):
    """run.heal_at over --transport zenoh: the faults stop at the end of step 25 on
    the authority and on every host, and 2 hosts write the in-process trace."""
    run_id = new_run_id()
    s = scenario_file(tmp_path, run_id)
    s.write_text(s.read_text().replace("seed = 3\n", "seed = 3\nheal_at = 25\n"))
    s.write_text(
        s.read_text().replace(
            "duplicate = 0.1\n", "duplicate = 0.1\nmove_delay_max = 3\nskip_turn = 0.1\n"
        )
    )
    inproc = tmp_path / "in.jsonl"
    r = subprocess.run([*CLI, "run", str(s), "--trace", str(inproc), "--json"],
                       capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT)  # fmt: skip
    assert r.returncode == 0, r.stderr
    over = tmp_path / "z.jsonl"
    z = run_cli(["run", str(s), "--transport", "zenoh", "--hosts", "2", "--trace", str(over),
                 "--json"], run_id)  # fmt: skip
    assert z.returncode == 0, z.stderr
    assert trace_hash(over) == trace_hash(inproc)


# -- the fabric's own faults -----------------------------------------------------------------


def start_services(tmp_path: Path, run_id: str, hosts: int, *, size: int, late: float = 0.0,
                   start_hosts: int | None = None, join_timeout: float = 10.0,
                   scenario: Path | None = None):  # fmt: skip
    """The authority and the hosts as children of the test (so their exit codes can
    be read); returns (endpoint, key hex, processes by name)."""
    s = scenario or scenario_file(tmp_path, run_id, size=size)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    secret = secrets.token_hex(32)
    env = {**os.environ, KEY_ENV: secret}
    common = ["--run-id", run_id, "--join-timeout", str(join_timeout)]
    procs = {
        "authority": subprocess.Popen(
            [*CLI, "serve", "authority", str(s), "--hosts", str(hosts), "--listen", endpoint,
             "--result", str(tmp_path / "result.json"), "--trace", str(tmp_path / "t.jsonl"),
             *common],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
    }  # fmt: skip
    for i in range(start_hosts if start_hosts is not None else hosts):
        if late and i == hosts - 1:
            time.sleep(late)
        procs[f"h{i + 1}"] = start_host(endpoint, secret, run_id, i, hosts, join_timeout)
    return endpoint, secret, procs


def start_host(endpoint: str, secret: str, run_id: str, i: int, hosts: int,
               join_timeout: float = 10.0) -> subprocess.Popen:  # fmt: skip
    """Host ``i`` (0-based) of ``hosts`` as a child of the test."""
    return subprocess.Popen(
        [*CLI, "serve", "host", "--shard", f"{i + 1}/{hosts}", "--connect", endpoint,
         "--listen", "tcp/127.0.0.1:0", "--run-id", run_id, "--join-timeout", str(join_timeout)],
        cwd=ROOT, env={**os.environ, KEY_ENV: secret}, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def reap(procs: dict, run_id: str, timeout: float = RUN_TIMEOUT) -> dict[str, tuple[int, str]]:
    """Wait for every process (killing the rest at the timeout): name -> (code, stderr)."""
    out = {}
    deadline = time.monotonic() + timeout
    try:
        for name, p in procs.items():
            try:
                _, err = p.communicate(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                _, err = p.communicate()
            out[name] = (p.returncode, err)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        assert_nothing_left(run_id)
    return out


def wait_for_round(endpoint: str, run_id: str, secret: bytes, k: int, seconds: float = 20) -> None:
    """Until the authority sends host 1 the decisions of round ``k`` (seen from a
    session of the test's own, subscribed to host 1's inbox): the run is under way."""
    import zenoh

    session = zenoh.open(session_config(listen=["tcp/127.0.0.1:0"], connect=[endpoint]))
    try:
        sub = session.declare_subscriber(key(run_id, "h1"), zenoh.handlers.FifoChannel(1 << 16))
        spy = Sealer(secret, run_id, "spy")
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.005)
                continue
            try:
                sender, kind, payload = spy.open(sample.payload.to_bytes())
            except FrameError:
                continue
            if sender == "authority" and kind == GO and payload[0] >= k:
                sub.undeclare()
                return
        raise AssertionError(f"round {k} never came")
    finally:
        session.close()


@pytest.mark.parametrize("victim", ["h2", "authority"])
def test_a_killed_process_ends_the_run_within_a_second_and_every_process_exits_non_zero(
    tmp_path, victim
):
    """SIGKILL of a host (or of the authority) mid-run: every other process exits
    non-zero within 1 s, the survivors name the dead one, and nothing is left."""
    run_id = new_run_id()
    endpoint, secret, procs = start_services(tmp_path, run_id, 2, size=12)
    wait_for_round(endpoint, run_id, bytes.fromhex(secret), 5)
    assert all(p.poll() is None for p in procs.values()), "the run ended before the kill"
    procs[victim].send_signal(signal.SIGKILL)
    killed_at = time.monotonic()
    others = [n for n in procs if n != victim]
    for n in others:
        try:
            procs[n].wait(timeout=1.0 - (time.monotonic() - killed_at) + 0.05)
        except subprocess.TimeoutExpired:
            pass
    elapsed = time.monotonic() - killed_at
    done = reap(procs, run_id, timeout=5)
    assert elapsed <= 1.05, f"the others took {elapsed:.2f} s"
    for n in others:
        code, err = done[n]
        assert code != 0, n
        lines = [x for x in err.splitlines() if x.strip()]
        assert len(lines) == 1 and lines[0].startswith("robomotion: "), err
    dead = "host 2/2" if victim == "h2" else "the authority"
    assert dead in done["authority" if victim == "h2" else "h1"][1]


def test_the_launcher_stops_everything_and_names_the_host_that_died(tmp_path):
    """robomotion run --transport zenoh: a host SIGKILLed mid-run ends the run with one
    line naming it, a non-zero exit, and no process left."""
    run_id = new_run_id()
    port = free_port()
    (tmp_path / "key").write_text(secrets.token_hex(32))
    s = scenario_file(
        tmp_path, run_id, size=12,
        extra=f'listen = ["tcp/127.0.0.1:{port}"]\nkey_file = "{tmp_path / "key"}"',
    )  # fmt: skip
    trace = tmp_path / "t.jsonl"
    p = subprocess.Popen(
        [*CLI, "run", str(s), "--transport", "zenoh", "--hosts", "2", "--trace", str(trace)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        secret = hashlib.sha256((tmp_path / "key").read_bytes().strip()).digest()
        wait_for_round(f"tcp/127.0.0.1:{port}", run_id, secret, 5)
        hosts = [pid for pid in processes_of(run_id) if b"--shard\x002/2" in _cmdline(pid)]
        assert len(hosts) == 1, "host 2 not found"
        os.kill(hosts[0], signal.SIGKILL)
        _, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
        assert_nothing_left(run_id)
    assert p.returncode != 0
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("robomotion: host 2/2") and "SIGKILL" in lines[0]
    assert not trace.exists()  # no half-written trace under its name


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def test_a_late_host_is_waited_for_and_one_that_never_comes_is_named(tmp_path):
    """A host that joins 1.5 s late is waited for (the run completes); with a join
    timeout of 1 s and a host that never starts, the authority names it and exits
    non-zero, and the host that did come exits non-zero too."""
    run_id = new_run_id()
    _, _, procs = start_services(tmp_path, run_id, 2, size=4, late=1.5)
    done = reap(procs, run_id)
    assert all(code == 0 for code, _ in done.values()), done

    run_id = new_run_id()
    _, _, procs = start_services(tmp_path, run_id, 2, size=4, start_hosts=1, join_timeout=1.0)
    done = reap(procs, run_id, timeout=15)
    code, err = done["authority"]
    assert code != 0 and "host 2/2 did not join within 1 s" in err
    assert done["h1"][0] != 0


# -- security: frames that must be dropped -------------------------------------------------------


def test_forged_foreign_replayed_and_malformed_frames_are_counted_and_ignored(tmp_path):
    """Frames sent from a separate Zenoh session to a host and to the authority: a
    forged MAC, a frame of another run, a replay of an authority frame, and
    garbage under the right key, are all dropped and counted; the run completes
    with the same trace as an undisturbed one."""
    import zenoh

    run_id = new_run_id()
    endpoint, secret, procs = start_services(tmp_path, run_id, 2, size=8)
    k = bytes.fromhex(secret)
    sent = {"forged": 0, "foreign": 0, "replayed": 0, "malformed": 0}
    session = zenoh.open(session_config(listen=["tcp/127.0.0.1:0"], connect=[endpoint]))
    try:
        pubs = [session.declare_publisher(key(run_id, n)) for n in ("h1", "authority")]
        deadline = time.monotonic() + 10
        while not all(p.matching_status.matching for p in pubs):
            assert time.monotonic() < deadline, "the run's inboxes never appeared"
            time.sleep(0.005)
        wait_for_round(endpoint, run_id, k, 3)  # every process has sent frames by now
        assert all(p.poll() is None for p in procs.values()), "the run ended too soon"
        wrong = Sealer(secrets.token_bytes(32), run_id, "authority")
        other_run = Sealer(k, run_id + "x", "authority")
        for pub, sender in zip(pubs, ("authority", "h1"), strict=True):
            replay = Sealer(k, run_id, sender)  # its seq 1: sent long ago
            for _ in range(3):
                pub.put(wrong.seal(REQ, (1, (), (), {})))
                pub.put(other_run.seal(REQ, (1, (), (), {})))
                pub.put(b"\x01\x02")
                body = b"\xc1not msgpack"
                mac = hashlib.blake2b(body, key=k, digest_size=16).digest()
                pub.put(mac + body)
                sent["forged"] += 1
                sent["foreign"] += 1
                sent["malformed"] += 2
            pub.put(replay.seal(MAIL, (0, (b"", b""))))
            sent["replayed"] += 1
        for pub in pubs:
            pub.undeclare()
    finally:
        session.close()
    done = reap(procs, run_id)
    assert all(code == 0 for code, _ in done.values()), done
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["zenoh"]["frames_rejected"] == sent
    assert doc["metrics"]["reached"] and doc["metrics"]["violations"] == 0
    r = subprocess.run(
        [*CLI, "run", str(tmp_path / "scenario.toml"), "--trace", str(tmp_path / "p.jsonl")],
        capture_output=True, timeout=RUN_TIMEOUT, cwd=ROOT,
    )  # fmt: skip
    assert r.returncode == 0
    assert trace_hash(tmp_path / "t.jsonl") == trace_hash(tmp_path / "p.jsonl")


def test_a_sealed_frame_opens_only_under_its_key_run_and_sequence():
    """The frame codec alone: a round trip; the wrong key, another run, a replay and
    garbage each raise a FrameError of their reason, and are counted."""
    k = secrets.token_bytes(32)
    a, b = Sealer(k, "r1", "authority"), Sealer(k, "r1", "h1")
    frame = a.seal(REQ, (1, (2, 3)))
    assert b.open(frame) == ("authority", REQ, (1, (2, 3)))
    cases = {
        "replayed": frame,
        "forged": Sealer(secrets.token_bytes(32), "r1", "authority").seal(REQ, ()),
        "foreign": Sealer(k, "r2", "authority").seal(REQ, ()),
        "malformed": b"short",
    }
    for reason, data in cases.items():
        with pytest.raises(FrameError) as e:
            b.open(data)
        assert e.value.reason == reason
    body = msgpack.packb(("r1", "authority", 999, 5, None))  # a kind nobody knows
    with pytest.raises(FrameError, match="malformed"):
        b.open(hashlib.blake2b(body, key=k, digest_size=16).digest() + body)
    assert b.rejected == {"malformed": 2, "forged": 1, "foreign": 1, "replayed": 1}
    assert alive_key("r1", "h1") == "robomotion/r1/alive/h1"


def test_a_host_delivers_a_bucket_in_the_canonical_order_whatever_the_arrival_order():
    """Letters from other hosts arrive in any order; a bucket is delivered by (round
    sent, sender), each sender's letters in its own order, local ones included."""
    t = HostTransport(bytes([0, 0, 1, 1]), 0, 2)
    got = []
    t.bind(lambda src, stamp, dest, face, env: got.append((src, env[1])))
    t.now = 4
    t.send(1, 0, 0, 2, (0, 10, 0, ()), 6)  # local, sent in round 4
    t.receive([(5, 3, 0, 0, 1, (0, 30, 0, ()), 6), (4, 3, 0, 0, 1, (0, 31, 0, ()), 6)])
    t.receive([(4, 2, 0, 1, 1, (0, 20, 0, ()), 6), (4, 2, 0, 1, 1, (0, 21, 0, ()), 6)])
    t.send(0, 0, 1, 3, (0, 1, 0, ()), 6)
    t.release(6)
    assert got == [(0, 1), (1, 10), (2, 20), (2, 21), (3, 31), (3, 30)]
    assert t.in_flight == 0


def test_a_host_runtime_keeps_its_methods_callable_compiled_or_not():
    """No counter the runtime sets on itself hides a method of the host's runtime (in
    pure Python an instance attribute would), and a round over one host takes turns."""
    from robomotion_actors.physics.world import World
    from robomotion_actors.runs.scenario import Scenario
    from robomotion_actors.services.shard import ShardRuntime

    s = Scenario.default().override({"world.size": 4, "run.model": "synchronous"})
    layout = s.world.layout()
    rt = ShardRuntime(
        World(layout.cells),
        layout.roles,
        shard=0,
        n_hosts=1,
        seed=1,
        faults=s.faults.to_faults(),
        convex_transitions=s.convex_transitions,
    )
    rt.transport.post = lambda h, letters: None
    for name in ("start_local", "take_turns", "apply", "message_counters", "counters"):
        assert callable(getattr(rt, name)), name
    rt.start_local()
    assert isinstance(rt.take_turns(1), list)
    assert rt.turns > 0


def test_hosts_split_the_robot_across_its_width_into_whole_tunnels_of_equal_share():
    """Each host gets whole tunnels (a band of y) and as many modules as the others."""
    from robomotion_actors.physics.lattice import unpack
    from robomotion_actors.physics.world import World
    from robomotion_actors.runs.builders import box
    from robomotion_actors.services.shard import shard_of

    for layout, hosts in ((box(6, 6, 6), 3), (box(4, 8, 4), 2), (box(8, 4, 2), 2)):
        pos = World(layout.cells).pos
        host_of = shard_of(pos, hosts)
        counts = [host_of.count(h) for h in range(hosts)]
        assert counts == [layout.n // hosts] * hosts
        tunnel_host: dict = {}
        for mid, c in enumerate(pos):
            _, y, z = unpack(c)
            assert tunnel_host.setdefault((y // 2, z // 2), host_of[mid]) == host_of[mid]
        assert len(set(tunnel_host.values())) == hosts


def test_a_host_holds_only_its_share_of_roles_and_names_a_replica_that_drifted():
    """The other hosts' modules are bare placeholders on a host; a round's decisions are
    applied as the authority made them, and a sum of x that differs ends the run."""
    from robomotion_actors.physics.world import World
    from robomotion_actors.runs.scenario import Scenario
    from robomotion_actors.runtime import SynchronousRuntime
    from robomotion_actors.services.shard import REMOTE, ShardRuntime, recording
    from robomotion_actors.transport.zenoh import FabricError

    s = Scenario.default().override({"world.size": 4, "run.model": "synchronous"})
    layout = s.world.layout()
    full = SynchronousRuntime(World(layout.cells), s.world.layout().roles, seed=1)
    a = recording(full)
    rt = ShardRuntime(World(layout.cells), s.world.layout().roles, shard=1, n_hosts=2, seed=1)
    rt.transport.post = lambda h, letters: None
    local = set(rt.local)
    assert len(local) == layout.n // 2
    assert all((m.role is REMOTE) == (m.id not in local) for m in rt.modules)
    full.start()
    rt.start_local()
    for t in range(1, 8):  # the authority's decisions of each round, replayed on the host
        a.log = []
        full.step()
        rt.take_turns(t)
        rt.apply(t, a.log, full.world.sum_x)
        assert rt.world.pos == full.world.pos
    assert full.authority.granted > 0  # moves were replayed, not only denials
    with pytest.raises(FabricError, match="host 2: replica diverged at step 8"):
        rt.take_turns(8)
        rt.apply(8, [], full.world.sum_x + 1)


def test_ctrl_c_stops_the_launcher_and_every_process_it_started(tmp_path):
    """SIGINT to robomotion run --transport zenoh mid-run: it exits 130 with one line,
    writes no trace, and no process of the run is left."""
    run_id = new_run_id()
    port = free_port()
    (tmp_path / "key").write_text(secrets.token_hex(32))
    s = scenario_file(
        tmp_path, run_id, size=12,
        extra=f'listen = ["tcp/127.0.0.1:{port}"]\nkey_file = "{tmp_path / "key"}"',
    )  # fmt: skip
    trace = tmp_path / "t.jsonl"
    args = ["run", str(s), "--transport", "zenoh", "--hosts", "2", "--trace", str(trace)]
    code, _, err = interrupt_at_round(args, port, tmp_path / "key", run_id, 3)
    assert code == 130
    assert [x for x in err.splitlines() if x.strip()] == [
        "robomotion: interrupted; no results written"
    ]
    assert not trace.exists()


def interrupt_at_round(
    args: list[str], port: int, key_file: Path, run_id: str, k: int
) -> tuple[int, str, str]:
    """Start ``robomotion ARGS`` (a run whose authority listens on ``port``), SIGINT it once
    its round ``k`` is under way, and check that no process of the run is left; its exit
    code, standard output and standard error."""
    p = subprocess.Popen(
        [*CLI, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        secret = hashlib.sha256(key_file.read_bytes().strip()).digest()
        wait_for_round(f"tcp/127.0.0.1:{port}", run_id, secret, k)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=15)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
        assert_nothing_left(run_id)
    return p.returncode, out, err


@pytest.mark.slow
def test_a_wall_clock_run_over_zenoh_reaches_its_goal_legally(tmp_path):
    """The asynchronous model in wall-clock time over 2 hosts: the cube of side 6
    reaches its goal with no violation, and its trace passes robomotion trace verify
    (not reproducible, by nature: only its legality is checked)."""
    run_id = new_run_id()
    s = tmp_path / "wall.toml"
    s.write_text(
        f"""
[world]
size = 6
[run]
model = "wallclock"
seed = 2
[runtime]
seconds_per_step = 0.01
[zenoh]
run_id = "{run_id}"
"""
    )
    trace = tmp_path / "w.jsonl"
    r = run_cli(
        ["run", str(s), "--transport", "zenoh", "--hosts", "2", "--trace", str(trace), "--json"],
        run_id,
    )
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["model"] == "wallclock"
    assert result["reached"] and result["violations"] == 0 and not result["deadlock"]
    # Every move was asked through the question-reply layer: each question judged once
    # at the authority, whose replies the hosts matched (a last few may be in flight).
    q = result["zenoh"]["move_questions"]
    assert 0 < result["moves_granted"] <= q["judged"] <= q["sent_by_hosts"]
    assert q["judged"] - 2 * 216 <= q["replies_matched"] <= q["judged"]
    assert q["answered_again"] <= q["sent_by_hosts"] - q["judged"]
    v = subprocess.run(
        [*CLI, "trace", "verify", str(trace)], capture_output=True, text=True,
        timeout=RUN_TIMEOUT, cwd=ROOT,
    )  # fmt: skip
    assert v.returncode == 0, v.stdout + v.stderr
    assert json.loads(v.stdout)["ok"] is True


def wall_scenario(tmp_path: Path, run_id: str, *, goal: int = 4) -> Path:
    s = tmp_path / "wall.toml"
    s.write_text(
        f"""
[world]
size = 6
[run]
model = "wallclock"
seed = 1
goal = {goal}
max_steps = 3000
[runtime]
seconds_per_step = 0.01
[zenoh]
run_id = "{run_id}"
"""
    )
    return s


def test_robomotion_control_reverses_a_wall_clock_run_over_zenoh_live(tmp_path):
    """control reverse --transport zenoh --hosts 2: the authority and 2 hosts are
    started, two requests are sent live from a Zenoh session of the command's own, and
    the controller beside the authority sends and sees each acknowledged by every
    tunnel; no violation, and no process left."""
    run_id = new_run_id()
    s = wall_scenario(tmp_path, run_id)
    r = run_cli(
        ["control", "reverse", str(s), "--transport", "zenoh", "--hosts", "2", "--after", "0.3",
         "--every", "0.5", "--times", "2", "--json"],
        run_id,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert m["model"] == "wallclock"
    assert [c["count"] for c in m["control"]] == [1, 2]
    assert all(c["acknowledged"] is not None for c in m["control"])
    assert m["zenoh"]["live_control_requests"] == {"queued": 2, "refused": []}
    assert m["violations"] == 0 and not m["deadlock"] and m["controller_delivered"] > 0


def test_robomotion_control_turns_a_wall_clock_run_over_zenoh_live(tmp_path):
    """control turn left --transport zenoh: a box one tunnel wide, on a route of 1 unit
    along +x and then 3 along +y, is turned by a CHANGE-DIRECTION sent live from the
    command's own Zenoh session, and reaches the end of its route with no violation."""
    run_id = new_run_id()
    s = turn_scenario(tmp_path, run_id, "wallclock", first=1, then=3,
                      extra="[runtime]\nseconds_per_step = 0.01\n")  # fmt: skip
    r = run_cli(["control", "turn", "left", str(s), "--transport", "zenoh", "--hosts", "2",
                 "--after", "0.5", "--json"], run_id)  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert [c["request"] for c in m["control"]] == ["turn-left"]
    assert m["control"][0]["acknowledged"] is not None
    assert m["zenoh"]["live_control_requests"] == {"queued": 1, "refused": []}
    assert m["reached"] and [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    assert m["violations"] == 0 and not m["deadlock"]


def test_robomotion_control_sends_to_a_running_authority_by_run_id(tmp_path):
    """Requests sent to a running serve authority (by run id, endpoint and the run's
    key) are queued with its controller and acknowledged; one sealed under another key
    is dropped as forged and changes nothing."""
    run_id = new_run_id()
    s = wall_scenario(tmp_path, run_id, goal=20)
    endpoint, secret, procs = start_services(tmp_path, run_id, 2, size=6, scenario=s)
    try:
        wait_for_round(endpoint, run_id, bytes.fromhex(secret), 5)
        send = [*CLI, "control", "reverse", "--run-id", run_id, "--connect", endpoint,
                "--after", "0"]  # fmt: skip
        wrong = subprocess.run(
            send, capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT,
            env={**os.environ, KEY_ENV: secrets.token_hex(32)},
        )  # fmt: skip
        assert wrong.returncode == 0, wrong.stderr
        ok = subprocess.run(
            [*send, "--times", "2", "--every", "0.3"],
            capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT,
            env={**os.environ, KEY_ENV: secret},
        )  # fmt: skip
        assert ok.returncode == 0, ok.stderr
        assert ok.stdout.startswith(f"reverse: sent to the authority of run {run_id}")
        out = reap(procs, run_id)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        assert_nothing_left(run_id)
    assert out["authority"][0] == 0, out["authority"][1]
    doc = json.loads((tmp_path / "result.json").read_text())
    reqs = doc["metrics"]["control"]
    assert [r["count"] for r in reqs] == [1, 2]
    assert all(r["acknowledged"] is not None for r in reqs)
    assert doc["zenoh"]["live_control_requests"] == {"queued": 2, "refused": []}
    assert doc["zenoh"]["frames_rejected"]["forged"] >= 1
    assert doc["metrics"]["violations"] == 0


def test_the_authority_judges_a_move_question_once_and_answers_its_repeats_alike():
    """Move questions go through the question-reply layer: a repeat (same correlation
    id) gets the remembered reply without a second judgment, a new question of the same
    module is judged anew, and a malformed one or one for another host's module is
    refused as malformed."""
    from protocols.qr import Endpoint
    from robomotion_actors.services.wallclock import AUTHORITY_FACE, MOVE, MoveDesk

    class Judge:  # the authority's judgment, recorded: grant the first, deny the second
        host_of = bytes([0, 0, 1])

        def __init__(self):
            self.calls = []

        def judge(self, mid, view, face, kind, b):
            self.calls.append((mid, view, face, kind, b))
            return len(self.calls) == 1

    judge = Judge()
    desk = MoveDesk(judge)  # type: ignore[arg-type]
    asker = Endpoint(1)
    asker.ask(AUTHORITY_FACE, MOVE, (4, 0, 1, -1))  # on the view of step 4: push along +x
    ((_, q),) = asker.due(1)
    (first,) = desk.answer(0, ((1, q),))
    (again,) = desk.answer(0, ((1, q),))
    assert first == again == (1, (2, MOVE, q[2], (1,)))  # module 1: REPLY, granted
    assert asker.match_reply(AUTHORITY_FACE, first[1]) == (1,)
    assert asker.match_reply(AUTHORITY_FACE, again[1]) is None  # a repeat matches nothing
    assert judge.calls == [(1, 4, 0, "push", -1)]
    assert (desk.judged, desk.repeated) == (1, 1)
    asker.ask(AUTHORITY_FACE, MOVE, (5, 2, 0, -1))
    ((_, q2),) = asker.due(2)
    ((_, denied),) = desk.answer(0, ((1, q2),))
    assert asker.match_reply(AUTHORITY_FACE, denied) == (0,)
    assert judge.calls[-1] == (1, 5, 2, "slide", -1)
    for bad in (
        ((2, q),),  # module 2 is host 1's
        ((1, (1, MOVE, 99, (5, 9, 0, -1))),),  # no face 9
        ((1, (1, MOVE, 98, (5, 0, 7, -1))),),  # no kind of move 7
        ((1, (2, MOVE, 97, (1,))),),  # a reply, not a question
        ((1, "x"),),
        [(1, q)],
    ):
        with pytest.raises(FrameError, match="malformed"):
            desk.answer(0, bad)
    assert len(judge.calls) == 2


def test_the_zenoh_benchmark_measures_each_processs_own_peak_memory():
    """The cube bench's peaks are per process: started from a process holding 256 MiB,
    the in-process run, the authority and each host report their own high-water marks
    (a forked child's ru_maxrss would have shown the parent's 256 MiB), and the run
    over the hosts made the in-process run's steps and moves."""
    from robomotion_actors.runs.sim import peak_rss_bytes
    from robomotion_actors.services.bench import cube_over_hosts

    ballast = b"\x01" * (256 << 20)
    try:
        assert peak_rss_bytes() >= 256 << 20
        c = cube_over_hosts(4, 2, 0)
    finally:
        del ballast
    peaks = [c["in_process_peak_rss_bytes"], c["authority_peak_rss_bytes"],
             *c["host_peak_rss_bytes"].values()]  # fmt: skip
    assert len(peaks) == 4 and len(c["host_peak_rss_bytes"]) == 2
    assert all(8 << 20 < p < 200 << 20 for p in peaks), peaks
    assert c["same_steps_and_moves"]
    assert 0 < c["zenoh_join_seconds"] < c["zenoh_run_seconds"]


def test_the_zenoh_benchmark_reports_throughput_and_latency_and_stops_its_peer():
    """bench zenoh at a tiny size: a rate per batch size, a median no above the p99,
    and its peer process gone afterwards."""
    from robomotion_actors.services.bench import fabric_bench

    result = fabric_bench(batches=(1, 16), messages=4000, rounds=20)
    assert set(result["messages_per_second"]) == {"1", "16"}
    assert all(v > 0 for v in result["messages_per_second"].values())
    lat = result["round_latency_ms"]
    assert 0 < lat["median"] <= lat["p99"] and lat["rounds"] == 20
    assert_nothing_left("robomotion_actors.services.bench", wait=5)


# -- across addresses: network namespaces (root only) ------------------------------------------


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


@functools.cache
def _netns_usable() -> str | None:
    """Why the namespace test cannot run here, or None if it can."""
    if os.geteuid() != 0:
        return "needs root (ip netns)"
    probe = "rmprobe" + secrets.token_hex(3)
    try:
        _ip("netns", "add", probe)
    except (OSError, subprocess.SubprocessError) as e:
        return f"ip netns is not available here: {e}"
    try:
        _ip("netns", "delete", probe)
    except (OSError, subprocess.SubprocessError):
        pass
    return None


class Namespaces:
    """Namespaces ``a`` (the authority), ``h1``, ``h2`` on a bridge in a fourth one,
    at 10.211.7.1, .2 and .3; all removed on exit, even on failure."""

    def __init__(self) -> None:
        tag = secrets.token_hex(3)
        self.sw = f"rm{tag}sw"
        self.ns = {n: f"rm{tag}{n}" for n in ("a", "h1", "h2")}
        self.addr = {"a": "10.211.7.1", "h1": "10.211.7.2", "h2": "10.211.7.3"}
        self.made: list[str] = []

    def __enter__(self) -> Namespaces:
        try:
            for ns in (self.sw, *self.ns.values()):
                _ip("netns", "add", ns)
                self.made.append(ns)
            _ip("-n", self.sw, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.sw, "link", "set", "br0", "up")
            for i, (n, ns) in enumerate(self.ns.items()):
                inner, outer = f"v{i}", f"p{i}"
                _ip("-n", ns, "link", "add", inner, "type", "veth", "peer", "name", outer,
                    "netns", self.sw)  # fmt: skip
                _ip("-n", self.sw, "link", "set", outer, "master", "br0", "up")
                _ip("-n", ns, "addr", "add", f"{self.addr[n]}/24", "dev", inner)
                _ip("-n", ns, "link", "set", inner, "up")
                _ip("-n", ns, "link", "set", "lo", "up")
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        for ns in reversed(self.made):  # deleting a namespace removes its links
            subprocess.run(["ip", "netns", "delete", ns], capture_output=True, timeout=10)
        self.made = []

    def left(self) -> list[str]:
        out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, timeout=10)
        mine = (self.sw, *self.ns.values())
        return [line.split()[0] for line in out.stdout.splitlines() if line.split()[0] in mine]


@pytest.mark.skipif(_netns_usable() is not None, reason=str(_netns_usable()))
def test_hosts_in_network_namespaces_of_their_own_give_the_in_process_trace(
    tmp_path, in_process_trace
):
    """The authority and 2 hosts, each in a namespace of its own with a distinct
    address on a private bridge: the run works across addresses, not only on one
    loopback, with the in-process trace; the namespaces are removed afterwards."""
    run_id = new_run_id()
    s = scenario_file(tmp_path, run_id)
    env = {**os.environ, KEY_ENV: secrets.token_hex(32)}
    nss = Namespaces()
    with nss:
        ep = f"tcp/{nss.addr['a']}:7447"
        common = ["--run-id", run_id, "--join-timeout", "20"]
        procs = {
            "authority": subprocess.Popen(
                ["ip", "netns", "exec", nss.ns["a"], *CLI, "serve", "authority", str(s),
                 "--hosts", "2", "--listen", ep, "--trace", str(tmp_path / "t.jsonl"),
                 "--result", str(tmp_path / "r.json"), *common],
                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )
        }  # fmt: skip
        for i in (1, 2):
            n = f"h{i}"
            procs[n] = subprocess.Popen(
                ["ip", "netns", "exec", nss.ns[n], *CLI, "serve", "host", "--shard", f"{i}/2",
                 "--connect", ep, "--listen", f"tcp/{nss.addr[n]}:0", *common],
                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
        done = reap(procs, run_id)
    assert nss.left() == []
    assert all(code == 0 for code, _ in done.values()), done
    assert trace_hash(tmp_path / "t.jsonl") == in_process_trace


def test_serve_rejects_bad_input_in_one_line(tmp_path):
    """A bad --shard, a missing run id or a missing key: one `robomotion:` line and a
    non-zero exit, before any session is opened."""
    env = {k: v for k, v in os.environ.items() if k != KEY_ENV}
    s = scenario_file(tmp_path, "x1")
    cases = [
        (["serve", "host", "--shard", "3/2", "--run-id", "r"], "--shard"),
        (["serve", "host", "--shard", "1/2"], "run id"),
        (["serve", "authority", str(s), "--run-id", "r"], KEY_ENV),
    ]
    for args, word in cases:
        r = subprocess.run(
            [*CLI, *args], capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT, env=env
        )
        lines = [x for x in r.stderr.splitlines() if x.strip()]
        assert r.returncode != 0 and len(lines) == 1, r.stderr
        assert lines[0].startswith("robomotion: ") and word in lines[0]


def test_through_a_router_in_client_mode_the_run_gives_the_in_process_trace(
    tmp_path, in_process_trace
):
    """robomotion serve router, and the authority and 2 hosts as clients of it (the
    several-machines recipe on loopback): the in-process trace; the router stops on
    SIGTERM."""
    run_id = new_run_id()
    s = scenario_file(tmp_path, run_id)
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, KEY_ENV: secrets.token_hex(32)}
    router = subprocess.Popen(
        [*CLI, "serve", "router", "--listen", router_ep],
        cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        common = ["--run-id", run_id, "--mode", "client", "--connect", router_ep]
        procs = {
            "authority": subprocess.Popen(
                [*CLI, "serve", "authority", str(s), "--hosts", "2", "--trace",
                 str(tmp_path / "t.jsonl"), "--result", str(tmp_path / "r.json"), *common],
                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )
        }  # fmt: skip
        for i in (1, 2):
            procs[f"h{i}"] = subprocess.Popen(
                [*CLI, "serve", "host", "--shard", f"{i}/2", *common],
                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
        done = reap(procs, run_id)
    finally:
        router.terminate()
        try:
            _, router_err = router.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            router.kill()
            _, router_err = router.communicate()
    assert router.returncode == 0, router_err
    assert all(code == 0 for code, _ in done.values()), done
    assert trace_hash(tmp_path / "t.jsonl") == in_process_trace


def test_the_zenoh_table_and_a_json5_config_file_are_validated(tmp_path):
    """[zenoh] in a scenario is checked like every table (a bad endpoint names its key)
    and left out of the trace header; a Zenoh JSON5 file passes through, with our
    scouting, mode and endpoints on top; a broken one is a one-line FabricError."""
    from robomotion_actors.runs.scenario import Scenario, ScenarioError
    from robomotion_actors.transport.zenoh import FabricError

    with pytest.raises(ScenarioError, match=r"zenoh\.listen"):
        Scenario.from_dict({"zenoh": {"listen": ["127.0.0.1:7447"]}})
    with pytest.raises(ScenarioError, match=r"zenoh\.nope"):
        Scenario.from_dict({"zenoh": {"nope": 1}})
    s = Scenario.from_dict({"zenoh": {"run_id": "r", "connect": ["tcp/10.0.0.1:7447"]}})
    assert "zenoh" not in s.header()
    conf_file = tmp_path / "z.json5"
    conf_file.write_text('{ // a comment, as JSON5 allows\n  "queries_default_timeout": 1234 }')
    conf = session_config(listen=["tcp/127.0.0.1:0"], connect=[], config_file=str(conf_file))
    assert json.loads(conf.get_json("queries_default_timeout")) == 1234
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    conf_file.write_text("{ not json5 at all")
    with pytest.raises(FabricError, match="zenoh config"):
        session_config(config_file=str(conf_file))


def test_a_live_request_to_a_synchronous_authority_is_refused_and_said_why(tmp_path):
    """A synchronous run takes requests from its scenario only (it runs the same for the
    same seed): a live request sent to it is not acted on, and the authority counts it,
    says why in its result and on its standard error, and the run goes on to its goal."""
    run_id = new_run_id()
    s = tmp_path / "sync.toml"
    s.write_text(f'[world]\nsize = 6\n[run]\nmodel = "synchronous"\nseed = 1\ngoal = 3\n'
                 f'[zenoh]\nrun_id = "{run_id}"\n')  # fmt: skip
    # the second host is started once the request is sent: the run waits for it, so the
    # request reaches the authority before the run can end, however loaded the machine
    endpoint, secret, procs = start_services(
        tmp_path, run_id, 2, size=6, scenario=s, start_hosts=1, join_timeout=60
    )
    try:
        sent = subprocess.run(
            [*CLI, "control", "reverse", "--run-id", run_id, "--connect", endpoint, "--after", "0"],
            capture_output=True, text=True, timeout=RUN_TIMEOUT, cwd=ROOT,
            env={**os.environ, KEY_ENV: secret},
        )  # fmt: skip
        assert sent.returncode == 0, sent.stderr
        procs["h2"] = start_host(endpoint, secret, run_id, 1, 2, 60)
        out = reap(procs, run_id)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        assert_nothing_left(run_id)
    code, err = out["authority"]
    assert code == 0, err
    assert "live request(s) not taken: a synchronous run takes requests from its scenario" in err
    doc = json.loads((tmp_path / "result.json").read_text())
    live = doc["zenoh"]["live_control_requests"]
    assert live["queued"] == 0 and len(live["refused"]) == 1
    assert doc["metrics"]["control"] == [] and doc["metrics"]["reached"]
    assert doc["metrics"]["violations"] == 0


def test_ctrl_c_stops_robomotion_control_over_zenoh_and_every_process_it_started(tmp_path):
    """SIGINT to robomotion control reverse --transport zenoh mid-run (the run started by
    the command, its request sender live): exit 130 with one line, and no process of the
    run is left (authority, hosts, the sender's session closed)."""
    run_id = new_run_id()
    port = free_port()
    (tmp_path / "key").write_text(secrets.token_hex(32))
    s = tmp_path / "wall.toml"
    s.write_text(
        f'[world]\nsize = 8\n[run]\nmodel = "wallclock"\nseed = 1\ngoal = 40\n'
        f"[runtime]\nseconds_per_step = 0.01\n"
        f'[zenoh]\nrun_id = "{run_id}"\nlisten = ["tcp/127.0.0.1:{port}"]\n'
        f'key_file = "{tmp_path / "key"}"\n'
    )  # fmt: skip
    args = ["control", "reverse", str(s), "--transport", "zenoh", "--hosts", "2",
            "--after", "0.2", "--every", "0.3", "--times", "5", "--json"]  # fmt: skip
    code, out, err = interrupt_at_round(args, port, tmp_path / "key", run_id, 20)
    assert code == 130, err
    assert [x for x in err.splitlines() if x.strip()] == [
        "robomotion: interrupted; no results written"
    ]
    assert out == ""


def test_a_wall_clock_blackout_over_zenoh_heals_and_the_robot_then_reaches_its_goal(tmp_path):
    """Every message lost until run.heal_at = 30, in the wall-clock model over 2 hosts: no
    module moves before the faults stop, on the authority and on every host, then the cube
    reaches its goal with no violation, and its trace passes robomotion trace verify."""
    run_id = new_run_id()
    s = tmp_path / "blackout.toml"
    s.write_text(
        f'[world]\nsize = 6\n[run]\nmodel = "wallclock"\nseed = 1\ngoal = 3\nmax_steps = 3000\n'
        f"heal_at = 30\n[runtime]\nseconds_per_step = 0.01\n[faults]\ndrop = 1.0\n"
        f'[zenoh]\nrun_id = "{run_id}"\n'
    )  # fmt: skip
    trace = tmp_path / "t.jsonl"
    r = run_cli(["run", str(s), "--transport", "zenoh", "--hosts", "2", "--trace", str(trace),
                 "--json"], run_id)  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout.splitlines()[-1])
    assert m["reached"] and m["violations"] == 0 and m["messages_dropped"] > 0
    moved = [rec["t"] for rec in map(json.loads, trace.read_text().splitlines())
             if rec["type"] == "step" and rec.get("moves")]  # fmt: skip
    assert moved and min(moved) > 30
    v = subprocess.run([*CLI, "trace", "verify", str(trace)], capture_output=True, text=True,
                       timeout=RUN_TIMEOUT, cwd=ROOT)  # fmt: skip
    assert v.returncode == 0, v.stdout + v.stderr
