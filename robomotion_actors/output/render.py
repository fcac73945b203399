"""Pictures of a trace (SPEC 8): the configuration at one step, and a replay in the browser.

    replay = load_replay("run.jsonl")      # TraceError on a file that is not a trace
    render_png(replay, "cube.png", step=40)
    render_html(replay, "cube.html", step=40)

The replay here is deliberately simple and checks none of the rules (that is
``robomotion trace verify``'s work): from the ``init`` cells, each recorded move takes
the mover from its first cell to its second and, for a push or pull, the partner
by the same displacement; ``roles`` records change a module's role from their step
on.  It only makes sure that the trace is consistent with itself (a mover, or the
module it pushes or pulls, is where the trace says it is).

The picture is drawn with matplotlib (imported only when a picture is drawn): the
module faces that touch no other module, coloured by role (L-group roles in purples,
free modules in green, as in the paper's figure 3(d)), on the ground plane.  The HTML
page is self-contained: the moves are embedded as one integer per module displacement
and replayed, forwards and backwards, by a small canvas renderer written here; nothing
is fetched from the network.
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .trace import TraceError, numbered_records

Cell = tuple[int, int, int]

ROLE_COLOURS = {
    "lmain": "#5a2d82",
    "lchild1": "#8a63b8",
    "lchild2": "#b89fdb",
    "free": "#3fb34f",
}
ROLE_LABELS = {
    "lmain": "L-main",
    "lchild1": "L-child-1",
    "lchild2": "L-child-2",
    "free": "free",
}
_OTHER_COLOURS = ("#e6862e", "#4a90c8", "#c8474a", "#8c8c8c")  # roles of baselines


def role_colour(name: str, names: Sequence[str]) -> str:
    """The colour of a role: the paper's for Robomotion's, a fixed palette for others."""
    if name in ROLE_COLOURS:
        return ROLE_COLOURS[name]
    others = [r for r in names if r not in ROLE_COLOURS]
    return _OTHER_COLOURS[others.index(name) % len(_OTHER_COLOURS)]


# -- the replay -------------------------------------------------------------------------------


@dataclass
class Event:
    """What happened at step ``t``: module displacements and role changes."""

    t: int
    moves: list[tuple[int, Cell]] = field(default_factory=list)  # (module, displacement)
    roles: list[tuple[int, int, int]] = field(default_factory=list)  # (module, old, new)


@dataclass
class Replay:
    """A trace read into memory: start cells and roles, then the events step by step."""

    cells: list[Cell]
    roles: list[int]  # index into role_names, per module
    role_names: list[str]
    events: list[Event]
    last: int  # the trace's final step: the end record's, else the last event's
    header: dict[str, Any]
    # the run's own measure of how far it has come, once :meth:`measure` has been given one:
    # per event step, the distance travelled and the index of the route's current leg
    measured: dict[int, tuple[float, int]] | None = None
    measured_goal: int | None = None
    leg_starts: list[tuple[float, float]] = field(default_factory=list)  # measured, x y

    @property
    def n(self) -> int:
        return len(self.cells)

    @property
    def goal(self) -> int | None:
        """The goal distance: the measure's (a route's: the sum of its legs), else the
        header's ``run.goal`` (if it says)."""
        if self.measured is not None:
            return self.measured_goal
        goal = self._scenario("run").get("goal")
        return goal if isinstance(goal, int) and not isinstance(goal, bool) else None

    @property
    def route(self) -> list[tuple[str, int]]:
        """The route's legs ``(direction, length)`` from the header's scenario, in order;
        empty without a route (or one this picture cannot read: it is drawn without)."""
        s = self.header.get("scenario")
        legs = s.get("route") if isinstance(s, dict) else None
        if not isinstance(legs, list):
            return []
        out = []
        for leg in legs:
            d = leg.get("direction") if isinstance(leg, dict) else None
            length = leg.get("length") if isinstance(leg, dict) else None
            if d not in _LEG_VECTORS or not isinstance(length, int) or isinstance(length, bool):
                return []
            out.append((d, length))
        return out

    def measure(self, tracker: Any) -> None:
        """Measure the run step by step with ``tracker``, the run's own measure of distance
        (``checks.goal``'s: ``see(t, sum_x, sum_y)``, then ``distance`` and ``done``, the
        legs done so far), fed the sums of the modules' ``x`` and ``y`` after each step."""
        sx = sum(c[0] for c in self.cells)
        sy = sum(c[1] for c in self.cells)
        measured: dict[int, tuple[float, int]] = {}
        legs = max(1, len(self.route))
        starts = [(sx / self.n + 0.5, sy / self.n + 0.5)]  # where each leg began
        for e in self.events:
            for _, d in e.moves:
                sx += d[0]
                sy += d[1]
            tracker.see(e.t, sx, sy)
            measured[e.t] = (tracker.distance, min(len(tracker.done), legs - 1))
            if len(starts) <= len(tracker.done) < legs:
                starts.append((sx / self.n + 0.5, sy / self.n + 0.5))
        self.measured = measured
        self.leg_starts = starts
        self.measured_goal = tracker.expect.goal

    def progress(self, step: int) -> tuple[float, int] | None:
        """The measured distance and current leg at the end of ``step`` (``None``: not
        measured); steps without an event keep the last one's."""
        if self.measured is None:
            return None
        best: tuple[float, int] = (0.0, 0)
        for e in self.events:
            if e.t > step:
                break
            best = self.measured[e.t]
        return best

    def route_path(self) -> list[tuple[float, float]]:
        """The route drawn on the ground, as the run measures it: each leg from the centre of
        mass at which it began (leg 1: step 0's; measured, where :meth:`measure` saw it
        begin) and its length along its direction; a ``+x`` leg from ``x`` to ``x + 8``
        then a ``+y`` leg from where the first was done.  Empty without a route."""
        legs = self.route
        if not legs:
            return []
        path = []
        x = sum(c[0] for c in self.cells) / self.n + 0.5
        y = sum(c[1] for c in self.cells) / self.n + 0.5
        for i, (d, length) in enumerate(legs):
            if i < len(self.leg_starts):
                x, y = self.leg_starts[i]
            path.append((x, y))
            vx, vy = _LEG_VECTORS[d]
            x, y = x + vx * length, y + vy * length
            path.append((x, y))
        return path

    def _scenario(self, table: str) -> dict[str, Any]:
        """A table of the header's scenario; empty if the header has none."""
        s = self.header.get("scenario")
        t = s.get(table) if isinstance(s, dict) else None
        return t if isinstance(t, dict) else {}

    def describe(self) -> str:
        """``cube of side 10, serial, seed 1`` (as far as the header tells)."""
        world, run = self._scenario("world"), self._scenario("run")
        parts = []
        if world.get("shape") == "cube" and world.get("size"):
            parts.append(f"cube of side {world['size']}")
        elif world.get("shape") == "box" and world.get("sides"):
            parts.append("box " + " x ".join(map(str, world["sides"])))
        else:
            parts.append(f"{self.n} modules")
        if run.get("model"):
            parts.append(str(run["model"]))
        parts.append(f"seed {self.header.get('seed', run.get('seed', '?'))}")
        return ", ".join(parts)

    def at(self, step: int) -> tuple[list[Cell], list[int]]:
        """The cells and role indices of every module at the end of ``step``."""
        pos = [list(c) for c in self.cells]
        roles = list(self.roles)
        for e in self.events:
            if e.t > step:
                break
            for mid, d in e.moves:
                p = pos[mid]
                p[0] += d[0]
                p[1] += d[1]
                p[2] += d[2]
            for mid, _, new in e.roles:
                roles[mid] = new
        return [(p[0], p[1], p[2]) for p in pos], roles

    def used_roles(self) -> list[int]:
        """The roles that some module has at some step, in the order of ``role_names``."""
        used = set(self.roles)
        for e in self.events:
            used.update(new for _, _, new in e.roles)
        return sorted(used)

    def distance(self, cells: Sequence[Cell], step: int | None = None) -> float:
        """The distance travelled by ``cells`` since step 0: the measure's at ``step`` if
        there is one (along a route), else SPEC 7's (the mean ``x`` gained)."""
        progress = None if step is None else self.progress(step)
        if progress is not None:
            return progress[0]
        return (sum(c[0] for c in cells) - sum(c[0] for c in self.cells)) / self.n


