"""What runs the synchronous model over several processes: the same runtime,
wired differently.

- An actor host runs a :class:`ShardRuntime`: the synchronous runtime over a
  read-only replica of the world, taking the turns of its own share of the
  modules only.  The replica changes only by replaying, in the same order, the
  authority's decisions of each round (:meth:`ShardRuntime.apply`), so sensing,
  ``can_move``, reservations and every module's move count (the stamps of the
  links) are exactly those of the in-process run.
- The authority runs the same runtime with a :class:`RecordingAuthority`: it
  takes no turn, resolves the requests the hosts sent with the in-process
  ``_resolve`` (canonical order, seeded shuffle, durations keyed per module),
  and records each call it made, which is what it broadcasts.
"""

from __future__ import annotations

from ..physics.authority import Authority
from ..runtime import ABORTED, DENIED, SynchronousRuntime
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


def shard_of(n_modules: int, n_hosts: int) -> bytes:
    """Module id -> host index: contiguous blocks of ids (slices along ``x`` in a
    cube's layout), so most face links stay inside one host."""
    return bytes(mid * n_hosts // n_modules for mid in range(n_modules))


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
    """Give ``rt`` a recording authority over its world (before the run starts)."""
    old = rt.authority
    a = RecordingAuthority(rt.world, convex_transitions=old.convex)
    a.on_move = rt._on_move
    a.on_abort = lambda mid: rt._notify(mid, ABORTED)
    rt.authority = a
    return a


class ShardRuntime(SynchronousRuntime):
    """The synchronous runtime of one host: turns for its own modules only."""

    def __init__(self, *args, shard: int, n_hosts: int, **kwargs) -> None:
        world = args[0]
        host_of = shard_of(world.n, n_hosts)
        super().__init__(*args, transport=HostTransport(host_of, shard, n_hosts), **kwargs)
        self.shard = shard
        self.host_of = host_of
        self.local = [mid for mid in range(world.n) if host_of[mid] == shard]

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
        awake, self._awake = sorted(self._awake), set()
        modules, host_of, me = self.modules, self.host_of, self.shard
        for mid in awake:
            if host_of[mid] != me:
                continue  # woken by a move it sensed; its own host wakes it too
            m = modules[mid]
            if m.until <= t:
                self.turn(m)
            else:
                self._awake.add(mid)
        requests, self._requests = self._requests, []
        return requests

    def apply(self, t: int, decisions: list) -> None:
        """Replay the authority's decisions of round ``t`` on the replica, in order,
        then end the step (completing the delayed moves due in it)."""
        authority = self.authority
        for mid, face, kind, b, duration, denied in decisions:
            why = authority.request(mid, face, kind, b, duration)
            if (why is not None) != bool(denied):
                raise FabricError(
                    f"host {self.shard + 1}: replica diverged at step {t} (module {mid}: "
                    f"{'granted' if why is None else why} here, "
                    f"{'denied' if denied else 'granted'} by the authority)"
                )
            if denied:
                self._notify(mid, DENIED)
        authority.end_step(t)

    def message_counters(self) -> dict[str, int]:
        c = self.counters()
        return {k: c[k] for k in MESSAGE_COUNTERS}
