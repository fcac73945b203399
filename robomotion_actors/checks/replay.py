"""Independent replay of a trace against SPEC 2 (moves) and SPEC 3 (invariants).

The move rules are written here again, with plain ``(x, y, z)`` tuples, and share
nothing with the lattice authority.  The replay starts from the ``init``
positions, applies each step's moves in the recorded order (each checked against
the state the previous ones left), runs the invariant monitors on the
configuration at the end of every step, and recomputes the metrics of SPEC 7.

Problems of the file itself (unreadable, malformed lines or records, records out
of order, an impossible ``init``) raise ``TraceError``.  Problems of the run
(illegal moves, violated invariants, metrics that do not match the replay) are
returned in the summary, whose ``"ok"`` is true only if there are none.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

from ..output.trace import TraceError, numbered_records
from ..physics.lattice import pack
from .goal import ScenarioUnreadable, expectations
from .monitors import InvariantMonitor, Violation

Cell = tuple[int, int, int]

MAX_LISTED = 20
"""How many illegal moves and violations the summary lists in full."""

_UNITS: tuple[Cell, ...] = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
_DOWN: Cell = (0, 0, -1)
_ACTUATIONS = {"slide": 1, "convex": 1, "push": 2, "pull": 2}
_KINDS = ("connectivity", "stability", "conservation")


def _add(a: Cell, b: Cell) -> Cell:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a: Cell, b: Cell) -> Cell:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _perpendicular(d: Cell) -> Iterator[Cell]:
    return (e for e in _UNITS if e[0] * d[0] + e[1] * d[1] + e[2] * d[2] == 0)


class _Lattice:
    """The replayed world: who is where, in tuples, plus a packed mirror for the monitors."""

    def __init__(self, cells: list[Cell]) -> None:
        self.pos = list(cells)
        self.occ = {c: i for i, c in enumerate(cells)}
        self.packed = {pack(*c): i for i, c in enumerate(cells)}
        self.sum_x = sum(c[0] for c in cells)
        self.sum_y = sum(c[1] for c in cells)  # (for a route with legs along y)

    def occupied(self, p: Cell, movers: tuple[int, ...]) -> bool:
        """SPEC 2's ``occ(p)``: ``p`` holds a module not taking part in this move."""
        mid = self.occ.get(p)
        return mid is not None and mid not in movers

    def surface(self, c: Cell, d: Cell, movers: tuple[int, ...]) -> bool:
        """Whether a module in ``c`` has a surface to slide along ``d`` (two modules or ground)."""
        target = _add(c, d)
        for e in _perpendicular(d):
            if self.occupied(_add(c, e), movers) and self.occupied(_add(target, e), movers):
                return True
            if e == _DOWN and c[2] == 0:
                return True
        return False

    def move(self, mid: int, dest: Cell, changed: set[int]) -> None:
        src = self.pos[mid]
        del self.occ[src]
        del self.packed[pack(*src)]
        self.occ[dest] = mid
        self.packed[pack(*dest)] = mid
        self.pos[mid] = dest
        self.sum_x += dest[0] - src[0]
        self.sum_y += dest[1] - src[1]
        changed.add(pack(*src))
        changed.add(pack(*dest))