_LEG_VECTORS = {"+x": (1, 0), "-x": (-1, 0), "+y": (0, 1), "-y": (0, -1)}


def load_replay(path: str | os.PathLike[str]) -> Replay:
    """Read a trace (either form) for rendering, through the one trace reader;
    ``TraceError`` (with the line) if it is not a trace or contradicts itself."""
    records = numbered_records(path)
    _, header = next(records)  # the reader guarantees a header, then an init
    _, init = next(records)
    cells, roles, role_names = _read_init(init)
    where = {c: i for i, c in enumerate(cells)}
    pos = list(cells)
    current = list(roles)
    events: list[Event] = []
    end = 0
    contradiction: TraceError | None = None
    for at, record in records:
        kind = record["type"]
        if kind == "end":
            end = record["t"]
            continue
        if contradiction is not None:
            continue  # read on: the file's own errors come first, as for every reader
        t = record["t"]
        if not events or events[-1].t != t:
            events.append(Event(t))
        if kind == "step":
            try:
                _replay_moves(record, pos, where, events[-1], at)
            except TraceError as e:
                contradiction = e
        else:
            _replay_roles(record, current, role_names, events[-1])
    if contradiction is not None:
        raise contradiction
    return Replay(cells, roles, role_names, events, end, header)


def _replay_moves(
    record: dict[str, Any], pos: list[Cell], where: dict[Cell, int], event: Event, at: str
) -> None:
    """Apply a step record's moves to ``pos`` and ``where``; note them in ``event``."""
    for move in record["moves"]:
        shifts = _displacements(move, pos, at)
        for mid, _ in shifts:
            del where[pos[mid]]
        for mid, d in shifts:
            c = pos[mid]
            pos[mid] = c = (c[0] + d[0], c[1] + d[1], c[2] + d[2])
            if c in where:
                raise TraceError(f"{at}: module {mid} moves into {list(c)}, held by {where[c]}")
            where[c] = mid
            event.moves.append((mid, d))


