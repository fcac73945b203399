"""Stability (SPEC 3): can every module's weight reach the ground?

The model is a flow problem.  Every module supplies one unit of load.  A module
at ``z = 0`` passes any load to the ground; a module passes any load to the
module directly below it; every other face contact (side by side, or a module
hanging under the one above it) carries at most ``CAPACITY`` units.  The
configuration is stable iff one flow carries every module's unit to the ground.

The incremental monitor uses two facts:

* A module is *grounded* when its whole column down to ``z = 0`` is occupied;
  its load (and any load handed to it) goes straight down, so it is a sink of
  unlimited capacity.  Per column ``(x, y)`` we keep ``h``, the height of the
  occupied run from the ground: a module at height ``z`` is grounded iff
  ``z < h``.  The cell above or below an ungrounded module is never grounded,
  so ungrounded modules reach the grounded ones only through side faces.
* An ungrounded module with a grounded side neighbour (*supported*) sends its
  own unit there and still has ``CAPACITY - 1`` to spare on that face.  Only
  the *deficient* ones (ungrounded, no grounded side neighbour) need a path.

Each check starts from that partial flow and runs Ford-Fulkerson: for each
deficient module, a breadth-first search for an augmenting path in the residual
graph, ending on the first face into a grounded module with spare capacity.
If none exists, the modules reachable from it form a closed set whose outgoing
faces are all saturated while one of its units is unrouted, so no flow can
hold them all: the configuration is unstable, and that set is reported.  (The
union of those sets is the residual source side of a maximum flow, which is the
same for every maximum flow, so the report does not depend on search order.)

The deficient set is kept incrementally: a module's deficiency depends only on
itself and the grounded status of its four side neighbours, and grounded status
changes only between a column's old and new ``h``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping

from ...physics.lattice import BITS, DELTA, HORIZONTAL, PZ
from . import Violation

CAPACITY = 3
"""Load one side face (shear) or one hanging face (tension) carries."""

_ZSHIFT = 2 * BITS
_ZSTEP = DELTA[PZ]
_COLUMN = (1 << _ZSHIFT) - 1
_SIDES = tuple(DELTA[f] for f in HORIZONTAL)
_UNLIMITED = 1 << 62


class StabilityMonitor:
    """Incremental exact stability check over a live occupancy mapping."""

    __slots__ = ("occ", "n", "height", "deficient", "violations", "checks")

    def __init__(self, occ: Mapping[int, int], n: int) -> None:
        self.occ = occ
        self.n = n
        self.height: dict[int, int] = {}
        for cell in occ:
            if cell >> _ZSHIFT == 0:
                h = 1
                while cell + h * _ZSTEP in occ:
                    h += 1
                self.height[cell] = h
        self.deficient: set[int] = {c for c in occ if self._is_deficient(c)}
        self.violations: list[Violation] = []
        self.checks = 0

    def grounded(self, cell: int) -> bool:
        """Whether ``cell`` holds a module whose whole column down to the ground is occupied."""
        return cell >> _ZSHIFT < self.height.get(cell & _COLUMN, 0)

    def _is_deficient(self, cell: int) -> bool:
        if cell not in self.occ or self.grounded(cell):
            return False
        return not any(self.grounded(cell + s) for s in _SIDES)

    def initial_check(self, step: int = 0) -> list[Violation]:
        """The violations of the configuration the monitor was built on."""
        return self._record(step)

    def check(self, step: int, changed: Iterable[int]) -> list[Violation]:
        """Update from the changed cells, then report whether the configuration is stable."""
        occ = self.occ
        height = self.height
        touched = set(changed)
        by_column: dict[int, list[int]] = {}
        for cell in touched:
            by_column.setdefault(cell & _COLUMN, []).append(cell)
        for column, cells in by_column.items():
            old = height.get(column, 0)
            new = old
            for cell in cells:
                z = cell >> _ZSHIFT
                if z < new and cell not in occ:
                    new = z
            while column + (new << _ZSHIFT) in occ:
                new += 1
            if new == old:
                continue
            if new:
                height[column] = new
            else:
                del height[column]
            for z in range(min(old, new), max(old, new)):
                cell = column + (z << _ZSHIFT)
                if cell in occ:
                    touched.add(cell)
        e, w, n, s = _SIDES
        recheck = set()
        for cell in touched:
            recheck.update((cell, cell + e, cell + w, cell + n, cell + s))
        deficient = self.deficient
        for cell in recheck:
            if cell not in occ:
                deficient.discard(cell)
                continue
            z = cell >> _ZSHIFT
            if (
                z < height.get(cell & _COLUMN, 0)
                or z < height.get((cell + e) & _COLUMN, 0)
                or z < height.get((cell + w) & _COLUMN, 0)
                or z < height.get((cell + n) & _COLUMN, 0)
                or z < height.get((cell + s) & _COLUMN, 0)
            ):
                deficient.discard(cell)  # grounded, or supported by a grounded side neighbour
            else:
                deficient.add(cell)
        return self._record(step)

    def _record(self, step: int) -> list[Violation]:
        self.checks += 1
        held = self.unheld()
        if not held:
            return []
        ids = tuple(sorted(self.occ[c] for c in held))
        found = [
            Violation(
                step,
                "stability",
                ids,
                f"{len(ids)} modules cannot pass their weight to the ground "
                f"(faces carry at most {CAPACITY})",
            )
        ]
        self.violations.extend(found)
        return found

    def unheld(self) -> set[int]:
        """The cells of the modules no flow can hold (empty if stable)."""
        flow: dict[tuple[int, int], int] = {}
        base: dict[int, int] = {}
        failed: set[int] = set()
        for cell in sorted(self.deficient):
            if cell in failed:
                continue
            reached = self._augment(cell, flow, base)
            if reached is not None:
                failed |= reached
        return failed

    def _base_target(self, cell: int, base: dict[int, int]) -> int:
        """The grounded side neighbour a supported module sends its own unit to (-1 if none)."""
        target = base.get(cell)
        if target is None:
            target = -1
            if cell not in self.deficient:
                for s in _SIDES:
                    if self.grounded(cell + s):
                        target = cell + s
                        break
            base[cell] = target
        return target

    def _augment(
        self, source: int, flow: dict[tuple[int, int], int], base: dict[int, int]
    ) -> set[int] | None:
        """Route one unit from ``source``; ``None`` on success, else the cells it can reach."""
        occ = self.occ
        parent: dict[int, int] = {source: source}
        queue = deque((source,))
        while queue:
            u = queue.popleft()
            for face in range(6):
                v = u + DELTA[face]
                if v not in occ:
                    continue
                if face < 4 and self.grounded(v):
                    used = flow.get((u, v), 0) + (self._base_target(u, base) == v)
                    if used < CAPACITY:
                        flow[(u, v)] = flow.get((u, v), 0) + 1
                        while u != source:
                            p = parent[u]
                            flow[(p, u)] = flow.get((p, u), 0) + 1
                            flow[(u, p)] = flow.get((u, p), 0) - 1
                            u = p
                        return None
                    continue
                if v in parent:
                    continue
                cap = _UNLIMITED if face == 5 else CAPACITY
                if flow.get((u, v), 0) < cap:
                    parent[v] = u
                    queue.append(v)
        return set(parent)


# --- reference implementation -------------------------------------------------------------

Cell = tuple[int, int, int]


def _reference_flow(cells: Iterable[Cell]) -> tuple[list[Cell], set[int]]:
    """Edmonds-Karp over every module, with a super source and a super sink.

    Returns the modules and the indices reachable from the source in the residual
    graph of a maximum flow (the modules that cannot be held).
    """
    nodes = sorted(set(cells))
    index = {c: i for i, c in enumerate(nodes)}
    source, sink = len(nodes), len(nodes) + 1
    cap: dict[tuple[int, int], int] = {}
    adj: list[set[int]] = [set() for _ in range(len(nodes) + 2)]

    def arc(u: int, v: int, c: int) -> None:
        cap[(u, v)] = cap.get((u, v), 0) + c
        cap.setdefault((v, u), 0)
        adj[u].add(v)
        adj[v].add(u)

    for i, (x, y, z) in enumerate(nodes):
        arc(source, i, 1)
        if z == 0:
            arc(i, sink, _UNLIMITED)
        below = index.get((x, y, z - 1))
        if below is not None:
            arc(i, below, _UNLIMITED)
        above = index.get((x, y, z + 1))
        if above is not None:
            arc(i, above, CAPACITY)
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            side = index.get((x + dx, y + dy, z))
            if side is not None:
                arc(i, side, CAPACITY)

    flow = dict.fromkeys(cap, 0)

    def reachable() -> dict[int, int]:
        parent = {source: source}
        queue = deque((source,))
        while queue:
            u = queue.popleft()
            for v in adj[u]:
                if v not in parent and cap[(u, v)] - flow[(u, v)] > 0:
                    parent[v] = u
                    queue.append(v)
        return parent

    while True:
        parent = reachable()
        if sink not in parent:
            break
        path = []
        v = sink
        while v != source:
            path.append((parent[v], v))
            v = parent[v]
        push = min(cap[a] - flow[a] for a in path)
        for u, v in path:
            flow[(u, v)] += push
            flow[(v, u)] -= push
    return nodes, set(parent) - {source}


def unstable_modules(cells: Iterable[Cell]) -> set[Cell]:
    """Reference: the cells of the modules no flow can hold (plain max-flow, not incremental)."""
    nodes, reached = _reference_flow(cells)
    return {nodes[i] for i in reached}


def is_stable(cells: Iterable[Cell]) -> bool:
    """Reference: whether one flow carries every module's weight to the ground."""
    return not unstable_modules(cells)
