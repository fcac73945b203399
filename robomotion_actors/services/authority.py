"""The lattice authority as a service: owns the world, the authority, the
monitors, the trace and the metrics, and drives the rounds of the hosts.

The run itself is the ordinary :class:`~robomotion_actors.runs.sim.Simulation`
of the scenario; only its runtime is a :class:`FabricRuntime`, which, each
round, sends the hosts the decisions of the round before (``GO``), gathers
their move requests and role changes (``REQ``) and resolves them with the
in-process synchronous runtime.  So the trace is the in-process one, byte for
byte, whatever the number of hosts.

The external controller (``runs/controller.py``) lives beside the authority and
talks to the fabric runtime as it would to an in-process one: what the modules
send it (``to_controller``) comes back with the hosts' requests, and each of its
broadcasts goes out with the next ``GO``, where each host delivers it to its own
modules with the seeded ``controller_drop`` draws keyed per module, at the very
point of the round where the in-process runtime would.
"""

from __future__ import annotations

import os
import time
from typing import Any

from ..runs.scenario import Scenario
from ..runs.sim import Outcome, Simulation, peak_rss_bytes
from ..transport.zenoh import (
    BYE,
    CONTROL,
    COUNTS,
    FINAL,
    GO,
    HELLO,
    KIND_NAMES,
    READY,
    REQ,
    SETUP,
    STOP,
    FabricError,
)
from .fabric import Node
from .shard import recording, run_counters

AUTHORITY = "authority"
CONTROLLER = "control"  # the fabric name of a robomotion control process
FABRIC_MODELS = ("synchronous", "wallclock")
# What a synchronous run says of a live request (it runs the same for the same seed, so it
# takes requests from its scenario's [[control]] only).
LIVE_REFUSED = (
    "a synchronous run takes requests from its scenario's [[control]] only; live requests "
    'are for wall-clock runs (run.model = "wallclock")'
)


def host_name(i: int) -> str:
    """The fabric name of host ``i`` (0-based): ``h1``, ``h2``, ..."""
    return f"h{i + 1}"


def describe(n_hosts: int):
    def name(who: str) -> str:
        if who == AUTHORITY:
            return "the authority"
        if who.startswith("h") and who[1:].isdigit():
            return f"host {who[1:]}/{n_hosts}"
        return who

    return name