def _judge_free(
    world: _Lattice, mid: int, src: Cell, dest: Cell, kind: str, busy: set[int], convex: bool
) -> tuple[str | None, list[tuple[int, Cell]]]:
    """Check a slide or a convex transition (the mover carries nobody).

    Returns the reason the move is illegal (``None`` if legal) and the relocations
    to apply, in order.  The relocations are empty when the move cannot even be
    carried out as recorded (module not where the trace says, a cell taken, below
    the ground); an otherwise illegal move (no surface, a second move in a step,
    convex without the option) is still carried out, so the replay stays in step
    with the trace.
    """
    c = world.pos[mid]
    if src != c:
        return f"module {mid} is at {list(c)}, not at {list(src)}", []
    if dest[2] < 0:
        return f"target {list(dest)} is below the ground", []
    if dest in world.occ:
        return f"target {list(dest)} holds module {world.occ[dest]}", []
    reasons = []
    if mid in busy:
        reasons.append(f"module {mid} already took part in a move this step")
    d = _sub(dest, c)
    if kind == "slide":
        if d not in _UNITS:
            return f"slide by {list(d)} is not a unit axis step", []
        if not world.surface(c, d, (mid,)):
            reasons.append("no surface to slide on")
        return ("; ".join(reasons) or None), [(mid, dest)]

    if not convex:
        reasons.append("convex transitions are not enabled in this scenario")
    axes = [i for i in range(3) if d[i]]
    if len(axes) != 2 or any(abs(d[i]) != 1 for i in axes):
        return f"convex move by {list(d)} is not two perpendicular unit steps", []
    a, b = (tuple(d[j] if j == i else 0 for j in range(3)) for i in axes)
    around = False
    for pivot, via in ((a, b), (b, a)):
        through = _add(c, via)
        if world.occupied(_add(c, pivot), (mid,)) and through[2] >= 0 and through not in world.occ:
            around = True
    if not around:
        reasons.append("no module to turn around with an empty cell beside it")
    return ("; ".join(reasons) or None), [(mid, dest)]


def _judge_carry(
    world: _Lattice,
    mid: int,
    src: Cell,
    dest: Cell,
    kind: str,
    partner: int,
    busy: set[int],
) -> tuple[str | None, list[tuple[int, Cell]]]:
    """Check a push or pull (the mover carries its partner along ``d``)."""
    c = world.pos[mid]
    if src != c:
        return f"module {mid} is at {list(c)}, not at {list(src)}", []
    d = _sub(dest, c)
    if d not in _UNITS:
        return f"{kind} by {list(d)} is not a unit axis step", []
    if not 0 <= partner < len(world.pos) or partner == mid:
        return f"{kind} partner {partner} is not another module", []
    reasons = []
    if mid in busy:
        reasons.append(f"module {mid} already took part in a move this step")
    if partner in busy:
        reasons.append(f"partner {partner} already took part in a move this step")
    if kind == "push":
        if world.occ.get(dest) != partner:
            return f"push: module {partner} is not in {list(dest)}", []
        beyond = _add(dest, d)
        if beyond[2] < 0:
            return f"push: {partner} would go below the ground to {list(beyond)}", []
        if beyond in world.occ:
            return f"push: {list(beyond)} holds module {world.occ[beyond]}", []
        steps = [(partner, beyond), (mid, dest)]
    else:
        behind = _sub(c, d)
        if world.occ.get(behind) != partner:
            return f"pull: module {partner} is not in {list(behind)}", []
        if dest[2] < 0:
            return f"target {list(dest)} is below the ground", []
        if dest in world.occ:
            return f"target {list(dest)} holds module {world.occ[dest]}", []
        steps = [(mid, dest), (partner, c)]
    if not world.surface(c, d, (mid, partner)):
        reasons.append(f"no surface for the {kind}")
    return ("; ".join(reasons) or None), steps