def _replay_roles(
    record: dict[str, Any], current: list[int], names: list[str], event: Event
) -> None:
    """Apply a roles record to ``current``; note each change, with the old role, in ``event``."""
    for mid, role in record["changes"]:
        if role not in names:
            names.append(role)
        new = names.index(role)
        event.roles.append((mid, current[mid], new))
        current[mid] = new


def _read_init(record: dict[str, Any]) -> tuple[list[Cell], list[int], list[str]]:
    modules = sorted(record["modules"])
    names = list(ROLE_COLOURS)  # Robomotion's roles first, in a fixed order
    for m in modules:
        if m[4] not in names:
            names.append(m[4])
    cells = [(m[1], m[2], m[3]) for m in modules]
    return cells, [names.index(m[4]) for m in modules], names


def _displacements(move: list[Any], pos: list[Cell], at: str) -> list[tuple[int, Cell]]:
    """The displacements of one recorded move: the mover's and, for a push or pull,
    its partner's by the same vector; ``TraceError`` if the trace contradicts itself."""
    mid, src, dst, kind = move[:4]
    src, dst = (src[0], src[1], src[2]), (dst[0], dst[1], dst[2])
    if pos[mid] != src:
        raise TraceError(f"{at}: module {mid} is at {list(pos[mid])}, not at {list(src)}")
    d = (dst[0] - src[0], dst[1] - src[1], dst[2] - src[2])
    steps = sum(abs(v) for v in d)
    if max(abs(v) for v in d) != 1 or steps != (2 if kind == "convex" else 1):
        raise TraceError(f"{at}: a {kind} of module {mid} by {list(d)} is not one move")
    if kind not in ("push", "pull"):
        return [(mid, d)]
    partner = move[4]
    expected = dst if kind == "push" else (src[0] - d[0], src[1] - d[1], src[2] - d[2])
    if pos[partner] != expected:
        raise TraceError(
            f"{at}: the {kind}ed module {partner} is at {list(pos[partner])}, "
            f"not at {list(expected)}"
        )
    return [(partner, d), (mid, d)] if kind == "push" else [(mid, d), (partner, d)]


# -- the picture ------------------------------------------------------------------------------

AZIM, ELEV = -125.0, 30.0  # the default view: from behind (-x), to the left (-y), above