class FabricRuntime:
    """What the simulation sees of the runtime, over the fabric."""

    model = "synchronous"

    def __init__(self, core: Any, node: Node, n_hosts: int, setup: dict, join_timeout: float):
        self.core = core
        self.node = node
        self.hosts = [host_name(i) for i in range(n_hosts)]
        self.setup = setup
        self.join_timeout = join_timeout
        self.world = core.world
        self.modules = core.modules
        self.authority = recording(core)
        self.role_changes: list[tuple[int, str]] = []
        self.t = 0
        self._decided = -1  # the latest round whose decisions the hosts have
        self._log: list = []
        self._counts: dict[str, dict[str, int]] = {h: {} for h in self.hosts}
        self.host_pids: dict[str, int] = {}
        self.round_seconds: list[float] = []
        self.join_seconds = 0.0  # from the run's start until every host was ready
        self.controller_inbox: list[tuple[int, int, tuple]] = []  # (module, kind, body)
        self._casts: list[tuple[int, tuple, list[int] | None]] = []  # for the next GO
        self._heal = False  # tell the hosts, with the next GO, that the faults stopped
        self.control_requests: dict[str, Any] = {"queued": 0, "refused": []}

    def heal(self) -> None:
        """The faults stop from now on (``run.heal_at``): here (the move durations the
        authority draws) and, from the next ``GO`` on, on every host."""
        self.core.heal()
        self._heal = True

    def broadcast(self, targets, kind: int, body: tuple = ()) -> int:
        """The controller's broadcast: sent to the hosts with the next ``GO``
        (``None`` for every module); each host delivers it to its own modules."""
        n = len(self.modules)
        every = isinstance(targets, range) and targets == range(n)
        self._casts.append((int(kind), tuple(body), None if every else [int(m) for m in targets]))
        return 0

    def _not_a_host(self, sender: str, kind: int) -> None:
        """A frame from a process that is not one of the hosts: a live request from
        ``robomotion control`` is counted and said why it is not taken; others are ignored."""
        if kind == CONTROL and sender == CONTROLLER:
            self.control_requests["refused"].append(LIVE_REFUSED)

    # -- joining ---------------------------------------------------------------------------
    def start(self) -> None:
        """Wait for every host (up to the join timeout), send each its set-up,
        and wait until each can reach all the others."""
        node = self.node
        began = time.perf_counter()
        deadline = time.monotonic() + self.join_timeout
        hello: set[str] = set()
        ready: set[str] = set()
        while len(ready) < len(self.hosts):
            left = deadline - time.monotonic()
            frame = node.recv(timeout=max(left, 0.0)) if left > 0 else None
            if frame is None:
                missing = [h for h in self.hosts if h not in ready]
                names = ", ".join(describe(len(self.hosts))(h) for h in missing)
                raise FabricError(
                    f"{names} did not join within {self.join_timeout:g} s (zenoh.join_timeout)"
                )
            sender, kind, payload = frame
            if sender not in self.hosts:
                self._not_a_host(sender, kind)
                continue
            if kind == HELLO and sender not in hello:
                hello.add(sender)
                self.host_pids[sender] = int(payload[1]) if type(payload) is tuple else -1
                node.watch(sender)
                node.send(sender, SETUP, self.setup)
            elif kind == READY:
                ready.add(sender)
        self.role_changes.clear()
        self.join_seconds = time.perf_counter() - began

    # -- rounds ----------------------------------------------------------------------------
    def _go(self, go: bool) -> None:
        """Send every host the decisions of round ``t`` (if not sent yet) and
        whether to take the next round's turns."""
        t = self.t
        log = self._log if self._decided < t else []
        self._decided = t
        sum_x = self.world.sum_x
        casts, self._casts = self._casts, []
        heal, self._heal = self._heal, False
        for h in self.hosts:
            self.node.send(h, GO, (t, log, go, sum_x, casts, heal))

    def _gather(self, kind: int, t: int) -> dict[str, Any]:
        """One frame of ``kind`` for round ``t`` from every host (a host that sent
        its ``FINAL`` may leave)."""
        got: dict[str, Any] = {}
        node = self.node
        while len(got) < len(self.hosts):
            sender, k, payload = node.recv()  # type: ignore[misc]
            if sender not in self._counts:
                self._not_a_host(sender, k)
                continue
            if k != kind or type(payload) is not tuple or not payload or payload[0] != t:
                raise FabricError(
                    f"{describe(len(self.hosts))(sender)} sent {KIND_NAMES.get(k, k)} "
                    f"out of turn at step {t}"
                )
            got[sender] = payload
            if kind == FINAL:
                node.unwatch(sender)
        return got

    async def advance(self):
        started = time.perf_counter()
        self._go(True)
        t = self.t + 1
        core = self.core
        a = self.authority
        core.t = t
        a.begin_step(t)
        requests: list = []
        changes: list = []
        inbox: list = []
        for _sender, (_, reqs, roles, counts, told) in self._gather(REQ, t).items():
            requests += [tuple(r) for r in reqs]
            changes += [tuple(c) for c in roles]
            inbox += [tuple(x) for x in told]
            self._counts[_sender] = counts
        # The in-process order: each round's turns run in module id order.
        changes.sort(key=lambda c: c[0])
        inbox.sort(key=lambda x: x[0])
        self.controller_inbox += inbox
        core._requests = requests
        a.log = []
        core._resolve()
        a.end_step(t)
        self._log = a.log
        self.t = t
        self.role_changes = changes
        self.round_seconds.append(time.perf_counter() - started)
        return a.moves

    def counters(self) -> dict[str, int]:
        """The in-process counters: messages and turns summed over the hosts (after
        they replayed the last round), moves from the authority."""
        if self._decided < self.t:
            self._go(False)
            for sender, payload in self._gather(COUNTS, self.t).items():
                self._counts[sender] = payload[1]
        return run_counters(self._counts.values(), self.authority)

    def figures(self) -> dict[str, Any]:
        """Figures of this kind of run for the result's ``zenoh`` object."""
        return {"live_control_requests": self.control_requests}

    def stop(self) -> dict[str, Any]:
        """Tell every host to stop; their final reports by host name."""
        for h in self.hosts:
            self.node.send(h, STOP, (self.t,))
        finals = {s: p[1] for s, p in self._gather(FINAL, self.t).items()}
        for h in self.hosts:  # now they may close (a frame put just before a close may be lost)
            self.node.send(h, BYE, (self.t,))
        return finals