def _parse_move(move: list[Any]) -> tuple[int, Cell, Cell, str, int | None]:
    """The fields of one recorded move (its shape was checked by the trace reader)."""
    mid, src, dest, kind = move[:4]
    partner = move[4] if kind in ("push", "pull") else None
    return mid, (src[0], src[1], src[2]), (dest[0], dest[1], dest[2]), kind, partner


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _multiples(k: int, lo: int, hi: int) -> int:
    """How many steps ``t`` in ``lo..hi`` have ``t % k == 0`` (none if the range is empty)."""
    return max(0, hi // k - (lo - 1) // k) if hi >= lo else 0


def verify_trace(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Replay a trace and report whether it is legal, violation-free and consistent.

    The summary holds ``ok``; ``complete`` (false when the end record says the run
    was stopped early: then everything present is checked, and a legal and
    consistent trace is still ``ok``); ``steps`` (T, the end record's step),
    ``moves``, ``actuations`` (push and pull count 2) and ``distance`` (mean x at
    the end minus mean x at init) as replayed; ``modules``; ``goal`` and
    ``reached_at`` (the first step at which the distance reached the goal);
    ``illegal_count`` and the first ``illegal_moves`` (step, index in the step,
    module, reason); ``violations``, per kind the number of time steps ``0..T`` at
    whose end the invariant fails (a step the trace leaves out keeps the
    configuration of the step before); the ``first_violations``; ``recomputed``,
    every figure of the end metrics as the replay finds it; and
    ``metrics_mismatch``, one entry for each figure the end record states (or
    must state) that the replay contradicts.

    The run's violations as the simulator counts them (``recomputed``'s
    ``violations``) are those of the steps its monitors sampled: step 0, every
    ``monitor_every``-th step, the step the goal was reached, and the last step if
    it moved since the last sample.  A Robomotion trace with any violation is not
    ``ok``; a baseline's (``algorithm`` other than ``robomotion``) stability
    violations are its result and must only be counted right, but connectivity and
    conservation violations make it not ``ok`` (as they fail its run).
    """
    name = os.fspath(path)
    records = numbered_records(name)
    _, header = next(records)  # the reader guarantees a header, then an init
    _, init = next(records)
    cells = [(m[1], m[2], m[3]) for m in sorted(init["modules"])]
    n = len(cells)
    scenario = header["scenario"]
    try:
        expect = expectations(scenario, n)
    except ScenarioUnreadable as e:
        for _ in records:  # the file's own errors come first, as for every reader
            pass
        raise TraceError(f"{name}: {e}") from None
    convex = scenario.get("convex_transitions") is True
    world = _Lattice(cells)
    far = expect.tracker(world.sum_x, world.sum_y)  # the goal: along +x, or a route's legs
    monitor = InvariantMonitor(world.packed, n)
    every = expect.monitor_every

    illegal: list[dict[str, Any]] = []
    illegal_count = 0
    moves = actuations = 0
    by_kind: dict[str, int] = {}
    counts = dict.fromkeys(_KINDS, 0)
    sampled = dict.fromkeys(_KINDS, 0)  # the violations as the run's monitors saw them
    first: list[Violation] = []
    failing: set[str] = set()  # kinds violated by the configuration as it stands
    last_t = 0
    last_moved = 0  # the last step with a move
    unsampled_moves = False  # moves since the monitors' last sample
    reached_at: int | None = None
    after_goal: int | None = None  # a step recorded after the goal was reached
    end: dict[str, Any] = {}

    def tally(found: list[Violation]) -> None:
        nonlocal failing
        failing = {v.kind for v in found}
        for kind in failing:
            counts[kind] += 1
        first.extend(found[: MAX_LISTED - len(first)])

    def sample(times: int = 1) -> None:
        if every:
            for kind in failing:
                sampled[kind] += times

    tally(monitor.initial_check(0))
    sample()

    for _, record in records:
        kind = record["type"]
        if kind == "step":
            t = record["t"]
            # the omitted steps last_t+1 .. t-1 kept the previous configuration
            for k in failing:
                counts[k] += t - last_t - 1
            if every:
                skipped = _multiples(every, last_t + 1, t - 1)
                sample(skipped)
                unsampled_moves = unsampled_moves and not skipped
            if reached_at is not None and after_goal is None:
                after_goal = t
            busy: set[int] = set()
            changed: set[int] = set()
            for index, move in enumerate(record["moves"]):
                mid, src, dest, how, partner = _parse_move(move)
                if partner is None:
                    reason, steps = _judge_free(world, mid, src, dest, how, busy, convex)
                else:
                    reason, steps = _judge_carry(world, mid, src, dest, how, partner, busy)
                moves += 1
                actuations += _ACTUATIONS[how]
                by_kind[how] = by_kind.get(how, 0) + 1
                if reason is not None:
                    illegal_count += 1
                    if len(illegal) < MAX_LISTED:
                        illegal.append({"step": t, "index": index, "module": mid, "reason": reason})
                for who, cell in steps:
                    world.move(who, cell, changed)
                    busy.add(who)
                busy.add(mid)
            tally(monitor.check(t, changed))
            if changed:
                last_moved = t
            now_reached = far.see(t, world.sum_x, world.sum_y)
            if now_reached:
                reached_at = t
            if every and (now_reached or t % every == 0):
                sample()
                unsampled_moves = False
            else:
                unsampled_moves = unsampled_moves or bool(changed)
            last_t = t
        elif kind == "end":
            end = record
        # roles records change nothing physical

    complete = end.get("incomplete") is not True
    steps_total = end["t"]
    for k in failing:
        counts[k] += steps_total - last_t
    if every:
        skipped = _multiples(every, last_t + 1, steps_total)
        sample(skipped)
        if unsampled_moves and not skipped:
            sample()
    metrics = end["metrics"]
    recomputed = _recomputed(
        header,
        scenario,
        expect,
        steps_total,
        far,
        reached_at,
        actuations,
        by_kind,
        sampled,
    )
    mismatch = _mismatches(metrics, recomputed, scenario, n)
    if expect.route and "route" not in metrics:
        why = "a run with a route states each leg and when it was done"
        mismatch.append({"metric": "route", "recorded": None, "replayed": far.legs(), "why": why})
    if reached_at is not None and (after_goal is not None or steps_total != reached_at):
        mismatch.append(
            {
                "metric": "T",
                "recorded": steps_total,
                "replayed": reached_at,
                "why": "the run must end at the first step at which the goal is reached",
            }
        )
    mismatch += _ending_mismatches(metrics, scenario, complete, reached_at, steps_total, last_moved)
    violated = any(v for kind, v in counts.items() if v and not expect.allows(kind))
    return {
        "ok": not illegal_count and not violated and not mismatch,
        "complete": complete,
        "steps": steps_total,
        "moves": moves,
        "actuations": actuations,
        "distance": far.distance,
        "modules": n,
        "goal": expect.goal,
        "reached_at": reached_at,
        "illegal_count": illegal_count,
        "illegal_moves": illegal,
        "violations": counts,
        "first_violations": [
            {
                "step": v.step,
                "kind": v.kind,
                "count": len(v.modules),
                "modules": list(v.modules[:MAX_LISTED]),
                "detail": v.detail,
            }
            for v in first
        ],
        "recomputed": recomputed,
        "metrics_mismatch": mismatch,
    }


REQUIRED = (
    "steps",
    "reached",
    "distance",
    "actuations",
    "sam",
    "moves_granted",
    "modules",
    "goal",
    "violations",
)
"""Figures every end record must state (and the replay recomputes)."""


def _recomputed(
    header: dict[str, Any],
    scenario: dict[str, Any],
    expect: Any,
    t: int,
    far: Any,
    reached_at: int | None,
    actuations: int,
    by_kind: dict[str, int],
    sampled: dict[str, int],
) -> dict[str, Any]:
    """The end metrics that the trace alone determines, as the simulator defines them."""
    n = expect.n
    run = scenario.get("run") if isinstance(scenario.get("run"), dict) else {}
    figures: dict[str, Any] = {
        "seed": header["seed"],
        "modules": n,
        "goal": expect.goal,
        "steps": t,
        "distance": far.distance,
        "reached": reached_at is not None,
        "steps_per_unit": t / expect.goal if expect.goal else None,
        "sam": actuations / (t * n) if t and n else 0.0,
        "actuations": actuations,
        "moves_granted": sum(by_kind.values()),
        "moves_by_kind": dict(sorted(by_kind.items())),
        "violations": sum(sampled.values()),
        "violations_by_kind": {k: v for k, v in sampled.items() if v},
        "monitor_every": expect.monitor_every,
    }
    if isinstance(run.get("model"), str):
        figures["model"] = run["model"]
    if expect.route:
        figures["route"] = far.legs()
    return figures


def _same(recorded: Any, value: Any) -> bool:
    if isinstance(value, bool) or value is None:
        return recorded is value
    if isinstance(value, float):
        ok = isinstance(recorded, int | float) and not isinstance(recorded, bool)
        return ok and abs(recorded - value) <= 1e-9 * max(1.0, abs(value))
    if isinstance(value, int):
        return _is_int(recorded) and recorded == value
    if isinstance(value, dict):
        return (
            isinstance(recorded, dict)
            and {k: v for k, v in recorded.items() if v != 0} == value
            and all(_is_int(v) for v in recorded.values())
        )
    return recorded == value


def _mismatches(
    metrics: dict[str, Any], recomputed: dict[str, Any], scenario: dict[str, Any], n: int
) -> list[dict[str, Any]]:
    out = []
    for key in REQUIRED:
        if key not in metrics:
            out.append(
                {
                    "metric": key,
                    "recorded": None,
                    "replayed": recomputed.get(key),
                    "why": "the end record does not state it",
                }
            )
    for key, value in recomputed.items():
        if key not in metrics or key == "moves_granted":
            continue
        if not _same(metrics[key], value):
            out.append({"metric": key, "recorded": metrics[key], "replayed": value})
    if "moves_granted" in metrics:
        granted, applied = metrics["moves_granted"], recomputed["moves_granted"]
        aborted = metrics.get("moves_aborted", 0)
        faults = scenario.get("faults") if isinstance(scenario.get("faults"), dict) else {}
        slow = faults.get("move_delay_max", 1) != 1
        run = scenario.get("run") if isinstance(scenario.get("run"), dict) else {}
        timed = run.get("model") in ("asynchronous", "wallclock")
        # A granted move is applied, aborted, or (slow moves, timed models) still under
        # way at the end: at most one per module.
        in_flight_max = n if slow or timed else 0
        ok = (
            _is_int(granted)
            and _is_int(aborted)
            and applied + aborted <= granted <= applied + aborted + in_flight_max
        )
        if not ok:
            out.append(
                {
                    "metric": "moves_granted",
                    "recorded": granted,
                    "replayed": applied,
                    "why": f"moves applied + aborted ({aborted}) + at most "
                    f"{in_flight_max} under way",
                }
            )
    return out


def _ending_mismatches(
    metrics: dict[str, Any],
    scenario: dict[str, Any],
    complete: bool,
    reached_at: int | None,
    t: int,
    last_moved: int,
) -> list[dict[str, Any]]:
    """How the run ended must be one of the ways a run ends: the goal, ``max_steps``,
    or the watchdog's deadlock (``watchdog`` steps without a move); or stopped early."""
    if not complete or reached_at is not None:
        return []
    run = scenario.get("run") if isinstance(scenario.get("run"), dict) else {}
    deadlock = metrics.get("deadlock")
    watchdog, max_steps = run.get("watchdog"), run.get("max_steps")
    if deadlock is True:
        if _is_int(watchdog) and t - last_moved < watchdog:
            return [
                {
                    "metric": "deadlock",
                    "recorded": True,
                    "replayed": False,
                    "why": f"the last move was at step {last_moved}, less than "
                    f"{watchdog} steps before the end at {t}",
                }
            ]
        return []
    if _is_int(max_steps) and t != max_steps:
        return [
            {
                "metric": "steps",
                "recorded": t,
                "replayed": max_steps,
                "why": "a run that neither reached its goal nor deadlocked ends at max_steps",
            }
        ]
    return []