def render_png(
    replay: Replay,
    path: str | os.PathLike[str],
    step: int | None = None,
    *,
    azim: float = AZIM,
    elev: float = ELEV,
    dpi: int = 130,
) -> None:
    """Draw the configuration at ``step`` (default: the last) as an isometric picture,
    seen from ``azim`` degrees around the vertical (-90: from -y) and ``elev`` above."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    t = replay.last if step is None else step
    cells, roles = replay.at(t)
    lo = [min(c[k] for c in cells) for k in range(3)]
    hi = [max(c[k] + 1 for c in cells) for k in range(3)]
    start = [min(c[0] for c in replay.cells), max(c[0] + 1 for c in replay.cells)]
    # the ground: from behind the start to beyond the goal, wider than the robot (with a
    # strip in front of it for the arrow)
    way_points = replay.route_path()
    if way_points:  # a route: the ground covers the robot and the whole route
        ground = (
            int(min(lo[0], *(p[0] for p in way_points))) - 2,
            int(max(hi[0], *(p[0] for p in way_points))) + 2,
            int(min(lo[1], *(p[1] for p in way_points))) - 2,
            int(max(hi[1], *(p[1] for p in way_points))) + 2,
        )
    else:
        ground = (
            min(lo[0], start[0]) - 1,
            max(hi[0], start[1] + (replay.goal or 0)) + 1,
            lo[1] - 2,
            hi[1] + 1,
        )

    fig = plt.figure(figsize=(9.6, 7.0))
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d", computed_zorder=False)
    ax.set_axis_off()
    _draw_ground(ax, ground)
    if way_points:
        _draw_route(ax, way_points, ground)
    elif replay.goal is not None:
        g = (start[0] + replay.goal, start[1] + replay.goal)
        _draw_goal(ax, g, (min(c[1] for c in replay.cells), max(c[1] + 1 for c in replay.cells)))
    polygons, colours = _exposed_faces(cells, roles, replay.role_names)
    faces = Poly3DCollection(polygons, zorder=2, linewidths=0.35, zsort="average")
    faces.set_facecolor([c for c, _ in colours])
    faces.set_edgecolor([e for _, e in colours])
    ax.add_collection3d(faces)
    progress = replay.progress(t)
    heading = replay.route[progress[1] if progress else 0][0] if way_points else "+x"
    _arrow(ax, (lo[0] + hi[0]) / 2 - 1.5, lo[1] - 1.0, heading)

    x0, x1, y0, y1 = ground
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(0, hi[2])
    ax.set_box_aspect((x1 - x0, y1 - y0, hi[2]))
    ax.view_init(elev=elev, azim=azim)
    ax.set_proj_type("ortho")
    for artist in (*ax.collections, *ax.texts):
        artist.set_clip_on(False)  # _fit may move parts of the scene outside the axes box
    corners = [(x, y, 0) for x in (x0, x1) for y in (y0, y1)]
    corners += [(x, y, hi[2]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]
    _fit(fig, ax, corners, (0.02, 0.08, 0.98, 0.87))

    distance = replay.distance(cells, t)
    goal = f" of {replay.goal}" if replay.goal is not None else ""
    if way_points:
        legs = ", ".join(f"{d} {length}" for d, length in replay.route)
        way = f"route {legs}; now along {heading}"
    else:
        way = "goal along +x"
    fig.text(
        0.5,
        0.955,
        f"step {t} of {replay.last}: distance travelled {distance:.2f}{goal} units",
        ha="center",
        va="center",
        fontsize=14,
        fontweight="bold",
    )
    fig.text(
        0.5,
        0.915,
        f"Robomotion, {replay.describe()}, {replay.n} modules; {way}",
        ha="center",
        va="center",
        fontsize=10,
        color="#444444",
    )
    _legend(fig, replay, roles)
    fig.savefig(path, format="png", dpi=dpi)
    plt.close(fig)


def _draw_ground(ax: Any, ground: tuple[int, int, int, int]) -> None:
    """The plane ``z = 0`` with a grid of unit cells."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    x0, x1, y0, y1 = ground
    plane = [[(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)]]
    ax.add_collection3d(Poly3DCollection(plane, facecolor="#e9e4da", edgecolor="#b8b0a0", zorder=0))
    grid = [[(x, y0, 0), (x, y1, 0)] for x in range(x0 + 1, x1)]
    grid += [[(x0, y, 0), (x1, y, 0)] for y in range(y0 + 1, y1)]
    ax.add_collection3d(Line3DCollection(grid, colors="#d3ccbd", linewidths=0.5, zorder=1))


def _draw_goal(ax: Any, xs: tuple[int, int], ys: tuple[int, int]) -> None:
    """A dashed outline of the footprint that the robot must reach."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    (x0, x1), (y0, y1) = xs, ys
    ring = [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0), (x0, y0, 0)]
    lines = Line3DCollection(
        [ring[i : i + 2] for i in range(4)],
        colors="#8a7f6a",
        linewidths=1.2,
        linestyles="--",
        zorder=1,
    )
    ax.add_collection3d(lines)
    ax.text(x1 - 0.5, y0 - 0.5, 0, "goal", fontsize=8, color="#6b6252", ha="center", zorder=1)


def _draw_route(
    ax: Any, path: list[tuple[float, float]], ground: tuple[int, int, int, int]
) -> None:
    """The route as a dashed line on the ground, and the goal as a line across the last leg
    (the last leg is done when the centre of mass crosses it, wherever it is across)."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    segments = [[(*path[i], 0), (*path[i + 1], 0)] for i in range(0, len(path) - 1, 2)]
    segments += [[(*path[i], 0), (*path[i + 1], 0)] for i in range(1, len(path) - 1, 2)]
    ax.add_collection3d(
        Line3DCollection(segments, colors="#8a7f6a", linewidths=1.2, linestyles="--", zorder=1)
    )
    ax0, (gx, gy) = path[-2][0], path[-1]
    x0, x1, y0, y1 = ground
    across = [(x0, gy, 0), (x1, gy, 0)] if ax0 == gx else [(gx, y0, 0), (gx, y1, 0)]
    ax.add_collection3d(Line3DCollection([across], colors="#6b6252", linewidths=1.6, zorder=1))
    ax.text(gx + 0.4, gy + 0.4, 0, "goal", fontsize=8, color="#6b6252", ha="center", zorder=1)


def _arrow(ax: Any, x: float, y: float, heading: str = "+x") -> None:
    """An arrow on the ground at ``(x, y)``, pointing along ``heading`` (``+x``, ``-y``, ...)."""
    vx, vy = _LEG_VECTORS[heading]
    ax.quiver(
        x, y, 0, 3 * vx, 3 * vy, 0, color="#333333", arrow_length_ratio=0.3, linewidth=1.5,
        zorder=3,
    )  # fmt: skip
    ax.text(x + 3.4 * vx, y + 3.4 * vy, 0, heading, fontsize=9, color="#333333", zorder=3,
            va="center")  # fmt: skip


