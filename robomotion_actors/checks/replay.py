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

from ..output.trace import FORMAT, MOVE_KINDS, VERSION, TraceError, numbered_records
from ..physics.lattice import pack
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


def _parse_move(move: Any, where: str, n: int) -> tuple[int, Cell, Cell, str, int | None]:
    """The fields of one recorded move; ``TraceError`` if its shape is wrong."""
    if not isinstance(move, list) or len(move) < 4:
        raise TraceError(f"{where}: a move must be [id, [x,y,z], [x,y,z], kind, ...]")
    mid, src, dest, kind = move[:4]
    if kind not in MOVE_KINDS:
        raise TraceError(f"{where}: unknown move kind {kind!r}")
    carry = kind in ("push", "pull")
    if len(move) != (5 if carry else 4):
        raise TraceError(f"{where}: a {kind} move has {5 if carry else 4} fields, not {len(move)}")
    partner = move[4] if carry else None
    if not _is_int(mid) or not 0 <= mid < n:
        raise TraceError(f"{where}: {mid!r} is not a module id")
    if carry and not _is_int(partner):
        raise TraceError(f"{where}: {partner!r} is not a module id")
    return mid, _cell(src, where), _cell(dest, where), kind, partner


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _cell(v: Any, where: str) -> Cell:
    if not isinstance(v, list) or len(v) != 3 or not all(_is_int(a) for a in v):
        raise TraceError(f"{where}: {v!r} is not a cell [x, y, z]")
    return (v[0], v[1], v[2])


def _read_init(record: dict[str, Any], where: str) -> list[Cell]:
    modules = record.get("modules")
    if not isinstance(modules, list) or not modules:
        raise TraceError(f"{where}: init has no modules")
    cells: dict[int, Cell] = {}
    taken: dict[Cell, int] = {}
    for entry in modules:
        if (
            not isinstance(entry, list)
            or len(entry) != 5
            or not all(_is_int(a) for a in entry[:4])
            or not isinstance(entry[4], str)
        ):
            raise TraceError(f"{where}: init module {entry!r} is not [id, x, y, z, role]")
        mid, x, y, z = entry[:4]
        if mid in cells:
            raise TraceError(f"{where}: module id {mid} appears twice in init")
        if z < 0:
            raise TraceError(f"{where}: module {mid} starts below the ground at {[x, y, z]}")
        if (x, y, z) in taken:
            raise TraceError(f"{where}: modules {taken[(x, y, z)]} and {mid} share {[x, y, z]}")
        cells[mid] = (x, y, z)
        taken[(x, y, z)] = mid
    if set(cells) != set(range(len(cells))):
        raise TraceError(f"{where}: module ids are not 0..{len(cells) - 1}")
    return [cells[i] for i in range(len(cells))]


