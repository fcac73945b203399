"""What runs the synchronous model over several processes: the same runtime,
wired differently.

- An actor host runs a :class:`ShardRuntime`: the synchronous runtime over a
  read-only replica of the world, holding the roles of its own share of the
  modules only (every other module is a bare :class:`Remote` placeholder: its
  position and move count, no role state) and taking their turns only.  The
  replica changes only by replaying, in the same order, the authority's
  decisions of each round (:meth:`ShardRuntime.apply`): granted moves are applied
  as granted (not judged again), so sensing, ``can_move``, reservations and every
  module's move count (the stamps of the links) are exactly those of the
  in-process run; the sum of ``x`` the authority sends with them catches a
  replica that drifted.
- The authority runs the same runtime with a :class:`RecordingAuthority`: it
  takes no turn, resolves the requests the hosts sent with the in-process
  ``_resolve`` (canonical order, seeded shuffle, durations keyed per module),
  and records each call it made, which is what it broadcasts.  It tells no
  module of a move (the hosts do that on their replicas).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..physics.authority import Authority
from ..physics.lattice import unpack
from ..runtime import ABORTED, DENIED, Role, SynchronousRuntime
from ..transport.zenoh import FabricError, HostTransport

# One decision as the hosts replay it: (module, face, kind, b, duration, denied).
Decision = tuple[int, int, str, "int | None", int, bool]

MESSAGE_COUNTERS = (
    "messages_sent",
    "messages_delivered",
    "messages_dropped",
    "messages_unroutable",
    "messages_link_broken",
    "messages_stale",
    "mailbox_overflow",
    "turns",
    "controller_delivered",
    "controller_dropped",
)


def run_counters(host_counts, authority) -> dict[str, int]:
    """The in-process run's counters (``Runtime.counters``, in its key order): the message
    and turn counters summed over the hosts' reports, the moves from the authority."""
    total = dict.fromkeys(MESSAGE_COUNTERS, 0)
    for counts in host_counts:
        for k in MESSAGE_COUNTERS:
            total[k] += int(counts.get(k, 0))
    turns = MESSAGE_COUNTERS.index("turns")
    return {
        **{k: total[k] for k in MESSAGE_COUNTERS[:turns]},
        "moves_granted": authority.granted,
        "moves_denied": sum(authority.denied.values()),
        "moves_aborted": authority.aborted,
        **{k: total[k] for k in MESSAGE_COUNTERS[turns:]},
    }


def shard_of(cells: Sequence[int], n_hosts: int) -> bytes:
    """Module id -> host index, from the modules' start cells (packed): the robot cut
    across its width (``y``) into ``n_hosts`` bands of equal counts.  The tunnels run
    along ``x``, and a module keeps to its tunnel as the robot travels, so each host
    keeps whole tunnels (the same work for each, by symmetry) and most face links
    stay inside one host for the whole run."""
    n = len(cells)
    order = sorted(range(n), key=lambda mid: _across(cells[mid]))
    host_of = bytearray(n)
    for rank, mid in enumerate(order):
        host_of[mid] = rank * n_hosts // n
    return bytes(host_of)


def _across(cell: int) -> tuple[int, int, int]:
    x, y, z = unpack(cell)
    return (y, z, x)


class RecordingAuthority(Authority):
    """The lattice authority, keeping the log of the requests it judged."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.log: list[Decision] = []

    def request(self, mid, face, kind="slide", b=None, duration=1, deferred=False):
        why = super().request(mid, face, kind, b, duration, deferred)
        self.log.append((mid, face, kind, b, duration, why is not None))
        return why


def recording(rt: SynchronousRuntime) -> RecordingAuthority:
    """Give ``rt`` a recording authority over its world (before the run starts).
    No module is told of a move: the authority takes no turn (its hosts do)."""
    old = rt.authority
    a = RecordingAuthority(rt.world, convex_transitions=old.convex)
    rt.authority = a
    return a


class Remote(Role):
    """Another host's module, on this host: a place and a move count, no role."""

    __slots__ = ()
    name = "remote"


