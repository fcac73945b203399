"""A simulation run: world, runtime, monitors, trace and metrics wired together.

The run ends at the first step ``T`` at which the distance travelled (the mean
``x`` of all modules minus its value at step 0) reaches the goal ``D``, when
``max_steps`` is reached, or when the progress watchdog sees no move for
``watchdog`` steps (a deadlock, reported with the stuck L-groups).
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..checks.monitors import InvariantMonitor, Violation
from ..heap import settled
from ..output.trace import TraceWriter
from ..physics.lattice import unpack
from ..physics.world import World
from ..roles import orders as o
from ..roles.lmain import LMain
from ..runtime import MODELS
from ..transport import Faults
from .builders import Layout

MEASURED = frozenset({"wall_seconds", "peak_rss_bytes", "messages_per_second", "moves_per_second"})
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


def peak_rss_bytes() -> int:
    """Peak resident memory of this process so far."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


@dataclass
class Outcome:
    """What a run produced."""

    metrics: dict[str, Any]
    violations: list[Violation] = field(default_factory=list)
    deadlock: dict[str, Any] | None = None


class Simulation:
    """One run of a layout under one execution model."""

    def __init__(
        self,
        layout: Layout,
        *,
        algorithm: str = "robomotion",
        model: str = "serial",
        seed: int = 0,
        goal: int | None = None,
        max_steps: int = 100_000,
        faults: Faults | None = None,
        monitor_every: int = 1,
        watchdog: int = 200,
        trace_path: str | None = None,
        scenario: dict[str, Any] | None = None,
        convex_transitions: bool = False,
        runtime_options: dict[str, Any] | None = None,
        progress: Callable[[int, float], None] | None = None,
    ) -> None:
        if model not in MODELS:
            raise ValueError(f"unknown execution model {model!r}; choose from {sorted(MODELS)}")
        self.layout = layout
        self.algorithm = algorithm
        self.model = model
        self.seed = seed
        self.goal = goal
        self.max_steps = max_steps
        self.faults = faults or Faults()
        self.monitor_every = monitor_every
        self.watchdog = watchdog
        self.trace_path = trace_path
        self.scenario = scenario or {}
        self.progress = progress
        self.world = World(layout.cells)
        self.runtime = MODELS[model](
            self.world,
            layout.roles,
            seed=seed,
            faults=self.faults,
            convex_transitions=convex_transitions,
            **(runtime_options or {}),
        )

    async def run(self) -> Outcome:
        world, rt = self.world, self.runtime
        n = world.n
        started = time.perf_counter()
        monitor = InvariantMonitor(world.occ, n) if self.monitor_every > 0 else None
        violations: list[Violation] = list(monitor.initial_check()) if monitor else []
        trace = TraceWriter(self.trace_path, self.seed, self.scenario) if self.trace_path else None
        try:
            if trace is not None:
                trace.init(
                    [[i, *unpack(world.pos[i]), r.name] for i, r in enumerate(self.layout.roles)]
                )
            with settled():
                rt.start()
                rt.role_changes.clear()
                x0 = world.sum_x
                target = None if self.goal is None else self.goal * n
                pending: set[int] = set()
                idle = 0
                reached = False
                deadlock = None
                authority = rt.authority
                t = 0
                while t < self.max_steps:
                    moves = await rt.advance()
                    t = rt.t
                    changed = authority.take_changed()
                    if trace is not None:
                        if moves:
                            trace.step(t, [_record(m) for m in moves])
                        if rt.role_changes:
                            trace.roles(t, rt.role_changes)
                    if rt.role_changes:
                        rt.role_changes = []
                    reached = target is not None and world.sum_x - x0 >= target
                    if monitor is not None:
                        pending |= changed
                        if reached or t % self.monitor_every == 0:
                            violations.extend(monitor.check(t, pending))
                            pending = set()
                    if self.progress is not None:
                        self.progress(t, (world.sum_x - x0) / n)
                    if reached:
                        break
                    idle = 0 if (moves or authority.in_flight) else idle + 1
                    if self.watchdog and idle >= self.watchdog:
                        deadlock = self.stuck_report(t)
                        break
            if monitor is not None and pending:
                violations.extend(monitor.check(t, pending))
            wall = time.perf_counter() - started
            metrics = self.metrics(t, (world.sum_x - x0) / n, reached, violations, wall)
            metrics["deadlock"] = deadlock is not None
            if trace is not None:
                # Measured times and memory differ from run to run: the trace keeps
                # only what the seed determines, so the same seed gives the same bytes.
                trace.end(t, {k: v for k, v in metrics.items() if k not in MEASURED})
                trace.close()
        except BaseException:
            if trace is not None:
                trace.abort()
            raise
        return Outcome(metrics, violations, deadlock)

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


def _record(m) -> list:
    rec = [m.mid, list(unpack(m.src)), list(unpack(m.dst)), m.kind]
    if m.partner >= 0:
        rec.append(m.partner)
    return rec