def _stuck_placeholder(sim: Simulation):
    def stuck_report(t: int) -> dict[str, Any]:
        # The L-groups live on the hosts; their lists arrive with the final reports.
        return {"step": t, "idle_steps": sim.watchdog, "lgroups": []}

    return stuck_report


async def serve_authority(
    scenario: Scenario,
    node: Node,
    n_hosts: int,
    *,
    trace_path: str | None = None,
    join_timeout: float = 10.0,
) -> tuple[Outcome, dict[str, Any]]:
    """Run ``scenario`` (synchronous model) with ``n_hosts`` hosts; the outcome
    and the fabric's own figures (per-process memory, rejected frames, round times)."""
    if scenario.run.model not in FABRIC_MODELS:
        raise FabricError(
            f"run.model: over zenoh, the model is synchronous (reproduced exactly) or "
            f"wallclock, not {scenario.run.model}"
        )
    sim = scenario.to_simulation(trace_path=trace_path)
    setup = {"scenario": scenario.model_dump(mode="json", by_alias=True), "hosts": n_hosts}
    if scenario.run.model == "wallclock":
        from .wallclock import WallFabricRuntime

        rt: FabricRuntime = WallFabricRuntime(
            sim.runtime, node, n_hosts, setup, join_timeout,
            seconds_per_step=sim.runtime.seconds_per_step,
        )  # fmt: skip
    else:
        rt = FabricRuntime(sim.runtime, node, n_hosts, setup, join_timeout)
    sim.runtime = rt  # type: ignore[assignment]
    sim.controller.runtime = rt  # its broadcasts and answers travel over the fabric
    rt.controller = sim.controller
    sim.stuck_report = _stuck_placeholder(sim)  # type: ignore[method-assign]
    outcome = await sim.run()
    finals = rt.stop()
    if outcome.deadlock is not None:
        stuck = [g for f in finals.values() for g in f.get("lgroups", [])]
        outcome.deadlock["lgroups"] = sorted(stuck, key=lambda g: g["module"])
    rounds = sorted(rt.round_seconds)
    fabric = {
        "hosts": n_hosts,
        "run_id": node.run,
        "authority_pid": os.getpid(),
        "authority_peak_rss_bytes": peak_rss_bytes(),
        "host_peak_rss_bytes": {h: f.get("peak_rss_bytes") for h, f in sorted(finals.items())},
        "host_pids": {h: f.get("pid") for h, f in sorted(finals.items())},
        "frames_rejected": _rejected(node, finals),
        "join_seconds": rt.join_seconds,
        "round_seconds_median": rounds[len(rounds) // 2] if rounds else 0.0,
        "round_seconds_p99": rounds[min(len(rounds) - 1, int(len(rounds) * 0.99))]
        if rounds
        else 0.0,
        **rt.figures(),
    }
    return outcome, fabric


def _rejected(node: Node, finals: dict[str, Any]) -> dict[str, int]:
    total = dict(node.sealer.rejected)
    for f in finals.values():
        for k, v in (f.get("rejected") or {}).items():
            total[k] = total.get(k, 0) + int(v)
    return total