REMOTE = Remote()


class ReplicaAuthority(Authority):
    """A host's authority: judges as the authority does for sensing and
    ``can_move``, but while it replays the authority's decisions (``trusting``) a
    move the authority granted is granted without being judged again."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.trusting = False

    def check(self, mid, face, kind="slide", b=None):
        if self.trusting:
            return None
        return Authority.check(self, mid, face, kind, b)


class ShardRuntime(SynchronousRuntime):
    """The synchronous runtime of one host: turns for its own modules only."""

    def __init__(self, world, roles, *, shard: int, n_hosts: int, **kwargs) -> None:
        host_of = shard_of(world.pos, n_hosts)
        # Only this host's share keeps its role; the others are placeholders.
        roles = [r if host_of[mid] == shard else REMOTE for mid, r in enumerate(roles)]
        transport = HostTransport(host_of, shard, n_hosts)
        super().__init__(world, roles, transport=transport, **kwargs)
        self.shard = shard
        self.host_of = host_of
        self.local = [mid for mid in range(world.n) if host_of[mid] == shard]
        self.local_set = frozenset(self.local)
        old = self.authority
        a = ReplicaAuthority(world, convex_transitions=old.convex)
        a.on_move = self._on_move
        a.on_abort = lambda mid: self._notify(mid, ABORTED)
        self.authority = a

    def start_local(self) -> None:
        """The first role hook and a first turn, for this host's modules."""
        ctx = self.ctx
        modules = self.modules
        for mid in self.local:
            ctx._m = modules[mid]
            modules[mid].role.on_start(ctx)
        for mid in self.local:
            self.wake(modules[mid])
        self.role_changes.clear()

    def take_turns(self, t: int) -> list:
        """Round ``t`` up to the requests: deliver what is due, take the turns of
        this host's awake modules (in id order); return the move requests."""
        self.t = t
        self.authority.begin_step(t)
        self.transport.release(t)
        for m in self._timers.pop(t, ()):
            self._awake.add(m.id)
        # (Another host's module woken by a move sensed here: its own host wakes it.)
        awake = sorted(self._awake & self.local_set)
        self._awake = set()
        modules = self.modules
        for mid in awake:
            m = modules[mid]
            if m.until <= t:
                self.turn(m)
            else:
                self._awake.add(mid)
        requests, self._requests = self._requests, []
        return requests

    def apply(self, t: int, decisions: list, sum_x: int | None = None) -> None:
        """Replay the authority's decisions of round ``t`` on the replica, in order,
        then end the step (completing the delayed moves due in it); ``sum_x``: the
        authority's sum of the modules' ``x`` after the round, to compare."""
        authority = self.authority
        local = self.local_set
        notify = self._notify
        authority.trusting = True
        try:
            for mid, face, kind, b, duration, denied in decisions:
                if denied:
                    if mid in local:
                        notify(mid, DENIED)
                else:
                    authority.request(mid, face, kind, b, duration)
        finally:
            authority.trusting = False
        authority.end_step(t)
        if sum_x is not None and self.world.sum_x != sum_x:
            raise FabricError(
                f"host {self.shard + 1}: replica diverged at step {t} (sum of x "
                f"{self.world.sum_x} here, {sum_x} at the authority)"
            )

    def cast(self, kind: int, body: tuple, targets: list | None) -> None:
        """The controller's broadcast to ``targets`` (``None``: every module), for
        this host's modules among them."""
        if targets is None:
            mine: list = self.local
        else:
            host_of, me = self.host_of, self.shard
            mine = [m for m in targets if host_of[m] == me]
        self.broadcast(mine, kind, body)

    def message_counters(self) -> dict[str, int]:
        c = self.counters()
        return {k: c[k] for k in MESSAGE_COUNTERS}