def verify_trace(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Replay a trace and report whether it is legal and violation-free.

    The summary holds ``ok``; ``steps`` (T, the end record's step), ``moves``,
    ``actuations`` (push and pull count 2) and ``distance`` (mean x at the end minus
    mean x at init) as replayed; ``modules``; ``illegal_count`` and the first
    ``illegal_moves`` (step, index in the step, module, reason); ``violations``, per
    kind the number of time steps ``0..T`` at whose end the invariant fails (a step
    the trace leaves out keeps the configuration of the step before); the
    ``first_violations``; and ``metrics_mismatch``, for each of ``steps``,
    ``distance`` and ``actuations`` present in the end metrics that the replay
    contradicts (distance within 1e-9).
    """
    name = os.fspath(path)
    records = numbered_records(name)

    number, header = next(records, (0, None))
    if header is None:
        raise TraceError(f"{name}: empty trace")
    if header["type"] != "header":
        raise TraceError(f"{name}:{number}: the first record must be the header")
    if header.get("format") != FORMAT or header.get("version") != VERSION:
        raise TraceError(f"{name}:{number}: not a {FORMAT} version {VERSION} header")
    scenario = header.get("scenario")
    if not isinstance(scenario, dict) or "seed" not in header:
        raise TraceError(f"{name}:{number}: the header needs a seed and a scenario object")
    convex = scenario.get("convex_transitions") is True

    number, init = next(records, (number, None))
    if init is None or init["type"] != "init":
        raise TraceError(f"{name}:{number + (init is None)}: the second record must be init")
    cells = _read_init(init, f"{name}:{number}")
    n = len(cells)
    world = _Lattice(cells)
    start_x = world.sum_x
    monitor = InvariantMonitor(world.packed, n)

    illegal: list[dict[str, Any]] = []
    illegal_count = 0
    moves = actuations = 0
    counts = dict.fromkeys(_KINDS, 0)
    first: list[Violation] = []
    failing: set[str] = set()  # kinds violated by the configuration as it stands
    checked_t = 0  # the step whose end configuration ``failing`` describes
    last_t = 0
    end: dict[str, Any] | None = None

    def tally(found: list[Violation], t: int) -> None:
        nonlocal failing, checked_t
        failing = {v.kind for v in found}
        for kind in failing:
            counts[kind] += 1
        checked_t = t
        first.extend(found[: MAX_LISTED - len(first)])

    tally(monitor.initial_check(0), 0)

    for number, record in records:
        where = f"{name}:{number}"
        kind = record["type"]
        if end is not None:
            raise TraceError(f"{where}: a {kind!r} record after the end record")
        if kind == "step":
            t = record.get("t")
            if not _is_int(t) or t <= last_t:
                raise TraceError(f"{where}: step t={t!r} does not follow step {last_t}")
            step_moves = record.get("moves")
            if not isinstance(step_moves, list):
                raise TraceError(f"{where}: step has no moves list")
            busy: set[int] = set()
            changed: set[int] = set()
            for index, move in enumerate(step_moves):
                mid, src, dest, how, partner = _parse_move(move, where, n)
                if partner is None:
                    reason, steps = _judge_free(world, mid, src, dest, how, busy, convex)
                else:
                    reason, steps = _judge_carry(world, mid, src, dest, how, partner, busy)
                moves += 1
                actuations += _ACTUATIONS[how]
                if reason is not None:
                    illegal_count += 1
                    if len(illegal) < MAX_LISTED:
                        illegal.append({"step": t, "index": index, "module": mid, "reason": reason})
                for who, cell in steps:
                    world.move(who, cell, changed)
                    busy.add(who)
                busy.add(mid)
            for kind in failing:  # the omitted steps kept the previous configuration
                counts[kind] += t - checked_t - 1
            tally(monitor.check(t, changed), t)
            last_t = t
        elif kind == "roles":
            changes = record.get("changes")
            if not _is_int(record.get("t")) or not isinstance(changes, list):
                raise TraceError(f"{where}: roles needs an integer t and a changes list")
            for change in changes:
                if (
                    not isinstance(change, list)
                    or len(change) != 2
                    or not _is_int(change[0])
                    or not 0 <= change[0] < n
                    or not isinstance(change[1], str)
                ):
                    raise TraceError(f"{where}: role change {change!r} is not [id, role]")
        elif kind == "end":
            t = record.get("t")
            if not _is_int(t) or t < last_t:
                raise TraceError(f"{where}: end t={t!r} is before the last step {last_t}")
            if not isinstance(record.get("metrics"), dict):
                raise TraceError(f"{where}: end has no metrics object")
            end = record
        elif kind in ("header", "init"):
            raise TraceError(f"{where}: a second {kind!r} record")
        # Records of other types are extensions this version does not know: skipped.
    if end is None:
        raise TraceError(f"{name}: no end record (truncated trace?)")

    steps_total = end["t"]
    for kind in failing:
        counts[kind] += steps_total - checked_t
    distance = (world.sum_x - start_x) / n
    replayed = {"steps": steps_total, "distance": distance, "actuations": actuations}
    mismatch = []
    metrics = end["metrics"]
    for key, value in replayed.items():
        if key not in metrics:
            continue
        recorded = metrics[key]
        if key == "distance":
            same = isinstance(recorded, int | float) and abs(recorded - value) <= 1e-9
        else:
            same = _is_int(recorded) and recorded == value
        if not same:
            mismatch.append({"metric": key, "recorded": recorded, "replayed": value})

    return {
        "ok": not illegal_count and not any(counts.values()) and not mismatch,
        "steps": steps_total,
        "moves": moves,
        "actuations": actuations,
        "distance": distance,
        "modules": n,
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
        "metrics_mismatch": mismatch,
    }
