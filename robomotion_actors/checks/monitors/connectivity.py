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

from array import array
from collections import deque
from collections.abc import Iterable, Mapping

from ...physics.lattice import BITS, DELTA, MASK
from . import Violation

_WINDOW_MARGINS = (2, 6)
_MASK = MASK
_YSHIFT = BITS
_ZSHIFT = 2 * BITS
_PAD = 8  # empty cells around the occupied box (more than the widest window margin)
_STAMPS = 1 << 30  # marks are stamps; the arrays are cleared when the stamp reaches this


class ConnectivityMonitor:
    """Incremental exact face-connectivity check over a live occupancy mapping."""

    __slots__ = (
        "occ", "n", "connected", "violations", "checks", "full_checks", "_grid", "_zone",
        "_tag", "_own", "_val", "_seen", "_gx", "_gy", "_nx", "_ny", "_nz", "_stamp",
    )  # fmt: skip

    def __init__(self, occ: Mapping[int, int], n: int) -> None:
        self.occ = occ
        self.n = n
        self.violations: list[Violation] = []
        self.checks = 0
        self.full_checks = 0
        self._stamp = 0
        self._fit(())
        self.connected = len(_components(occ)) <= 1

    def __reduce__(self):
        # (The arrays are rebuilt from ``occ``, which goes as it is: shared with the world.)
        return (
            _restore,
            (self.occ, self.n, self.connected, self.violations, self.checks, self.full_checks),
        )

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
        # The monitor's own copy of the occupancy, over its own box: the changed cells
        # as the live mapping holds them now.
        grid = self._grid
        refit = False
        occupied = 0
        for c in zone:
            here = c in occ
            occupied += here
            if not refit:
                i = self._index(c)
                if i < 0:
                    refit = True
                else:
                    grid[i] = here
        if refit:
            self._fit(zone)
        if not zone or not occ:
            return []
        if occupied == len(occ):
            return self._full(step)
        # Stamps for this check: one for the changed cells, and for each cluster one
        # for its cells, one for its union-find and two for its window searches.
        self._reserve(1 + 4 * len(zone))
        self._stamp += 1
        stamp = self._stamp
        mark = self._zone
        for c in zone:
            mark[self._index(c)] = stamp
        for c in zone:
            i = self._index(c)
            if mark[i] == stamp:
                self._stamp += 1
                if not self._cluster_holds(i, stamp, self._stamp):
                    return self._full(step)
        return []

    def _cluster_holds(self, start: int, zone: int, cluster: int) -> bool:
        """Whether the changed cells face-connected to ``start`` (marked ``zone``) keep
        the modules in and around them in one component (marked ``cluster`` on the way)."""
        grid, mark, tag = self._grid, self._zone, self._tag
        strides = self._strides()
        mark[start] = cluster
        cells = [start]
        k = 0
        while k < len(cells):
            u = cells[k]
            k += 1
            for f in range(6):
                v = u + strides[f]
                if mark[v] == zone:
                    mark[v] = cluster
                    cells.append(v)
        targets = []
        for k in range(len(cells)):
            u = cells[k]
            if grid[u]:
                tag[u] = cluster
                targets.append(u)
        anchor = -1
        for k in range(len(cells)):
            u = cells[k]
            for f in range(6):
                v = u + strides[f]
                if grid[v] and mark[v] != cluster:
                    anchor = v
                    if tag[v] != cluster:
                        tag[v] = cluster
                        targets.append(v)
        if not targets:
            return True  # cells emptied with nothing around them: nothing to connect
        if anchor < 0:
            return False  # the cluster's modules touch no unchanged module
        return self._joined_nearby(targets) or self._window_reaches(cells, anchor, targets)

    def _joined_nearby(self, targets: list[int]) -> bool:
        """Whether the targets are joined by paths through their own occupied neighbours.

        A union-find over the targets: two targets are merged when they touch or share
        an occupied neighbour.  Every merge is a real path, so ``True`` is certain; in a
        dense robot it is also the usual answer, at a cost of six lookups per target.
        """
        groups = len(targets)
        if groups == 1:
            return True
        grid, own, val = self._grid, self._own, self._val
        strides = self._strides()
        self._stamp += 1
        stamp = self._stamp
        parent = array("i", range(groups))
        for i in range(groups):
            t = targets[i]
            own[t] = stamp
            val[t] = i
        for i in range(groups):
            t = targets[i]
            for f in range(6):
                u = t + strides[f]
                if not grid[u]:
                    continue
                if own[u] != stamp:
                    own[u] = stamp
                    val[u] = i
                    continue
                j = val[u]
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

    def _window_reaches(self, cells: list[int], anchor: int, targets: list[int]) -> bool:
        """Whether a search from ``anchor`` near the cluster ``cells`` reaches every target
        (the targets are tagged with the cluster's stamp)."""
        nx, ny, nz = self._nx, self._ny, self._nz
        nxy = nx * ny
        x0 = y0 = z0 = 1 << 40
        x1 = y1 = z1 = -1
        for k in range(len(cells)):
            u = cells[k]
            x = u % nx
            y = (u // nx) % ny
            z = u // nxy
            x0 = min(x0, x)
            x1 = max(x1, x)
            y0 = min(y0, y)
            y1 = max(y1, y)
            z0 = min(z0, z)
            z1 = max(z1, z)
        for margin in _WINDOW_MARGINS:
            # (Clipped to the box, which holds every module; z index 0 is below the ground.)
            if self._search(
                anchor,
                len(targets),
                max(x0 - margin, 0),
                min(x1 + margin, nx - 1),
                max(y0 - margin, 0),
                min(y1 + margin, ny - 1),
                max(z0 - margin, 1),
                min(z1 + margin, nz - 1),
            ):
                return True
        return False

    def _search(
        self, start: int, wanted: int, x0: int, x1: int, y0: int, y1: int, z0: int, z1: int
    ) -> bool:
        """Breadth-first search over modules inside the window until all ``wanted``
        targets (tagged like ``start``, one of them) are found."""
        grid, tag, seen = self._grid, self._tag, self._seen
        nx, ny = self._nx, self._ny
        nxy = nx * ny
        strides = self._strides()
        target = tag[start]
        self._stamp += 1
        stamp = self._stamp
        missing = wanted - 1
        seen[start] = stamp
        queue = [start]
        k = 0
        while k < len(queue) and missing:
            u = queue[k]
            k += 1
            for f in range(6):
                v = u + strides[f]
                if grid[v] and seen[v] != stamp:
                    x = v % nx
                    y = (v // nx) % ny
                    z = v // nxy
                    if x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1:
                        seen[v] = stamp
                        if tag[v] == target:
                            missing -= 1
                        queue.append(v)
        return not missing

    def _full(self, step: int) -> list[Violation]:
        self.full_checks += 1
        self._fit(())  # (its own copy again as the live mapping is)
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

    # -- the monitor's own occupancy array ------------------------------------------------
    def _index(self, c: int) -> int:
        """The array entry of packed cell ``c``, or -1 unless it and its six
        neighbours lie in the box."""
        x = (c & _MASK) - self._gx
        y = ((c >> _YSHIFT) & _MASK) - self._gy
        z = (c >> _ZSHIFT) + 1  # (index 0: the layer below the ground, always empty)
        if 0 < x < self._nx - 1 and 0 < y < self._ny - 1 and z < self._nz - 1:
            return (z * self._ny + y) * self._nx + x
        return -1

    def _fit(self, extra: Iterable[int]) -> None:
        """A box around every module and the cells of ``extra``, with room around them,
        and the arrays over it, filled from the live mapping."""
        x0 = y0 = 1 << 40
        x1 = y1 = z1 = -1
        for group in (self.occ, extra):
            for c in group:
                x = c & _MASK
                y = (c >> _YSHIFT) & _MASK
                z = c >> _ZSHIFT
                x0 = min(x0, x)
                x1 = max(x1, x)
                y0 = min(y0, y)
                y1 = max(y1, y)
                z1 = max(z1, z)
        if x1 < 0:  # no cells at all
            self._gx = self._gy = 0
            self._nx = self._ny = self._nz = 0
            cells_in_box = 0
        else:
            mx = _PAD + (x1 - x0) // 4
            my = _PAD + (y1 - y0) // 4
            self._gx = x0 - mx
            self._gy = y0 - my
            self._nx = x1 - x0 + 1 + 2 * mx
            self._ny = y1 - y0 + 1 + 2 * my
            self._nz = z1 + 2 + _PAD + z1 // 4
            cells_in_box = self._nx * self._ny * self._nz
        self._grid = bytearray(cells_in_box)
        self._zone = array("i", bytes(4 * cells_in_box))
        self._tag = array("i", bytes(4 * cells_in_box))
        self._own = array("i", bytes(4 * cells_in_box))
        self._val = array("i", bytes(4 * cells_in_box))
        self._seen = array("i", bytes(4 * cells_in_box))
        self._stamp = 0
        grid = self._grid
        for c in self.occ:
            grid[self._index(c)] = 1

    def _strides(self) -> array:
        """The steps between the array entries of face neighbours, face by face."""
        nx = self._nx
        nxy = nx * self._ny
        return array("q", (1, -1, nx, -nx, nxy, -nxy))

    def _reserve(self, k: int) -> None:
        """Make room for ``k`` fresh stamps (the marks are cleared if need be)."""
        if self._stamp + k >= _STAMPS:
            n = len(self._grid)
            for a in (self._zone, self._tag, self._own, self._val, self._seen):
                a[:] = array("i", bytes(4 * n))
            self._stamp = 0


def _restore(occ, n, connected, violations, checks, full_checks) -> ConnectivityMonitor:
    """A pickled monitor back (see ``ConnectivityMonitor.__reduce__``)."""
    monitor = ConnectivityMonitor(occ, n)
    monitor.connected = connected
    monitor.violations = violations
    monitor.checks = checks
    monitor.full_checks = full_checks
    return monitor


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
