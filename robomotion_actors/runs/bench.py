"""Benchmarks: plain functions that run one workload and return its figures.

Each returns a flat-ish ``dict`` of JSON-ready values; the ``robomotion bench``
commands print them.  Nothing here asserts a timing: figures are reported, and
the tests call these functions at tiny sizes only to check their keys and the
correctness checks they carry (the flood's distances).

- :func:`runtime_bench`: message throughput of the runtime, tokens relayed
  round a ring of idle actors; and the memory of an idle actor.
- :func:`flood_bench`: VisibleSim's ``distanceSC`` workload, a distance flood
  from a corner of a solid cube, in the asynchronous model in virtual time.
- :func:`authority_bench`: granted moves per second of the lattice authority,
  and the invariant monitors' cost per step at two robot sizes.
- :func:`cube_bench`: the Robomotion cube locomotion test through
  :class:`~robomotion_actors.runs.sim.Simulation`.
"""

from __future__ import annotations

import asyncio
import gc
import heapq
import statistics
import time
import tracemalloc
from typing import Any

from ..checks.monitors import InvariantMonitor
from ..heap import settled
from ..physics.authority import Authority
from ..physics.lattice import OFFSET, OPPOSITE, PX, PY, face_between, pack, unpack
from ..physics.world import World
from ..random_streams import stream
from ..roles.bench_roles import Flood, Relay
from ..runtime import AsynchronousRuntime, SerialRuntime, SynchronousRuntime
from ..runtime.asynchronous import TURN
from .builders import cube
from .sim import Simulation, peak_rss_bytes

RING_MODELS = {"serial": SerialRuntime, "synchronous": SynchronousRuntime}


def compiled_runtime() -> bool:
    """Is the runtime core the compiled build (``setup.py``), not pure Python?"""
    from ..runtime import base

    return not base.__file__.endswith(".py")


# -- runtime: tokens round a ring ---------------------------------------------------------
def ring(n: int) -> tuple[list[tuple[int, int, int]], list[int]]:
    """The cells of a closed ring of ``n`` modules (the border of a rectangle on
    the ground) in ring order, and for each the face towards the next one.
    ``n`` must be even (a lattice cycle is) and at least 4."""
    if n < 4 or n % 2:
        raise ValueError(f"a ring needs an even number of modules >= 4, got {n}")
    if n // 4 + 1 >= OFFSET:
        raise ValueError(f"a ring of {n} modules does not fit in the packed lattice")
    w = n // 4 + 1  # cells along x; the border of a w x h rectangle has 2(w + h) - 4 cells
    h = n // 2 + 2 - w
    cells = [(x, 0, 0) for x in range(w)]
    cells += [(w - 1, y, 0) for y in range(1, h)]
    cells += [(x, h - 1, 0) for x in range(w - 2, -1, -1)]
    cells += [(0, y, 0) for y in range(h - 2, 0, -1)]
    assert len(cells) == n
    packed = [pack(*c) for c in cells]
    out = [face_between(packed[i], packed[(i + 1) % n]) for i in range(n)]
    return cells, out


def idle_actor_bytes(n: int, model: str = "serial") -> dict[str, Any]:
    """Memory of ``n`` idle actors: the world entries, the modules, their roles
    and the runtime's per-module tables, measured with tracemalloc (the input
    cell list is built before tracing starts and is not counted).  Then every
    actor receives one message, and the memory is measured again: a module
    keeps its mailbox once it has had mail (``bytes_per_actor_after_mail``)."""
    cells, out = ring(n)
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        world = World(cells)
        roles = [Relay(f, hops=1) for f in out]
        runtime = RING_MODELS[model](world, roles)
        gc.collect()
        idle = tracemalloc.get_traced_memory()[0] - before
        runtime.start()  # every actor tells its neighbour one message
        runtime.step()
        gc.collect()
        mailed = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    del runtime, roles, world
    return {
        "actors": n,
        "bytes": idle,
        "bytes_per_actor": idle / n,
        "bytes_per_actor_after_mail": mailed / n,
    }