def _fit(fig: Any, ax: Any, points: Sequence[Cell], rect: tuple[float, ...]) -> None:
    """Zoom and move the 3D axes so that ``points`` fill ``rect`` (figure fractions
    left, bottom, right, top): matplotlib does not fit a 3D scene to its axes."""
    import numpy as np
    from mpl_toolkits.mplot3d import proj3d

    fig.canvas.draw()
    xs, ys, zs = np.array(points, dtype=float).T
    px, py, _ = proj3d.proj_transform(xs, ys, zs, ax.get_proj())
    seen = fig.transFigure.inverted().transform(ax.transData.transform(np.c_[px, py]))
    (lx, ly), (hx, hy) = seen.min(axis=0), seen.max(axis=0)
    k = min((rect[2] - rect[0]) / (hx - lx), (rect[3] - rect[1]) / (hy - ly))
    box = ax.get_position()
    ax_x, ax_y = box.x0 + box.width / 2, box.y0 + box.height / 2
    # zooming by k scales the picture about the centre of the axes
    cx, cy = ax_x + k * ((lx + hx) / 2 - ax_x), ax_y + k * ((ly + hy) / 2 - ax_y)
    tx, ty = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
    ax.set_box_aspect(ax.get_box_aspect(), zoom=k)
    ax.set_position((box.x0 + tx - cx, box.y0 + ty - cy, box.width, box.height))


def _legend(fig: Any, replay: Replay, roles: list[int]) -> None:
    """The role colours, with how many modules have each role at this step."""
    from matplotlib.patches import Patch

    handles = [
        Patch(
            facecolor=role_colour(replay.role_names[i], replay.role_names),
            edgecolor="#333333",
            label=f"{ROLE_LABELS.get(replay.role_names[i], replay.role_names[i])}: "
            f"{roles.count(i)}",
        )
        for i in replay.used_roles()
    ]
    fig.legend(
        handles=handles,
        loc="lower center",
        frameon=False,
        fontsize=10,
        ncols=len(handles),
        bbox_to_anchor=(0.5, 0.01),
    )


_FACES = (  # outward normal, then the corners of that face of the unit cube at the origin
    ((1, 0, 0), ((1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1))),
    ((-1, 0, 0), ((0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1))),
    ((0, 1, 0), ((0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1))),
    ((0, -1, 0), ((0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1))),
    ((0, 0, 1), ((0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1))),
    ((0, 0, -1), ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0))),
)
_LIGHT = (0.35, -0.45, 0.82)  # towards the light, roughly from above the viewer


def _exposed_faces(
    cells: Sequence[Cell], roles: Sequence[int], names: Sequence[str]
) -> tuple[list[list[Cell]], list[tuple[Any, Any]]]:
    """Every module face that does not touch another module, with its fill (lit by
    its normal) and edge colour."""
    from matplotlib.colors import to_rgb

    occupied = set(cells)
    polygons: list[list[Cell]] = []
    colours: list[tuple[Any, Any]] = []
    shades: dict[tuple[int, int], tuple[Any, Any]] = {}
    for (x, y, z), r in zip(cells, roles, strict=True):
        for k, (normal, corners) in enumerate(_FACES):
            if (x + normal[0], y + normal[1], z + normal[2]) in occupied:
                continue
            if (r, k) not in shades:
                base = to_rgb(role_colour(names[r], names))
                light = sum(a * b for a, b in zip(normal, _LIGHT, strict=True))
                f = 0.62 + 0.38 * max(0.0, light)
                shades[r, k] = (
                    tuple(min(1.0, c * f) for c in base),
                    tuple(c * 0.5 for c in base),
                )
            polygons.append([(x + a, y + b, z + c) for a, b, c in corners])
            colours.append(shades[r, k])
    return polygons, colours


# -- the page ---------------------------------------------------------------------------------


