"""A simulation run: world, runtime, monitors, trace and metrics wired together.

The run ends at the first step ``T`` at which the distance travelled (the mean
``x`` of all modules minus its value at step 0) reaches the goal ``D``, when
``max_steps`` is reached, or when the progress watchdog sees no move for
``watchdog`` steps (a deadlock, reported with the stuck L-groups).  A run with a
route (``runs/route.py``) measures the distance travelled along its legs instead,
and ends when the last leg is done.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import resource
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..checks.monitors import FrontSkewMonitor, InvariantMonitor, Violation
from ..checks.monitors.process import MonitorProcess
from ..heap import settled
from ..output.trace import TraceWriter
from ..physics.lattice import BITS, MASK, OFFSET, unpack
from ..physics.world import World
from ..roles import orders as o
from ..roles.lmain import LMain
from ..runtime import MODELS
from ..transport import Faults
from .builders import Layout
from .controller import Controller, TunnelOf, tunnel_of_cell
from .route import Route

MEASURED = frozenset(
    {
        "wall_seconds",
        "cpu_seconds",
        "checks_cpu_seconds",
        "peak_rss_bytes",
        "messages_per_second",
        "moves_per_second",
    }
)
MONITOR_PROCESS_MODULES = 20_000
"""From this many modules up, the invariant checks run in a process of their own, beside
the simulation, when the machine has a second core (the same violations, the same run)."""
BASELINE_RESULTS = frozenset({"stability"})
"""Violations that are a baseline's result, not a failure (SPEC 3): Waterflow is blind to
gravity, so how often it breaks the force limit is one of its figures."""


def succeeded(metrics: dict[str, Any]) -> bool:
    """Did the run reach its goal with no deadlock and no violation?  For a baseline
    (any algorithm but Robomotion), stability violations are counted, not failed."""
    if not metrics["reached"] or metrics["deadlock"]:
        return False
    if metrics.get("algorithm", "robomotion") == "robomotion":
        return metrics["violations"] == 0
    kinds = metrics.get("violations_by_kind", {})
    return all(k in BASELINE_RESULTS for k, v in kinds.items() if v)


def peak_rss_bytes(pid: int | str = "self") -> int:
    """Peak resident memory of process ``pid`` (this one by default) so far: its own
    high-water mark (``VmHWM``), which a new program starts afresh.  (``ru_maxrss``
    does not: a child forked from a large process inherits the parent's figure, so
    every process of a multi-host run would show the launcher's.)  ``getrusage``
    where there is no ``/proc``."""
    try:
        with open(f"/proc/{pid}/status", "rb") as f:
            for line in f:
                if line.startswith(b"VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


@dataclass
class Outcome:
    """What a run produced."""

    metrics: dict[str, Any]
    violations: list[Violation] = field(default_factory=list)
    deadlock: dict[str, Any] | None = None
    interrupted: bool = False  # stopped at a step boundary on request, before the end


@dataclass
class RunState:
    """What the step loop carries from one step to the next (a checkpoint saves it
    with the runtime and the monitors)."""

    x0: int  # the sum of the modules' x at step 0
    t: int = 0
    idle: int = 0  # steps since the latest move
    pending: set[int] = field(default_factory=set)  # cells changed since the last check
    violations: list[Violation] = field(default_factory=list)
    wall: float = 0.0  # wall seconds of the earlier sessions of a resumed run
    cpu: float = 0.0  # CPU seconds of this process in the earlier sessions of a resumed run
    route: Route | None = None  # the legs done and the current one (a run with a route)


class Simulation:
    """One run of a layout under one execution model."""

    def __init__(
        self,
        layout: Layout | None,
        *,
        algorithm: str = "robomotion",
        model: str = "serial",
        seed: int = 0,
        goal: int | None = None,
        max_steps: int = 100_000,
        faults: Faults | None = None,
        monitor_every: int = 1,
        watchdog: int = 200,
        heal_at: int = 0,
        trace_path: str | None = None,
        scenario: dict[str, Any] | None = None,
        convex_transitions: bool = False,
        runtime_options: dict[str, Any] | None = None,
        progress: Callable[[int, float], None] | None = None,
        control: Sequence[tuple[str, int | None, float | None]] = (),
        controller_options: dict[str, Any] | None = None,
        restore: dict[str, Any] | None = None,
        route: Sequence[tuple[str, int]] = (),
        monitor_process: bool | None = None,
    ) -> None:
        if model not in MODELS:
            raise ValueError(f"unknown execution model {model!r}; choose from {sorted(MODELS)}")
        self.layout = layout
        self.algorithm = algorithm
        self.model = model
        self.seed = seed
        self.route = [(d, int(length)) for d, length in route]  # legs instead of a goal along +x
        if self.route:
            goal = sum(length for _, length in self.route)
        self.goal = goal
        self.max_steps = max_steps
        self.faults = faults or Faults()
        self.monitor_every = monitor_every
        # The checks in a process of their own (None: from MONITOR_PROCESS_MODULES up).
        self.monitor_process = monitor_process
        self.watchdog = watchdog
        self.heal_at = heal_at  # the faults stop at the end of this step (0: never)
        self.trace_path = trace_path
        # The header must say what the run is measured against (``verify`` trusts
        # nothing else): without a scenario, record this simulation's own settings.
        self.scenario = scenario or {
            "convex_transitions": convex_transitions,
            "run": {
                "model": model,
                "seed": seed,
                "max_steps": max_steps,
                "goal": goal,
                "monitor_every": monitor_every,
                "watchdog": watchdog,
            },
            "faults": dataclasses.asdict(self.faults),
        }
        if route and scenario is None:
            self.scenario["route"] = [{"direction": d, "length": k} for d, k in self.route]
        self.progress = progress
        self.trace: TraceWriter | None = None  # opened by ``run`` unless given (a resume)
        self.checkpoints: Any = None  # ``save(simulation)`` every ``every`` steps, if set
        if restore is not None:
            # A run resumed from a checkpoint: its runtime (with the world), monitors
            # and step loop as they were at the checkpoint's step boundary.
            self.runtime = restore["runtime"]
            self.world = self.runtime.world
            self.monitor: InvariantMonitor | MonitorProcess | None = restore["monitor"]
            self.state: RunState | None = restore["state"]
            self.skew: FrontSkewMonitor | None = restore["skew"]
            self.controller = restore["controller"]
            self.control = restore["control"]  # the scheduled requests not yet made
            return
        if layout is None:
            raise ValueError("a simulation needs a layout, or the state to restore")
        self.world = World(layout.cells)
        self.runtime = MODELS[model](
            self.world,
            layout.roles,
            seed=seed,
            faults=self.faults,
            convex_transitions=convex_transitions,
            **(runtime_options or {}),
        )
        # The external controller (SPEC 6): it knows the tunnels of the start layout.
        pos = self.world.pos
        mains = [tunnel_of_cell(pos[i]) for i, r in enumerate(layout.roles) if r.name == "lmain"]
        tunnels = set(mains)
        self.controller = Controller(
            self.runtime,
            sorted(tunnels),
            tunnel_of=TunnelOf(self.world.pos),
            seed=seed,
            length=len(mains) // max(len(tunnels), 1),  # (its slices: L-groups a tunnel)
            **(controller_options or {}),
        )
        # Scheduled requests: (request, at step, at distance travelled), in order.
        self.control = sorted(control, key=lambda c: (c[1] is None, c[1] or 0, c[2] or 0.0))
        self.monitor = None
        self.state = None
        self.skew = None

    def saved(self) -> dict[str, Any]:
        """The state a checkpoint keeps (at a step boundary): ``Simulation(...,
        restore=saved)`` continues from it."""
        return {
            "runtime": self.runtime,
            "monitor": self.monitor,
            "state": self.state,
            "skew": self.skew,
            "controller": self.controller,
            "control": self.control,
            # the binary trace's encoder carries state from record to record
            "trace_encoder": self.trace.encoder() if self.trace is not None else None,
        }

    async def run(self, should_stop: Callable[[], bool] | None = None) -> Outcome:
        """Run to the goal, the step limit or a deadlock.  ``should_stop`` is asked
        at every step boundary (before the first step too): when it answers yes the
        run ends there, and its trace and metrics are marked incomplete."""
        world, rt = self.world, self.runtime
        n = world.n
        started = time.perf_counter()
        cpu_started = time.process_time()
        fresh = self.state is None
        if self.trace is None and self.trace_path:
            self.trace = TraceWriter(self.trace_path, self.seed, self.scenario)
        trace = self.trace
        if fresh:
            self.monitor = self._new_monitor() if self.monitor_every > 0 else None
        monitor = self.monitor  # (a monitor process is stopped on every path: ``finally``)
        initial = list(monitor.initial_check()) if fresh and monitor is not None else []
        if fresh and monitor is not None:
            self.skew = FrontSkewMonitor(world.pos, [r.name for r in self.layout.roles])
        skew = self.skew
        interrupted = False
        try:
            if trace is not None and fresh:
                trace.init(
                    [[i, *unpack(world.pos[i]), r.name] for i, r in enumerate(self.layout.roles)]
                )
            with settled():
                if fresh:
                    rt.start()
                    rt.role_changes.clear()
                    self.state = RunState(world.sum_x, violations=initial)
                    if self.route:
                        self.state.route = Route(self.route, n, (world.sum_x, _sum_y(world)))
                st = self.state
                assert st is not None
                x0 = st.x0
                violations = st.violations
                target = None if self.goal is None else self.goal * n
                route = st.route
                with_y = route is not None and route.needs_y
                reached = False
                deadlock = None
                authority = rt.authority
                controller, control = self.controller, self.control
                checkpoints = self.checkpoints
                t = st.t
                while t < self.max_steps:
                    if should_stop is not None and should_stop():
                        interrupted = True
                        if checkpoints is not None:
                            st.wall += time.perf_counter() - started
                            st.cpu += time.process_time() - cpu_started
                            started = time.perf_counter()
                            checkpoints.save(self)
                            cpu_started = time.process_time()
                        break
                    moves = await rt.advance()
                    t = st.t = rt.t
                    if route is not None:
                        reached = route.update(t, world.sum_x, _sum_y(world) if with_y else 0)
                        distance = route.distance
                    else:
                        distance = (world.sum_x - x0) / n
                    while control and _due(control[0], t, distance):
                        controller.request(control.pop(0)[0], t)
                    controller.step(t)
                    changed = authority.take_changed()
                    if trace is not None:
                        if moves:
                            trace.step(t, [_record(m) for m in moves])
                        if rt.role_changes:
                            trace.roles(t, rt.role_changes)
                    if rt.role_changes:
                        if skew is not None:
                            skew.update(rt.role_changes)
                        rt.role_changes = []
                    if route is None:
                        reached = target is not None and world.sum_x - x0 >= target
                    if monitor is not None:
                        st.pending |= changed
                        if reached or t % self.monitor_every == 0:
                            violations.extend(monitor.check(t, st.pending))
                            st.pending = set()
                    if self.progress is not None:
                        far = route.distance if route is not None else (world.sum_x - x0) / n
                        self.progress(t, far)
                    if reached:
                        break
                    st.idle = 0 if (moves or authority.in_flight) else st.idle + 1
                    if self.watchdog and st.idle >= self.watchdog:
                        deadlock = self.stuck_report(t)
                        break
                    if t == self.heal_at:
                        rt.heal()
                    if checkpoints is not None and t % checkpoints.every == 0:
                        st.wall += time.perf_counter() - started
                        st.cpu += time.process_time() - cpu_started
                        started = time.perf_counter()
                        checkpoints.save(self)
                        cpu_started = time.process_time()
            if monitor is not None and st.pending:
                violations.extend(monitor.check(t, st.pending))
            if isinstance(monitor, MonitorProcess):
                violations.extend(monitor.finish())  # (every check so far returned none)
            wall = st.wall + time.perf_counter() - started
            cpu = st.cpu + time.process_time() - cpu_started
            far = st.route.distance if st.route is not None else (world.sum_x - x0) / n
            metrics = self.metrics(t, far, reached, violations, wall)
            # The CPU of this process in the run, and of the checks' own process if they
            # ran in one (None: they ran in this one, and are in ``cpu_seconds``).
            metrics["cpu_seconds"] = cpu
            metrics["checks_cpu_seconds"] = (
                monitor.cpu_seconds if isinstance(monitor, MonitorProcess) else None
            )
            metrics["deadlock"] = deadlock is not None
            if st.route is not None:
                metrics["route"] = st.route.record()
            metrics["control"] = self.controller.records()
            # How far a tunnel's L-groups reach past the tunnel below (checks/monitors/skew.py).
            metrics["front_skew"] = skew.worst if skew is not None else None
            if interrupted:
                metrics["incomplete"] = True
            if trace is not None:
                # Measured times and memory differ from run to run: the trace keeps
                # only what the seed determines, so the same seed gives the same bytes.
                # (An interrupted run says so on the end record itself, not in its metrics.)
                determined = {
                    k: v for k, v in metrics.items() if k not in MEASURED and k != "incomplete"
                }
                trace.end(t, determined, incomplete=interrupted)
                trace.close()
        except BaseException:
            if trace is not None:
                trace.abort()
            raise
        finally:
            if isinstance(monitor, MonitorProcess):
                monitor.close()  # (already stopped unless the run failed)
        return Outcome(metrics, violations, deadlock, interrupted)

    def _new_monitor(self) -> InvariantMonitor | MonitorProcess:
        """The invariant checks of a fresh run: in a process of their own if asked, or
        (by default) for a large robot on a machine with a second core.  Not for a
        run that writes checkpoints (they keep the monitors' state), nor inside a
        daemonic worker (a soak's), which may start no process."""
        world = self.world
        wanted = self.monitor_process
        if wanted is None:
            wanted = world.n >= MONITOR_PROCESS_MODULES and (os.cpu_count() or 1) > 1
        if wanted and self.checkpoints is None and not multiprocessing.current_process().daemon:
            return MonitorProcess(world.occ, world.n)
        return InvariantMonitor(world.occ, world.n)

    def metrics(
        self, t: int, distance: float, reached: bool, violations: list[Violation], wall: float
    ) -> dict[str, Any]:
        rt = self.runtime
        a = rt.authority
        n = self.world.n
        c = rt.counters()
        by_kind: dict[str, int] = {}
        for v in violations:
            by_kind[v.kind] = by_kind.get(v.kind, 0) + 1
        goal = self.goal
        return {
            "algorithm": self.algorithm,
            "model": self.model,
            "seed": self.seed,
            "modules": n,
            "goal": goal,
            "steps": t,
            "distance": distance,
            "reached": reached,
            "steps_per_unit": (t / goal) if goal else None,
            "sam": a.actuations / (t * n) if t and n else 0.0,
            "actuations": a.actuations,
            **c,
            "moves_denied_by_reason": dict(sorted(a.denied.items())),
            "moves_by_kind": dict(sorted(a.kinds.items())),
            "violations": len(violations),
            "violations_by_kind": by_kind,
            "monitor_every": self.monitor_every,
            "wall_seconds": wall,
            "messages_per_second": c["messages_delivered"] / wall if wall > 0 else 0.0,
            "moves_per_second": a.granted / wall if wall > 0 else 0.0,
            "peak_rss_bytes": peak_rss_bytes(),
        }

    def stuck_report(self, t: int) -> dict[str, Any]:
        """The L-groups at the ends of the tunnels when progress stopped (read by
        the simulator for the report; no module sees this)."""
        stuck = []
        for m in self.runtime.modules:
            r = m.role
            if isinstance(r, LMain) and r.status != o.MIDDLE:
                stuck.append(
                    {
                        "module": m.id,
                        "cell": list(unpack(self.world.pos[m.id])),
                        "status": o.STATUS_NAMES[r.status],
                        "phase": r.phase,
                        "flags": r.flags,
                        "children_acknowledged": r.acks,
                    }
                )
        return {"step": t, "idle_steps": self.watchdog, "lgroups": stuck}


def _sum_y(world) -> int:
    """The sum of the modules' ``y`` (read from the positions: the world keeps only ``x``'s)."""
    return sum((c >> BITS) & MASK for c in world.pos) - OFFSET * len(world.pos)


def _due(entry: tuple[str, int | None, float | None], t: int, distance: float) -> bool:
    """Is a scheduled request due at step ``t``, ``distance`` travelled?"""
    _, at_step, at_distance = entry
    if at_step is not None:
        return t >= at_step
    return at_distance is not None and distance >= at_distance


def _record(m) -> list:
    rec = [m.mid, list(unpack(m.src)), list(unpack(m.dst)), m.kind]
    if m.partner >= 0:
        rec.append(m.partner)
    return rec