def _median_run(runs: list[dict[str, Any]], key: str) -> dict[str, Any]:
    """The run whose ``key`` is the median of ``runs`` (the lower middle one for an
    even count), with every run's ``key`` in order under ``<key>_runs``."""
    chosen = sorted(runs, key=lambda r: r[key])[(len(runs) - 1) // 2]
    if len(runs) > 1:
        chosen = {**chosen, f"{key}_runs": [r[key] for r in runs]}
    return chosen


def _relay_run(model: str, actors: int, messages: int, tokens: int, seed: int) -> dict[str, Any]:
    cells, out = ring(actors)
    hops = max(1, messages // tokens)
    gap = actors // tokens
    roles = [Relay(f, hops if i % gap == 0 and i // gap < tokens else 0) for i, f in enumerate(out)]
    world = World(cells)
    rt = RING_MODELS[model](world, roles, seed=seed)
    total = tokens * hops
    with settled():  # (as in a simulation run)
        started = time.perf_counter()
        rt.start()
        rt.step()  # the first turn of every actor (all idle but the token holders)
        first = time.perf_counter()
        cpu0 = time.process_time()
        warm_delivered, warm_turns = rt.delivered, rt.turns
        steps = 1
        while rt.delivered < total:
            before = rt.delivered
            rt.step()
            steps += 1
            if rt.delivered == before:
                raise RuntimeError(f"the relay stalled after {before} of {total} messages")
        cpu = time.process_time() - cpu0
        wall = time.perf_counter() - first
    delivered = rt.delivered - warm_delivered
    return {
        "model": model,
        "tokens": tokens,
        "hops_per_token": hops,
        "steps": steps,
        "messages_delivered": delivered,
        "messages_dropped": rt.dropped,
        "turns": rt.turns - warm_turns,
        "first_step_seconds": first - started,
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "messages_per_second": delivered / wall if wall > 0 else 0.0,
        "messages_per_cpu_second": delivered / cpu if cpu > 0 else 0.0,
    }


def runtime_bench(
    actors: int = 100_000,
    messages: int = 2_000_000,
    tokens: int = 1000,
    models: tuple[str, ...] = ("serial", "synchronous"),
    seed: int = 0,
    repeat: int = 1,
) -> dict[str, Any]:
    """Relay ``tokens`` tokens round a ring of ``actors`` modules until
    ``messages`` have been delivered (rounded down to a multiple of ``tokens``),
    in each execution model of ``models``; the first model's figures are the
    top-level ones, the others' are under their model's name.  The first step,
    in which every actor takes its initial turn, is timed apart
    (``first_step_seconds``), so ``messages_per_second`` is the steady relay
    rate.  ``peak_rss_bytes`` is read after the runs and before the memory of
    idle actors is measured with tracemalloc.  With ``repeat > 1`` each model
    runs that many times and reports its median run (by messages per second),
    with every run's rate under ``messages_per_second_runs``."""
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, got {repeat}")
    actors += actors % 2
    tokens = max(1, min(tokens, actors))
    head, *others = (
        _median_run(
            [_relay_run(m, actors, messages, tokens, seed) for _ in range(repeat)],
            "messages_per_second",
        )
        for m in models
    )
    peak = peak_rss_bytes()  # before tracemalloc, whose own bookkeeping is large
    memory = idle_actor_bytes(actors, models[0])
    return {
        "benchmark": "runtime",
        "actors": actors,
        "repeat": repeat,
        **head,
        "bytes_per_actor": memory["bytes_per_actor"],
        "bytes_per_actor_after_mail": memory["bytes_per_actor_after_mail"],
        "idle_bytes": memory["bytes"],
        **{r["model"]: r for r in others},
        "peak_rss_bytes": peak,
        "compiled_runtime": compiled_runtime(),
    }


# -- flood: VisibleSim's distanceSC --------------------------------------------------------
class FloodRuntime(AsynchronousRuntime):
    """The asynchronous model for the flood: a module acts as soon as a message
    reaches it (no clock period, no phase), there is no initial idle turn (the
    source speaks from ``on_start``, as VisibleSim's ``startup``)."""

    def __init__(self, *args, first_turns: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        n = len(self.modules)
        self._period = [0.0] * n
        self._next_ok = [0.0] * n
        self.first_turns = first_turns

    def start(self) -> None:
        super().start()
        if not self.first_turns:
            self._heap = [e for e in self._heap if e[2] != TURN]
            heapq.heapify(self._heap)
            self._now_turns.clear()
            self._scheduled = bytearray(len(self.modules))


def flood_messages_without_correction(s: int) -> int:
    """Messages of a flood in which every module keeps its first distance: the
    source tells its 3 neighbours, every other module its neighbours but one.
    (Directed face links of an ``s``-cube, less one per non-source module.)"""
    links = 2 * 3 * s * s * (s - 1)
    return links - (s**3 - 1)


def bare_flood(size: int, *, seed: int = 0, latency: tuple[float, float] = (0.002, 0.0021)) -> dict:
    """The same flood as a bare heap loop over flat lists (no actors, no
    runtime): the floor that plain Python sets on this machine, for reference."""
    s = size
    n = s**3
    lo, span = latency[0], latency[1] - latency[0]
    rnd = stream(seed, "bench/bare-flood").random
    strides = (s * s, -s * s, s, -s, 1, -1)  # index = x * s * s + y * s + z

    def neighbours(i: int) -> list[int]:
        x, y, z = i // (s * s), i // s % s, i % s
        inside = (x < s - 1, x > 0, y < s - 1, y > 0, z < s - 1, z > 0)
        return [i + d for d, ok in zip(strides, inside, strict=True) if ok]

    started = time.perf_counter()
    links = [neighbours(i) for i in range(n)]
    dist = [1 << 30] * n
    dist[0] = 0
    heap = [(lo + span * rnd(), k, j, 0, 0) for k, j in enumerate(links[0])]
    heapq.heapify(heap)
    seq = len(heap)
    delivered = 0
    push, pop = heapq.heappush, heapq.heappop
    while heap:
        when, _, i, d, frm = pop(heap)
        delivered += 1
        d += 1
        if d < dist[i]:
            dist[i] = d
            for j in links[i]:
                if j != frm:
                    push(heap, (when + lo + span * rnd(), seq, j, d, i))
                    seq += 1
    wall = time.perf_counter() - started
    ok = all(dist[i] == i // (s * s) + i // s % s + i % s for i in range(n))
    return {"messages_delivered": delivered, "wall_seconds": wall, "distances_ok": ok}


def run_flood(
    size: int,
    *,
    seed: int = 0,
    latency: tuple[float, float] = (0.002, 0.0021),
    first_turns: bool = False,
) -> tuple[FloodRuntime, dict[str, Any]]:
    """Flood distances from cell ``(0, 0, 0)`` of a solid cube of side ``size``
    until no event is left; return the runtime (its roles hold the distances)
    and the timings.

    Virtual time is in seconds: each message takes a delay uniform in
    ``latency`` (2000 to 2100 microseconds by default), so the whole flood fits
    in the first time step ``(0, 1]`` and ``advance()`` runs once (it is called
    until no event is left, whatever the latency)."""
    s = size
    cells = [(x, y, z) for x in range(s) for y in range(s) for z in range(s)]
    roles = [Flood(source=(c == (0, 0, 0))) for c in cells]
    rt = FloodRuntime(World(cells), roles, seed=seed, latency=latency, first_turns=first_turns)

    async def drive() -> int:
        steps = 0
        while rt.events_left:
            await rt.advance()
            steps += 1
        return steps

    with settled():  # (as in a simulation run)
        started, cpu0 = time.perf_counter(), time.process_time()
        rt.start()
        steps = asyncio.run(drive())
        wall, cpu = time.perf_counter() - started, time.process_time() - cpu0
    return rt, {"steps": steps, "wall_seconds": wall, "cpu_seconds": cpu}


def flood_bench(
    size: int,
    *,
    seed: int = 0,
    latency: tuple[float, float] = (0.002, 0.0021),
    first_turns: bool = False,
    reference: bool = False,
    repeat: int = 1,
) -> dict[str, Any]:
    """The flood of :func:`run_flood`, its figures, and a check of the final
    distances against the Manhattan distance from the corner.  With
    ``reference``, also the same flood as a bare heap loop (:func:`bare_flood`),
    run after the peak memory is read.  With ``repeat > 1`` the flood (and the
    bare loop) run that many times; the timings are the median run's, every
    run's wall time is under ``wall_seconds_runs`` (each run delivers the same
    messages: the flood is deterministic)."""
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, got {repeat}")
    timings = []
    for _ in range(repeat):
        rt = None  # (the previous run's world and actors are freed before the next is built)
        rt, timing = run_flood(size, seed=seed, latency=latency, first_turns=first_turns)
        timings.append(timing)
    timing = _median_run(timings, "wall_seconds")
    world = rt.world
    wrong = sum(1 for m in rt.modules if m.role.dist != sum(unpack(world.pos[m.id])))
    improvements = sum(m.role.updates for m in rt.modules)
    wall, cpu = timing["wall_seconds"], timing["cpu_seconds"]
    result: dict[str, Any] = {
        "benchmark": "flood",
        "repeat": repeat,
        "size": size,
        "modules": world.n,
        "seed": seed,
        "latency": list(latency),
        "first_turns": first_turns,
        "messages_sent": rt.sent,
        "messages_delivered": rt.delivered,
        "messages_if_no_correction": flood_messages_without_correction(size),
        "corrections": improvements - (world.n - 1),
        "turns": rt.turns,
        "steps": timing["steps"],
        "simulated_seconds": rt.last_event,
        "wall_seconds": wall,
        **({"wall_seconds_runs": timing["wall_seconds_runs"]} if repeat > 1 else {}),
        "cpu_seconds": cpu,
        "messages_per_second": rt.delivered / wall if wall > 0 else 0.0,
        "messages_per_cpu_second": rt.delivered / cpu if cpu > 0 else 0.0,
        "distances_ok": wrong == 0,
        "wrong_distances": wrong,
        "peak_rss_bytes": peak_rss_bytes(),
        "compiled_runtime": compiled_runtime(),
    }
    if reference:
        bare = _median_run(
            [bare_flood(size, seed=seed, latency=latency) for _ in range(repeat)], "wall_seconds"
        )
        result["bare_loop_messages"] = bare["messages_delivered"]
        result["bare_loop_seconds"] = bare["wall_seconds"]
        if repeat > 1:
            result["bare_loop_seconds_runs"] = bare["wall_seconds_runs"]
        result["bare_loop_messages_per_second"] = (
            bare["messages_delivered"] / bare["wall_seconds"] if bare["wall_seconds"] > 0 else 0.0
        )
    return result


# -- authority and monitors ----------------------------------------------------------------
def _topped_cube(s: int) -> tuple[list[tuple[int, int, int]], list[int]]:
    """A solid ``s``-cube with movers on its top face: one module at every even
    ``(x, y)`` with ``x + 1, y + 1 < s``, at height ``s``.  A mover slides to
    ``+x`` or ``+y`` (a cell only it can reach) and back, always over the top
    face, so every move is legal.  Returns the cells and the mover ids."""
    cells = [(x, y, z) for x in range(s) for y in range(s) for z in range(s)]
    first = len(cells)
    cells += [(x, y, s) for x in range(0, s - 1, 2) for y in range(0, s - 1, 2)]
    return cells, list(range(first, len(cells)))


class _Shuttle:
    """Moves each mover out (``+x`` or ``+y``, at random) and back."""

    __slots__ = ("back", "rng")

    def __init__(self, seed: int) -> None:
        self.back: dict[int, int] = {}
        self.rng = stream(seed, "bench/authority")

    def faces(self, movers: list[int]) -> list[tuple[int, int]]:
        back, r = self.back, self.rng.random
        plan = []
        for mid in movers:
            face = back.pop(mid, -1)
            if face < 0:
                face = PX if r() < 0.5 else PY
                back[mid] = OPPOSITE[face]
            plan.append((mid, face))
        return plan


def _authority_rate(s: int, moves: int, seed: int) -> dict[str, Any]:
    cells, movers = _topped_cube(s)
    world = World(cells)
    authority = Authority(world)
    shuttle = _Shuttle(seed)
    steps = max(1, moves // len(movers))
    plans = [shuttle.faces(movers) for _ in range(steps)]  # drawn before timing
    request = authority.request
    started = time.perf_counter()
    for t, plan in enumerate(plans, 1):
        authority.begin_step(t)
        for mid, face in plan:
            request(mid, face)
        authority.end_step(t)
        authority.take_changed()
    wall = time.perf_counter() - started
    return {
        "size": s,
        "movers": len(movers),
        "requests": steps * len(movers),
        "moves_granted": authority.granted,
        "moves_denied": sum(authority.denied.values()),
        "wall_seconds": wall,
        "moves_per_second": authority.granted / wall if wall > 0 else 0.0,
    }


def _monitor_cost(s: int, per_step: int, steps: int, seed: int) -> dict[str, Any]:
    cells, movers = _topped_cube(s)
    if per_step > len(movers):
        raise ValueError(f"{per_step} moves per step, but a {s}-cube has {len(movers)} movers")
    world = World(cells)
    authority = Authority(world)
    shuttle = _Shuttle(seed)
    pick = stream(seed, "bench/monitor-pick")
    started = time.perf_counter()
    monitor = InvariantMonitor(world.occ, world.n)
    found = list(monitor.initial_check())
    build = time.perf_counter() - started
    # Movers that are out must come back: choose among those at home and those out.
    costs = []
    for t in range(1, steps + 1):
        out = list(shuttle.back)
        home = [m for m in movers if m not in shuttle.back] if len(out) < len(movers) else []
        chosen = out[:per_step]
        if len(chosen) < per_step:
            chosen += pick.sample(home, min(per_step - len(chosen), len(home)))
        authority.begin_step(t)
        for mid, face in shuttle.faces(chosen):
            authority.request(mid, face)
        authority.end_step(t)
        changed = authority.take_changed()
        t0 = time.perf_counter()
        found += monitor.check(t, changed)
        costs.append(time.perf_counter() - t0)
    return {
        "size": s,
        "modules": world.n,
        "moves_per_step": per_step,
        "steps": steps,
        "moves_granted": authority.granted,
        "violations": len(found),
        "monitor_build_seconds": build,
        "monitor_us_per_step_mean": 1e6 * statistics.fmean(costs),
        "monitor_us_per_step_median": 1e6 * statistics.median(costs),
        "monitor_us_per_move": 1e6 * sum(costs) / max(1, authority.granted),
    }


def authority_bench(
    *,
    sizes: tuple[int, ...] = (10, 40),
    moves: int = 400_000,
    moves_per_step: int = 25,
    monitor_steps: int = 2000,
    seed: int = 0,
) -> dict[str, Any]:
    """Granted moves per second of the authority alone (movers sliding out and
    back on the top face of the largest cube), and the invariant monitors' cost
    per step at each size for the same ``moves_per_step``."""
    rate = _authority_rate(max(sizes), moves, seed)
    monitors = {str(s): _monitor_cost(s, moves_per_step, monitor_steps, seed) for s in sizes}
    small, large = monitors[str(min(sizes))], monitors[str(max(sizes))]
    return {
        "benchmark": "authority",
        **rate,
        "monitor": monitors,
        # Medians: a mean also carries the garbage collector's occasional full
        # passes, which cost more in a larger heap and land in some step or other.
        "monitor_cost_ratio_large_to_small": (
            large["monitor_us_per_step_median"] / small["monitor_us_per_step_median"]
        ),
        "monitor_cost_ratio_of_means": (
            large["monitor_us_per_step_mean"] / small["monitor_us_per_step_mean"]
        ),
        "peak_rss_bytes": peak_rss_bytes(),
    }


# -- the cube locomotion test ----------------------------------------------------------------
def cube_bench(
    size: int,
    *,
    model: str = "serial",
    monitor_every: int = 1,
    seed: int = 0,
    max_steps: int = 100_000,
) -> dict[str, Any]:
    """Run the Robomotion cube test (SPEC 7) and return its figures."""
    sim = Simulation(
        cube(size),
        model=model,
        seed=seed,
        goal=size - 1,
        max_steps=max_steps,
        monitor_every=monitor_every,
    )
    outcome = asyncio.run(sim.run())
    m = outcome.metrics
    keys = (
        "model",
        "seed",
        "modules",
        "goal",
        "steps",
        "reached",
        "distance",
        "steps_per_unit",
        "sam",
        "actuations",
        "messages_sent",
        "messages_delivered",
        "moves_granted",
        "moves_denied",
        "violations",
        "deadlock",
        "monitor_every",
        "wall_seconds",
        "messages_per_second",
        "moves_per_second",
        "peak_rss_bytes",
    )
    return {
        "benchmark": "cube",
        "size": size,
        **{k: m[k] for k in keys},
        "compiled_runtime": compiled_runtime(),
    }


# -- where a run's checks spend their time ---------------------------------------------------
class _TimedMonitor(InvariantMonitor):
    """The in-process monitor, with the time of each of its three checks summed."""

    __slots__ = ("seconds", "cells")

    def __init__(self, occ, n: int) -> None:
        super().__init__(occ, n)
        self.seconds = dict.fromkeys(("conservation", "connectivity", "stability"), 0.0)
        self.cells = 0  # changed cells checked, summed over the checks

    def check(self, step: int, changed) -> list:
        cells = changed if isinstance(changed, set | frozenset) else set(changed)
        self.cells += len(cells)
        found: list = []
        for name in self.seconds:  # (in InvariantMonitor's order)
            started = time.perf_counter()
            found += getattr(self, name).check(step, cells)
            self.seconds[name] += time.perf_counter() - started
        self.violations.extend(found)
        self.checks += 1
        return found


class _TimedSimulation(Simulation):
    def _new_monitor(self) -> _TimedMonitor:
        return _TimedMonitor(self.world.occ, self.world.n)


def monitors_bench(
    size: int, *, monitor_every: int = 10, max_steps: int = 200, seed: int = 1
) -> dict[str, Any]:
    """A serial cube run (the monitors in this process), with the seconds each invariant
    check took: the share of the run the checks cost."""
    sim = _TimedSimulation(
        cube(size),
        seed=seed,
        goal=size - 1,
        max_steps=max_steps,
        monitor_every=monitor_every,
    )
    started = time.perf_counter()
    outcome = asyncio.run(sim.run())
    wall = time.perf_counter() - started
    monitor = sim.monitor
    assert isinstance(monitor, _TimedMonitor)
    checks = sum(monitor.seconds.values())
    return {
        "benchmark": "monitors",
        "size": size,
        "modules": sim.world.n,
        "steps": outcome.metrics["steps"],
        "monitor_every": monitor_every,
        "checks": monitor.checks,
        "changed_cells_checked": monitor.cells,
        "violations": len(outcome.violations),
        "wall_seconds": wall,
        "check_seconds": {k: round(v, 3) for k, v in monitor.seconds.items()},
        "check_share": checks / wall if wall > 0 else 0.0,
        "compiled_runtime": compiled_runtime(),
        "peak_rss_bytes": peak_rss_bytes(),
    }


__all__ = [
    "FloodRuntime",
    "authority_bench",
    "bare_flood",
    "compiled_runtime",
    "cube_bench",
    "flood_bench",
    "flood_messages_without_correction",
    "idle_actor_bytes",
    "monitors_bench",
    "ring",
    "run_flood",
    "runtime_bench",
]