def html_data(replay: Replay, step: int | None = None) -> dict[str, Any]:
    """The replay as the page embeds it.

    ``init`` is ``x, y, z, role`` per module, flat; each event is ``[t, moves, roles]``
    where a move is one integer ``id * 27 + (dx+1)*9 + (dy+1)*3 + (dz+1)`` and ``roles``
    is ``id, old, new`` flat, so that the page can replay it backwards too.
    """
    init: list[int] = []
    for (x, y, z), r in zip(replay.cells, replay.roles, strict=True):
        init += (x, y, z, r)
    events = []
    for e in replay.events:
        moves = [mid * 27 + (d[0] + 1) * 9 + (d[1] + 1) * 3 + (d[2] + 1) for mid, d in e.moves]
        roles = [v for change in e.roles for v in change]
        events.append([e.t, moves, roles])
    path = replay.route_path()
    return {
        "title": f"Robomotion, {replay.describe()}, {replay.n} modules",
        "n": replay.n,
        "last": replay.last,
        "goal": replay.goal,
        "start": replay.last if step is None else step,
        "roles": [ROLE_LABELS.get(r, r) for r in replay.role_names],
        "colours": [role_colour(r, replay.role_names) for r in replay.role_names],
        "used": replay.used_roles(),
        "lgroup": [r in ("lmain", "lchild1", "lchild2") for r in replay.role_names],
        "init": init,
        "events": events,
        # the route on the ground, and the measured distance after each event (None: the
        # page measures SPEC 7's mean x gained itself)
        "path": [[round(x, 4), round(y, 4)] for x, y in path],
        "dist": None
        if replay.measured is None
        else [round(replay.measured[e.t][0], 4) for e in replay.events],
    }


def render_html(
    replay: Replay,
    path: str | os.PathLike[str],
    step: int | None = None,
    *,
    azim: float = AZIM,
    elev: float = ELEV,
) -> None:
    """Write the self-contained interactive replay page, opening at ``step`` seen from
    the same ``azim`` and ``elev`` as ``render_png``."""
    data = html_data(replay, step)
    data["view"] = [azim, elev]
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    page = (
        _PAGE.replace("__TITLE__", html.escape(data["title"]))
        .replace("__STEPS__", str(replay.last))
        .replace("__DATA__", blob)
    )
    Path(path).write_text(page, encoding="utf-8")


