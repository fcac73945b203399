"""Connectivity (SPEC 3): do all modules form one face-connected set?

The ground does not connect modules.  The incremental check rests on this
lemma.  Let the configuration be connected at the previous check, let ``Z`` be
the cells whose occupancy changed since, split ``Z`` into face-connected
clusters ``K``, and let ``B(K)`` be the modules now in ``K`` together with the
modules now face-adjacent to ``K``.  Then the configuration is connected now iff
for every cluster with ``B(K)`` non-empty, ``B(K)`` lies in one component and
contains a module outside ``Z`` (unless every module is in ``Z``).

Why: a path between two unchanged modules in the old configuration leaves the
unchanged cells only in excursions through one cluster each, entering and
leaving through modules of that cluster's ``B(K)``; if each ``B(K)`` is
connected now, so is each excursion.  A module in ``Z`` belongs to some
``B(K)``, which then reaches an unchanged module.  The converse is direct.

Each cluster is checked by a breadth-first search restricted to a small window
around it (its bounding box grown by a margin), which stops once it has reached
all of ``B(K)``; a failure retries with a wider window, then falls back to a
full labelling of the components, which is exact.  Before the window search, a
cheaper test usually settles it: a union-find over ``B(K)`` merging the modules
that touch or share an occupied neighbour (every merge is a real path).

While the configuration is disconnected, every check is a full labelling, until
it is connected again.  A violation reports the modules outside the main body
(the largest component; of equal ones, the one holding the smallest id).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping

from ...physics.lattice import BITS, DELTA, MASK, OFFSET, unpack
from . import Violation

_WINDOW_MARGINS = (2, 6)
_ZSHIFT = 2 * BITS


class ConnectivityMonitor:
    """Incremental exact face-connectivity check over a live occupancy mapping."""

    __slots__ = ("occ", "n", "connected", "violations", "checks", "full_checks")

    def __init__(self, occ: Mapping[int, int], n: int) -> None:
        self.occ = occ
        self.n = n
        self.connected = len(_components(occ)) <= 1
        self.violations: list[Violation] = []
        self.checks = 0
        self.full_checks = 0

    def initial_check(self, step: int = 0) -> list[Violation]:
        """The violations of the configuration the monitor was built on."""
        self.checks += 1
        return self._full(step)

    def check(self, step: int, changed: Iterable[int]) -> list[Violation]:
        """Report whether the configuration is connected, given the cells changed since last."""
        self.checks += 1
        if not self.connected:
            return self._full(step)
        occ = self.occ
        zone = changed if isinstance(changed, set | frozenset) else set(changed)
        if not zone or not occ:
            return []
        if sum(1 for c in zone if c in occ) == len(occ):
            return self._full(step)
        for cluster in _clusters(zone):
            border = [c for c in cluster if c in occ]
            anchor = -1
            for cell in cluster:
                for d in DELTA:
                    c = cell + d
                    if c in occ and c not in cluster:
                        border.append(c)
                        anchor = c
            if not border:
                continue  # cells emptied with nothing around them: nothing to connect
            if anchor < 0:
                return self._full(step)  # the cluster's modules touch no unchanged module
            targets = set(border)
            if not (_joined_nearby(occ, targets) or self._window_reaches(cluster, anchor, targets)):
                return self._full(step)
        return []

    def _window_reaches(self, cluster: set[int], anchor: int, targets: set[int]) -> bool:
        """Whether a search from ``anchor`` near ``cluster`` reaches every target."""
        xs, ys, zs = zip(*(unpack(c) for c in cluster), strict=True)
        for margin in _WINDOW_MARGINS:
            box = (
                min(xs) - margin + OFFSET,
                max(xs) + margin + OFFSET,
                min(ys) - margin + OFFSET,
                max(ys) + margin + OFFSET,
                max(min(zs) - margin, 0),
                max(zs) + margin,
            )
            if _search(self.occ, anchor, targets, box):
                return True
        return False

    def _full(self, step: int) -> list[Violation]:
        self.full_checks += 1
        parts = _components(self.occ)
        self.connected = len(parts) <= 1
        if self.connected:
            return []
        occ = self.occ
        main = max(parts, key=lambda p: (len(p), -min(occ[c] for c in p)))
        cut = tuple(sorted(occ[c] for p in parts if p is not main for c in p))
        found = [
            Violation(
                step,
                "connectivity",
                cut,
                f"{len(cut)} modules in {len(parts) - 1} parts cut off "
                f"from the main body of {len(main)}",
            )
        ]
        self.violations.extend(found)
        return found


def _joined_nearby(occ: Mapping[int, int], targets: set[int]) -> bool:
    """Whether the targets are joined by paths through their own occupied neighbours.

    A union-find over the targets: two targets are merged when they touch or share
    an occupied neighbour.  Every merge is a real path, so ``True`` is certain; in a
    dense robot it is also the usual answer, at a cost of six lookups per target.
    """
    index = {t: i for i, t in enumerate(targets)}
    parent = list(range(len(index)))
    groups = len(parent)
    if groups == 1:
        return True
    owner = dict(index)
    for t, i in index.items():
        for d in DELTA:
            u = t + d
            if u not in occ:
                continue
            j = owner.setdefault(u, i)
            if j == i:
                continue
            a = i
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            while parent[j] != j:
                parent[j] = parent[parent[j]]
                j = parent[j]
            if a != j:
                parent[j] = a
                groups -= 1
                if groups == 1:
                    return True
    return False


def _search(
    occ: Mapping[int, int], start: int, targets: set[int], box: tuple[int, int, int, int, int, int]
) -> bool:
    """Breadth-first search over modules inside the box until all targets are found.

    ``box`` holds the raw (offset) packed coordinates ``lo_x, hi_x, lo_y, hi_y, lo_z, hi_z``.
    """
    lo_x, hi_x, lo_y, hi_y, lo_z, hi_z = box
    missing = set(targets)
    missing.discard(start)
    seen = {start}
    queue = deque((start,))
    while queue and missing:
        u = queue.popleft()
        for d in DELTA:
            v = u + d
            if v in occ and v not in seen:
                x = v & MASK
                y = (v >> BITS) & MASK
                z = v >> _ZSHIFT
                if lo_x <= x <= hi_x and lo_y <= y <= hi_y and lo_z <= z <= hi_z:
                    seen.add(v)
                    missing.discard(v)
                    queue.append(v)
    return not missing


def _clusters(cells: set[int]) -> list[set[int]]:
    """The face-connected clusters of a set of cells, in a deterministic order."""
    left = set(cells)
    out = []
    for start in sorted(cells):
        if start in left:
            left.discard(start)
            out.append(_flood(start, left))
    return out


def _components(occ: Mapping[int, int]) -> list[set[int]]:
    """The face-connected components of the occupied cells (full labelling)."""
    left = set(occ)
    out = []
    while left:
        out.append(_flood(left.pop(), left))
    return out


def _flood(start: int, left: set[int]) -> set[int]:
    """The cells of ``left`` face-connected to ``start`` (taken out of ``left``), with it."""
    part = {start}
    stack = [start]
    while stack:
        u = stack.pop()
        for d in DELTA:
            v = u + d
            if v in left:
                left.discard(v)
                part.add(v)
                stack.append(v)
    return part


# --- reference implementation -------------------------------------------------------------

Cell = tuple[int, int, int]
_STEPS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))


def components(cells: Iterable[Cell]) -> list[set[Cell]]:
    """Reference: the face-connected components of a set of ``(x, y, z)`` cells."""
    left = set(cells)
    out = []
    while left:
        start = min(left)
        left.discard(start)
        part = {start}
        queue = deque((start,))
        while queue:
            x, y, z = queue.popleft()
            for dx, dy, dz in _STEPS:
                v = (x + dx, y + dy, z + dz)
                if v in left:
                    left.discard(v)
                    part.add(v)
                    queue.append(v)
        out.append(part)
    return out


def is_connected(cells: Iterable[Cell]) -> bool:
    """Reference: whether the cells form one face-connected set (the ground does not connect)."""
    return len(components(cells)) <= 1
