"""An actor host: runs its share of the modules, a loop over one session.

It joins (``HELLO``), gets the scenario from the authority (``SETUP``), waits
until it can reach every other host (``READY``), then, each round: replays the
authority's decisions of the round before on its replica, waits for every
other host's mail of that round, takes its modules' turns, and sends its mail
(one batch frame per host) and its move requests.
"""

from __future__ import annotations

import asyncio
import os
import time
from typing import Any

from ..physics.lattice import unpack
from ..roles import orders as o
from ..roles.lmain import LMain
from ..runs.scenario import Scenario
from ..runs.sim import peak_rss_bytes
from ..transport.zenoh import (
    BYE,
    COUNTS,
    FINAL,
    GO,
    HELLO,
    MAIL,
    READY,
    REQ,
    SETUP,
    STOP,
    FabricError,
    FrameError,
    pack_mail,
    unpack_mail,
)
from .authority import AUTHORITY, host_name
from .fabric import Node
from .shard import MESSAGE_COUNTERS, ShardRuntime


class Host:
    """Host ``shard`` (0-based) of ``n_hosts``."""

    def __init__(self, node: Node, shard: int, n_hosts: int, join_timeout: float = 10.0):
        self.node = node
        self.shard = shard
        self.n_hosts = n_hosts
        self.join_timeout = join_timeout
        self.peers = [host_name(i) for i in range(n_hosts) if i != shard]
        self.rt: ShardRuntime | None = None
        self.applied = 0
        self.mail_rounds: dict[int, int] = {}  # round -> mail frames received for it

    # -- joining ---------------------------------------------------------------------------
    def join(self) -> None:
        node = self.node
        deadline = time.monotonic() + self.join_timeout
        while not node.reachable([AUTHORITY]):
            if time.monotonic() > deadline:
                raise FabricError(
                    f"host {self.shard + 1}/{self.n_hosts}: no authority within "
                    f"{self.join_timeout:g} s (zenoh.join_timeout)"
                )
            time.sleep(0.005)
        node.watch(AUTHORITY)
        node.send(AUTHORITY, HELLO, (self.shard, os.getpid()))
        setup = None
        while setup is None:
            frame = node.recv(timeout=max(deadline - time.monotonic(), 0.0))
            if frame is None:
                raise FabricError(f"host {self.shard + 1}: no set-up from the authority")
            sender, kind, payload = frame
            if sender == AUTHORITY and kind == SETUP:
                setup = payload
            elif kind == MAIL:
                raise FabricError(f"host {self.shard + 1}: mail before set-up")
        if int(setup["hosts"]) != self.n_hosts:
            raise FabricError(
                f"host {self.shard + 1}/{self.n_hosts}: the authority runs {setup['hosts']} hosts"
            )
        s = Scenario.from_dict(setup["scenario"], "the authority's scenario")
        self.model = s.run.model
        if s.run.model == "wallclock":
            from .wallclock import WallHost

            self.wall = WallHost(self)
            self.rt = self.wall.build(s)  # type: ignore[assignment]
        else:
            from ..physics.world import World

            layout = s.world.layout(s.algorithm)
            self.rt = ShardRuntime(
                World(layout.cells),
                layout.roles,
                shard=self.shard,
                n_hosts=self.n_hosts,
                seed=s.run.seed,
                faults=s.faults.to_faults(),
                convex_transitions=s.convex_transitions,
            )
            self.rt.transport.post = self._post
        # The other hosts may join late: the authority's join timeout bounds the
        # wait (it gives up, names the missing host and leaves, which stops us).
        while not node.reachable(self.peers):
            node.check_alive()
            time.sleep(0.005)
        # (A host that dies mid-run is the authority's to notice: it stops the run,
        # and its own disappearance stops us.  Peers leave freely at the end.)
        node.send(AUTHORITY, READY, (self.shard,))

    def _post(self, h: int, letters: list) -> None:
        batch, meta = pack_mail(letters)
        self.node.send(host_name(h), MAIL, (self.rt.t, (batch, meta)))  # type: ignore[union-attr]

    # -- the rounds ------------------------------------------------------------------------
    def _on_mail(self, sender: str, payload: Any) -> None:
        rt = self.rt
        if sender not in self.peers or type(payload) is not tuple or len(payload) != 2:
            raise FrameError("malformed", "mail is [round, [batch, meta]]")
        k, body = payload
        letters = unpack_mail(body, len(rt.modules))  # type: ignore[union-attr]
        rt.transport.receive(letters)  # type: ignore[union-attr]
        self.mail_rounds[k] = self.mail_rounds.get(k, 0) + 1

    def _wait_mail(self, k: int) -> None:
        """Until every other host's mail of round ``k`` is in."""
        while self.mail_rounds.get(k, 0) < len(self.peers):
            self._handle(*self._next())
        self.mail_rounds.pop(k, None)

    def _next(self) -> tuple[str, int, Any]:
        frame = self.node.recv()
        assert frame is not None
        return frame

    def _handle(self, sender: str, kind: int, payload: Any) -> bool:
        """Handle one frame; ``False`` when the host must stop."""
        if kind == MAIL:
            try:
                self._on_mail(sender, payload)
            except FrameError as e:
                self.node.sealer.rejected[e.reason] += 1
            return True
        if sender != AUTHORITY:
            return True
        rt = self.rt
        assert rt is not None
        if kind == STOP:
            self._final()
            return False
        if kind != GO:
            return True
        k, log, go, sum_x, casts, heal = payload
        if k > self.applied:
            rt.apply(k, log, sum_x)
            self.applied = k
        for cast_kind, body, targets in casts:  # the controller's, after the round
            rt.cast(cast_kind, body, targets)
        if heal:  # at the end of that round, as in-process (run.heal_at)
            rt.heal()
        if not go:
            self.node.send(AUTHORITY, COUNTS, (k, rt.message_counters()))
            return True
        if k == 0 and rt.t == 0 and not getattr(self, "_started", False):
            self._started = True
            rt.start_local()
            rt.transport.flush()  # the mail of round 0 (sent by on_start)
        self._wait_mail(k)
        requests = rt.take_turns(k + 1)
        changes, rt.role_changes = rt.role_changes, []
        told, rt.controller_inbox = rt.controller_inbox, []
        rt.transport.flush()
        self.node.send(AUTHORITY, REQ, (k + 1, requests, changes, rt.message_counters(), told))
        return True

    def serve(self) -> None:
        """Join, then follow the authority until it says stop."""
        self.join()
        if self.model == "wallclock":
            self._first_go()
            asyncio.run(self.wall.run())
            self._final()
            return
        while self._handle(*self._next()):
            pass

    def _first_go(self) -> None:
        """(Wall clock) the hosts start together, at the end of the authority's first step."""
        while True:
            sender, kind, payload = self._next()
            if sender == AUTHORITY and kind == GO:
                self.rt.replay(payload[1])  # type: ignore[union-attr]
                return
            if sender == AUTHORITY and kind == STOP:
                return

    def _final(self) -> None:
        rt = self.rt
        assert rt is not None
        stuck = []
        for mid in rt.local:
            r = rt.modules[mid].role
            if isinstance(r, LMain) and r.status != o.MIDDLE:
                stuck.append(
                    {
                        "module": mid,
                        "cell": list(unpack(rt.world.pos[mid])),
                        "status": o.STATUS_NAMES[r.status],
                        "phase": r.phase,
                        "flags": r.flags,
                        "children_acknowledged": r.acks,
                    }
                )
        report = {
            "pid": os.getpid(),
            "peak_rss_bytes": peak_rss_bytes(),
            "rejected": dict(self.node.sealer.rejected),
            "lgroups": stuck,
            "counters": {k: v for k, v in rt.counters().items() if k in MESSAGE_COUNTERS},
        }
        if self.model == "wallclock":
            report["questions_sent"] = rt.questions_sent  # type: ignore[union-attr]
            report["replies"] = rt.replies  # type: ignore[union-attr]
        self.node.send(AUTHORITY, FINAL, (rt.t, report))
        # Stay until the authority has it (BYE), or has gone.
        try:
            while True:
                frame = self.node.recv(timeout=5.0)
                if frame is None or (frame[0] == AUTHORITY and frame[1] == BYE):
                    return
        except FabricError:
            return