_PAGE = r"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>__TITLE__: replay</title>
<style>
  body { margin: 0; font: 14px/1.4 system-ui, sans-serif; background: #f6f3ee; color: #222; }
  header { padding: 10px 16px 0; }
  h1 { font-size: 17px; margin: 0 0 2px; }
  #info { color: #555; }
  #bar { display: flex; gap: 10px; align-items: center; padding: 8px 16px; flex-wrap: wrap; }
  #slider { flex: 1; min-width: 200px; }
  button { font: inherit; padding: 3px 12px; }
  #legend span { display: inline-flex; align-items: center; margin-right: 12px; }
  #legend i { width: 12px; height: 12px; margin-right: 4px; border: 1px solid #333; }
  canvas { display: block; width: 100%; height: calc(100vh - 120px); min-height: 320px;
           cursor: grab; }
</style>
</head>
<body>
<header>
  <h1>__TITLE__</h1>
  <div id="info">step <b id="t">0</b> of __STEPS__ steps;
    distance travelled <b id="dist">0</b><span id="goal"></span> units.
    Drag to turn, wheel to zoom.</div>
</header>
<div id="bar">
  <button id="play">play</button>
  <input id="slider" type="range" min="0" max="__STEPS__" value="0">
  <label>speed <select id="speed">
    <option value="2">2</option><option value="5">5</option>
    <option value="10" selected>10</option><option value="25">25</option>
  </select> steps/s</label>
  <label><input id="lgroups" type="checkbox" checked> L-groups</label>
  <span id="legend"></span>
</div>
<canvas id="view"></canvas>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const n = D.n, pos = new Int32Array(3 * n), role = new Uint8Array(n);
for (let i = 0; i < n; i++) {
  pos.set(D.init.slice(4 * i, 4 * i + 3), 3 * i);
  role[i] = D.init[4 * i + 3];
}
let sumX0 = 0;
for (let i = 0; i < n; i++) sumX0 += pos[3 * i];
let sumX = sumX0, applied = 0, t = 0;  // events applied so far; the step shown

function apply(e, sign) {
  for (const code of e[1]) {
    const id = Math.floor(code / 27), d = code % 27;
    const dx = Math.floor(d / 9) - 1, dy = Math.floor(d / 3) % 3 - 1, dz = d % 3 - 1;
    pos[3 * id] += sign * dx; pos[3 * id + 1] += sign * dy; pos[3 * id + 2] += sign * dz;
    sumX += sign * dx;
  }
  const r = e[2];
  for (let k = 0; k < r.length; k += 3) role[r[k]] = sign > 0 ? r[k + 2] : r[k + 1];
}
function goTo(step) {
  while (applied < D.events.length && D.events[applied][0] <= step) apply(D.events[applied++], 1);
  while (applied > 0 && D.events[applied - 1][0] > step) apply(D.events[--applied], -1);
  t = step;
  document.getElementById("slider").value = step;
  document.getElementById("t").textContent = step;
  document.getElementById("dist").textContent = (D.dist === null
    ? (sumX - sumX0) / n : applied ? D.dist[applied - 1] : 0).toFixed(2);
  draw();
}

const canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
let yaw = D.view[0] * Math.PI / 180, pitch = D.view[1] * Math.PI / 180, zoom = 1;
const FACES = [  // normal, then the four corners of that face of the unit cube at the origin
  [[1, 0, 0], [[1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 0, 1]]],
  [[-1, 0, 0], [[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]]],
  [[0, 1, 0], [[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1]]],
  [[0, -1, 0], [[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]]],
  [[0, 0, 1], [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]],
  [[0, 0, -1], [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]],
];
const LIGHT = [0.35, -0.45, 0.82];
function shade(hex, k) {
  const v = parseInt(hex.slice(1), 16);
  const c = [v >> 16, (v >> 8) & 255, v & 255].map(x => Math.min(255, Math.round(x * k)));
  return "rgb(" + c.join(",") + ")";
}
const FILL = D.colours.map(c => FACES.map(f => {
  const l = f[0][0] * LIGHT[0] + f[0][1] * LIGHT[1] + f[0][2] * LIGHT[2];
  return shade(c, 0.62 + 0.38 * Math.max(0, l));
}));
const EDGE = D.colours.map(c => shade(c, 0.5));

// the ground: every cell the robot stands on in the whole replay (whichever way it goes,
// reversed or turned), and the goal ahead of the start, with a margin
let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity, zTop = 0;
for (let i = 0; i < n; i++) {
  x0 = Math.min(x0, pos[3 * i]); x1 = Math.max(x1, pos[3 * i]);
  y0 = Math.min(y0, pos[3 * i + 1]); y1 = Math.max(y1, pos[3 * i + 1]);
  zTop = Math.max(zTop, pos[3 * i + 2]);
}
let tx0 = x0, tx1 = x1 + (D.path.length ? 0 : D.goal || 0), ty0 = y0, ty1 = y1;
for (const [rx, ry] of D.path) {  // a route: the ground covers all of it
  tx0 = Math.min(tx0, Math.floor(rx)); tx1 = Math.max(tx1, Math.floor(rx));
  ty0 = Math.min(ty0, Math.floor(ry)); ty1 = Math.max(ty1, Math.floor(ry));
}
{
  const p = Int32Array.from(pos);
  for (const e of D.events) for (const code of e[1]) {
    const id = Math.floor(code / 27), d = code % 27;
    const x = p[3 * id] += Math.floor(d / 9) - 1, y = p[3 * id + 1] += Math.floor(d / 3) % 3 - 1;
    const z = p[3 * id + 2] += d % 3 - 1;
    tx0 = Math.min(tx0, x); tx1 = Math.max(tx1, x); ty0 = Math.min(ty0, y); ty1 = Math.max(ty1, y);
    zTop = Math.max(zTop, z);
  }
}
const gx0 = tx0 - 1, gx1 = tx1 + 2, gy0 = ty0 - 1, gy1 = ty1 + 2;
// the frame follows the robot: centred on its bounding box at the step shown, as large as
// the robot at the start with its way to the goal (so the zoom stays put while it travels)
const span0 = D.path.length
  ? Math.hypot(Math.min(tx1 - tx0, x1 - x0 + 16) + 3, Math.min(ty1 - ty0, y1 - y0 + 16) + 3,
               zTop + 1)
  : Math.hypot(x1 - x0 + 3 + (D.goal || 0), y1 - y0 + 3, zTop + 1);
function robotCentre() {
  let bx0 = Infinity, bx1 = -Infinity, by0 = Infinity, by1 = -Infinity;
  for (let i = 0; i < n; i++) {
    const x = pos[3 * i], y = pos[3 * i + 1];
    if (x < bx0) bx0 = x; if (x > bx1) bx1 = x; if (y < by0) by0 = y; if (y > by1) by1 = y;
  }
  return [(bx0 + bx1 + 1) / 2, (by0 + by1 + 1) / 2, (zTop + 1) / 2];
}

function draw() {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const eye = [cp * cy, cp * sy, sp];         // towards the viewer
  const right = [-sy, cy, 0], up = [-sp * cy, -sp * sy, cp];
  const centre = robotCentre();
  const scale = zoom * 0.95 * Math.min(w, h * 1.3) / span0;
  const px = p => w / 2 + scale * ((p[0] - centre[0]) * right[0] + (p[1] - centre[1]) * right[1]);
  const py = p => h / 2 - scale * ((p[0] - centre[0]) * up[0] + (p[1] - centre[1]) * up[1]
                                   + (p[2] - centre[2]) * up[2]);
  function quad(pts, fill, stroke, width) {
    ctx.beginPath();
    pts.forEach((p, k) => k ? ctx.lineTo(px(p), py(p)) : ctx.moveTo(px(p), py(p)));
    ctx.closePath();
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = width; ctx.stroke(); }
  }
  // ground plane with a unit grid (seen from below when the view is tilted under it)
  quad([[gx0, gy0, 0], [gx1, gy0, 0], [gx1, gy1, 0], [gx0, gy1, 0]], "#e9e4da", "#b8b0a0", 1);
  ctx.strokeStyle = "#d3ccbd"; ctx.lineWidth = 0.6; ctx.beginPath();
  for (let x = gx0 + 1; x < gx1; x++) {
    ctx.moveTo(px([x, gy0, 0]), py([x, gy0, 0])); ctx.lineTo(px([x, gy1, 0]), py([x, gy1, 0]));
  }
  for (let y = gy0 + 1; y < gy1; y++) {
    ctx.moveTo(px([gx0, y, 0]), py([gx0, y, 0])); ctx.lineTo(px([gx1, y, 0]), py([gx1, y, 0]));
  }
  ctx.stroke();
  if (D.path.length) {  // the route, dashed, to the goal
    ctx.strokeStyle = "#8a7f6a"; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]); ctx.beginPath();
    D.path.forEach(([x, y], k) => k ? ctx.lineTo(px([x, y, 0]), py([x, y, 0]))
                                    : ctx.moveTo(px([x, y, 0]), py([x, y, 0])));
    ctx.stroke(); ctx.setLineDash([]);
    // the goal: a line across the last leg (done when the centre of mass crosses it)
    const [ax0] = D.path[D.path.length - 2], [gx, gy] = D.path[D.path.length - 1];
    const across = ax0 === gx ? [[gx0, gy, 0], [gx1, gy, 0]] : [[gx, gy0, 0], [gx, gy1, 0]];
    ctx.strokeStyle = "#6b6252"; ctx.lineWidth = 2; ctx.beginPath();
    ctx.moveTo(px(across[0]), py(across[0])); ctx.lineTo(px(across[1]), py(across[1]));
    ctx.stroke();
  }
  // the modules shown, far to near; a face against another shown module is not drawn
  const showL = document.getElementById("lgroups").checked;
  const shown = [], occ = new Set();
  for (let i = 0; i < n; i++) {
    if (!showL && D.lgroup[role[i]]) continue;
    shown.push(i);
    occ.add(pos[3 * i] + "," + pos[3 * i + 1] + "," + pos[3 * i + 2]);
  }
  const depth = i => pos[3 * i] * eye[0] + pos[3 * i + 1] * eye[1] + pos[3 * i + 2] * eye[2];
  shown.sort((a, b) => depth(a) - depth(b));
  const visible = FACES.map((f, k) => k).filter(k =>
    FACES[k][0][0] * eye[0] + FACES[k][0][1] * eye[1] + FACES[k][0][2] * eye[2] > 1e-9);
  const lw = Math.max(0.3, Math.min(1, scale / 30));
  for (const i of shown) {
    const x = pos[3 * i], y = pos[3 * i + 1], z = pos[3 * i + 2];
    for (const k of visible) {
      const nrm = FACES[k][0];
      if (occ.has((x + nrm[0]) + "," + (y + nrm[1]) + "," + (z + nrm[2]))) continue;
      quad(FACES[k][1].map(c => [x + c[0], y + c[1], z + c[2]]), FILL[role[i]][k],
           EDGE[role[i]], lw);
    }
  }
}

let timer = null;
function stop() { clearInterval(timer); timer = null; play.textContent = "play"; }
const play = document.getElementById("play"), slider = document.getElementById("slider");
play.onclick = () => {
  if (timer) return stop();
  if (t >= D.last) goTo(0);
  play.textContent = "pause";
  timer = setInterval(() => (t >= D.last ? stop() : goTo(t + 1)),
                      1000 / Number(document.getElementById("speed").value));
};
document.getElementById("speed").onchange = () => { if (timer) { stop(); play.onclick(); } };
slider.oninput = () => goTo(Number(slider.value));
document.getElementById("lgroups").onchange = draw;
let drag = null;
canvas.onpointerdown = e => {
  drag = [e.clientX, e.clientY];
  canvas.setPointerCapture(e.pointerId);
};
canvas.onpointerup = () => { drag = null; };
canvas.onpointermove = e => {
  if (!drag) return;
  yaw -= (e.clientX - drag[0]) * 0.01;
  pitch = Math.max(-1.5, Math.min(1.5, pitch + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY];
  draw();
};
canvas.onwheel = e => {
  e.preventDefault();
  zoom = Math.max(0.2, Math.min(8, zoom * Math.exp(-e.deltaY * 0.001)));
  draw();
};
window.onresize = draw;
const legend = document.getElementById("legend");
D.used.forEach(k => {
  const s = document.createElement("span"), i = document.createElement("i");
  i.style.background = D.colours[k];
  s.append(i, D.roles[k]);
  legend.append(s);
});
if (D.goal !== null) document.getElementById("goal").textContent = " of " + D.goal;
goTo(Math.max(0, Math.min(D.last, D.start)));
</script>
</body>
</html>
"""


__all__ = [
    "ROLE_COLOURS",
    "Event",
    "Replay",
    "html_data",
    "load_replay",
    "render_html",
    "render_png",
    "role_colour",
]
