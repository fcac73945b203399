"""How long a change of direction takes to take full effect (the figures of the README).

For one reversal requested at step ``at`` of a cube run:

- ``acknowledged``: steps from the request until an L-main of every tunnel has acknowledged it
  (the controller's view);
- ``all_reversed``: steps until every L-main of the robot has acted on it (read from the
  roles by this measurement, which no module sees);
- ``turned``: steps until the centre of mass turned: its furthest point along the old
  direction, after which it only comes back;
- ``full_effect``: what the reversal costs, in steps, against one that took effect at once
  and at the forward speed ``v`` measured before the request: ``(T - at) - (x(at) - x(T)) / v``
  at the last step ``T`` (``x``: the distance travelled).  The robot moving back at full speed
  from step ``at + full_effect`` on would be where it is at ``T``.

    python -m robomotion_actors.runs.steering --side 8 --drop 0.3

and a robustness sweep of reversals (``--sweep``): every combination of the sides, seeds,
faults (none; drop 0.3; every fault of the suite; drop 0.3 with controller loss 0.5 and reach
0.3), request schedules (one at step 40; two at 30 and 60; three at 12, 14 and 16) and the
three reproducible models; a run passes with no violation, no deadlock, a front skew of at most
1 and, over its last 60 steps, at least half a unit travelled the way the last request says.

    python -m robomotion_actors.runs.steering --sweep --sides 4,6 --seeds 3

For one left turn (CHANGE-DIRECTION; ``--right``: a right turn) requested at step ``at`` of a
box ``length x 2 x 2`` (the robot turns are built for so far; ``--turn``):

- ``acknowledged``: steps from the request until the junction was committed (its L-main's
  acknowledgement reached the controller);
- ``old_section_gone``: steps until no module is left behind the junction (the smallest ``x``
  of the modules reached its final value: the old section was taken apart through it);
- ``full_effect``: what the turn costs, in steps, against one that took effect at once at the
  forward speed ``v`` measured before the request: ``(T - at) - (y(T) - y(at)) / v`` at the last
  step ``T`` (``y``: the mean ``y``, negated for a right turn).  The robot moving along the new
  axis at full speed from step ``at + full_effect`` on would be where it is at ``T``.

    python -m robomotion_actors.runs.steering --turn --length 8 --seeds 5 [--right]

(``--width`` and ``--height`` give other boxes; ``--after``, the steps run after the request,
300 unless told: the cube of side 8 needs 600 to 900 for its turn to take full effect.)

and a robustness sweep of routes with several requests (``--routes``: the families of
:data:`ROUTES`, on boxes ``--boxes``, seeds ``--first-seed`` .. ``--seeds``, the three models,
drop 0 and 0.3, the first turn left and right); a run passes with no violation, no deadlock, a
front skew of at most 1, every leg done, every request acknowledged and, when the route ends
with a reversal, its last leg in at most 1.5 times the steps of the one before:

    python -m robomotion_actors.runs.steering --routes reverse-after-turn,u,s --boxes 8x4x2

(``--unbuilt``: the controller sends the requests it would refuse, ``steering_refusal``, to try
a shape or a family the roles are not yet said to be built for; ``--max-steps``: the steps a run
may take, 3000 unless told: a U or an S of twelve side by side with loss needs more.)

and how long a reversal asked during a turn is held (``--hold``: asked as soon as the turn is
acknowledged, the L-mains hold it until the junction is gone; roles/turn.py ``holds_reverse``),
on boxes ``--boxes``, seeds ``--first-seed`` .. ``--seeds``, the three models, drop 0 and 0.3,
left and right: the steps from its first broadcast until an L-main first acts on it
(``held``) and until it is acknowledged, and per box and drop the least, median and most:

    python -m robomotion_actors.runs.steering --hold --boxes 8x2x2,8x4x4 --seeds 2
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
from typing import Any

from ..physics.lattice import unpack
from ..transport import Faults
from .builders import box as box_layout
from .builders import cube
from .controller import ControlError
from .scenario import headed
from .sim import Simulation


def reversal_effect(
    side: int = 8,
    *,
    model: str = "serial",
    seed: int = 1,
    drop: float = 0.0,
    at: int = 60,
    after: int = 240,
    reach: float = 1.0,
    controller_drop: float = 0.0,
) -> dict[str, Any]:
    """The figures of one reversal at step ``at``, the run going on ``after`` steps more."""
    track = [0.0]
    everyone: list[int | None] = [None]
    box: list[Simulation] = []

    def progress(t: int, distance: float) -> None:
        track.append(distance)
        if everyone[0] is None and t >= at:
            if all(m.role.rev >= 1 for m in box[0].runtime.modules if m.role.name == "lmain"):
                everyone[0] = t

    sim = Simulation(
        cube(side),
        model=model,
        seed=seed,
        goal=None,
        max_steps=at + after,
        faults=Faults(drop=drop, controller_drop=controller_drop),
        control=[("reverse", at, None)],
        controller_options={"reach": reach},
        progress=progress,
    )
    box.append(sim)
    outcome = asyncio.run(sim.run())
    m = outcome.metrics
    [record] = m["control"]
    speed = (track[at] - track[at // 4]) / (at - at // 4)  # forward, after the start-up
    top = max(range(at, len(track)), key=lambda t: track[t])
    end = len(track) - 1
    full = (end - at) - (track[at] - track[end]) / speed
    return {
        "side": side,
        "model": model,
        "seed": seed,
        "drop": drop,
        "requested_at": at,
        "forward_speed": speed,
        "backward_speed": (track[top] - track[-1]) / (len(track) - 1 - top),
        "acknowledged": record["acknowledged"] - at if record["acknowledged"] else None,
        "all_reversed": everyone[0] - at if everyone[0] is not None else None,
        "turned": top - at,
        "full_effect": round(full, 1),
        "reach": reach,
        "controller_drop": controller_drop,
        "violations": m["violations"],
        "deadlock": m["deadlock"],
        "front_skew": m["front_skew"],
    }


def turn_effect(
    length: int = 8,
    *,
    model: str = "serial",
    seed: int = 1,
    drop: float = 0.0,
    at: int = 60,
    after: int = 300,
    controller_drop: float = 0.0,
    right: bool = False,
    width: int = 2,
    height: int = 2,
) -> dict[str, Any]:
    """The figures of one left (or right) turn at step ``at`` of a box ``length x width x
    height`` (one of the shapes turns are built for: width and height 2 to 8, even; 8 x 8 x 8
    is the cube of side 8)."""
    sign = -1 if right else 1  # along the new axis: +y (left) or -y (right)
    means: list[tuple[float, float]] = []  # the centre of mass after each step
    lowest: list[int] = []  # the smallest x of a module after each step
    holder: list[Simulation] = []

    def progress(t: int, distance: float) -> None:
        world = holder[0].runtime.world
        cells = [unpack(world.pos[i]) for i in range(world.n)]
        y = sign * sum(c[1] for c in cells) / world.n
        means.append((sum(c[0] for c in cells) / world.n, y))
        lowest.append(min(c[0] for c in cells))

    sim = Simulation(
        box_layout(length, width, height),
        model=model,
        seed=seed,
        goal=None,
        max_steps=at + after,
        faults=Faults(drop=drop, controller_drop=controller_drop),
        control=[("turn-right" if right else "turn-left", at, None)],
        progress=progress,
    )
    holder.append(sim)
    outcome = asyncio.run(sim.run())
    m = outcome.metrics
    [record] = m["control"]
    start = at // 4
    speed = (means[at - 1][0] - means[start - 1][0]) / (at - start)  # along x, before
    end = len(means)  # the last step
    gone = next(t for t in range(1, end + 1) if lowest[t - 1] >= lowest[-1])
    full = (end - at) - (means[-1][1] - means[at - 1][1]) / speed
    tail = min(100, end - at)
    return {
        "length": length,
        "sides": [length, width, height],
        "turn": "right" if right else "left",
        "model": model,
        "seed": seed,
        "drop": drop,
        "controller_drop": controller_drop,
        "requested_at": at,
        "forward_speed": round(speed, 4),
        "speed_after": round((means[-1][1] - means[-1 - tail][1]) / tail, 4),
        "acknowledged": record["acknowledged"] - at if record["acknowledged"] else None,
        "old_section_gone": gone - at,
        "full_effect": round(full, 1),
        "violations": m["violations"],
        "deadlock": m["deadlock"],
    }


def reversal_hold(
    sides: tuple[int, int, int],
    *,
    model: str = "serial",
    seed: int = 1,
    drop: float = 0.0,
    turn: str = "turn-left",
    at_distance: float = 2.0,
    max_steps: int = 700,
) -> dict[str, Any]:
    """A turn at ``at_distance`` units and a reversal asked with it (the controller sends it
    once the turn is acknowledged): the steps from the reversal's first broadcast until an
    L-main first acts on it (``held``) and until it is acknowledged."""
    first: list[int | None] = [None]
    holder: list[Simulation] = []

    def progress(t: int, distance: float) -> None:
        if first[0] is None:
            mods = holder[0].runtime.modules
            if any(m.role.name == "lmain" and getattr(m.role, "rev", 0) >= 1 for m in mods):
                first[0] = t

    sim = Simulation(
        box_layout(*sides),
        model=model,
        seed=seed,
        goal=None,
        max_steps=max_steps,
        faults=Faults(drop=drop),
        control=[(turn, None, at_distance), ("reverse", None, at_distance)],
        progress=progress,
    )
    holder.append(sim)
    m = asyncio.run(sim.run()).metrics
    turned, reversed_ = m["control"]
    sent = reversed_["first_sent"]
    return {
        "box": "x".join(map(str, sides)), "model": model, "seed": seed, "drop": drop,
        "turn": turn, "turn_acknowledged": turned["acknowledged"], "reverse_sent": sent,
        "held": None if sent is None or first[0] is None else first[0] - sent,
        "acknowledged": None if reversed_["acknowledged"] is None or sent is None
        else reversed_["acknowledged"] - sent,
        "violations": m["violations"], "deadlock": bool(m["deadlock"]),
    }  # fmt: skip


EVERY_FAULT = Faults(drop=0.3, duplicate=0.1, delay_max=3, skip_turn=0.2, move_delay_max=3)
SWEEP_FAULTS = {
    "none": (Faults(), 1.0),
    "drop": (Faults(drop=0.3), 1.0),
    "every": (EVERY_FAULT, 1.0),
    "controller": (Faults(drop=0.3, controller_drop=0.5), 0.3),
}
SCHEDULES = {"one": (40,), "two": (30, 60), "burst": (12, 14, 16)}
MODELS = ("serial", "synchronous", "asynchronous")


def sweep_run(side: int, seed: int, faults: str, schedule: str, model: str) -> dict[str, Any]:
    """One run of the sweep, and whether it passed."""
    f, reach = SWEEP_FAULTS[faults]
    at = SCHEDULES[schedule]
    steps = 400 if faults == "every" else 250
    track = [0.0]
    sim = Simulation(
        cube(side),
        model=model,
        seed=seed,
        goal=None,
        max_steps=steps,
        faults=f,
        control=[("reverse", t, None) for t in at],
        controller_options={"reach": reach},
        watchdog=150,
        progress=lambda t, d: track.append(d),
    )
    m = asyncio.run(sim.run()).metrics
    way = -1 if len(at) % 2 else 1
    last = (track[-1] - track[-61]) * way
    ok = m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1 and last >= 0.5
    return {
        "side": side, "seed": seed, "faults": faults, "schedule": schedule, "model": model,
        "ok": ok, "violations": m["violations"], "deadlock": m["deadlock"],
        "front_skew": m["front_skew"], "last_60_steps": round(last, 2),
    }  # fmt: skip


# Route families: (legs, requests at distances) for a first turn ``t`` ("turn-left" or
# "turn-right"), its new axis ``a`` ("+y" or "-y") and ``b`` the opposite one.  Facing -y (after a
# left turn, reversed) left is +x; facing +y it is -x.
_OTHER = {"turn-left": "turn-right", "turn-right": "turn-left"}


def route_plan(family: str, t: str) -> tuple[list, list, bool]:
    """The legs, the requests (kind, at distance) and whether the route ends with a reversal."""
    a = headed("+x", t)
    b = headed(a, "reverse")
    if family == "l":  # one turn: the L-shaped route of the turn tests
        return [("+x", 3), (a, 8)], [(t, 2)], False
    if family == "reverse-after-turn":
        return [("+x", 3), (a, 4), (b, 4)], [(t, 2), ("reverse", 7)], True
    if family in ("u", "s"):  # a second turn the same way (a U) or the other way (an S)
        second = t if family == "u" else _OTHER[t]
        c = headed(a, second)
        legs = [("+x", 3), (a, 5), (c, 4), (headed(c, "reverse"), 4)]
        return legs, [(t, 2), (second, 6), ("reverse", 12)], True
    if family == "turn-after-reversal":
        c = headed("-x", t)
        legs = [("+x", 3), ("-x", 4), (c, 4), (headed(c, "reverse"), 4)]
        return legs, [("reverse", 3), (t, 6), ("reverse", 11)], True
    if family == "turn-reverse-reverse":  # two reversals after a turn
        return [("+x", 3), (a, 4), (b, 4), (a, 4)], [(t, 2), ("reverse", 7), ("reverse", 11)], True
    if family == "turn-reverse-turn":
        c = headed(b, "turn-left")
        legs = [("+x", 3), (a, 4), (b, 4), (c, 4)]
        return legs, [(t, 2), ("reverse", 7), ("turn-left", 10)], False
    raise ValueError(f"unknown route family {family!r}; choose from {', '.join(ROUTES)}")


ROUTES = (
    "l",
    "reverse-after-turn",
    "turn-reverse-reverse",
    "u",
    "s",
    "turn-after-reversal",
    "turn-reverse-turn",
)


def route_run(
    family: str,
    sides: tuple[int, int, int],
    seed: int,
    model: str,
    drop: float,
    turn: str,
    *,
    unbuilt: bool = False,
    max_steps: int = 3000,
) -> dict[str, Any]:
    """One run of the routes sweep, and whether it passed (``unbuilt``: the controller sends
    requests it would refuse, to try them; ``max_steps``: the steps a run may take)."""
    legs, requests, back = route_plan(family, turn)
    sim = Simulation(
        box_layout(*sides),
        model=model,
        seed=seed,
        goal=None,
        max_steps=max_steps,
        faults=Faults(drop=drop),
        control=[(kind, None, float(at)) for kind, at in requests],
        route=legs,
        controller_options={"unbuilt": True} if unbuilt else None,
    )
    m = asyncio.run(sim.run()).metrics
    done = [leg["done_at"] for leg in m["route"]]
    acknowledged = all(c["acknowledged"] is not None for c in m["control"])
    ok = m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    ok = ok and None not in done and acknowledged
    if ok and back:
        ok = done[-1] - done[-2] <= 1.5 * (done[-2] - done[-3])
    return {
        "family": family, "box": "x".join(map(str, sides)), "seed": seed, "model": model,
        "drop": drop, "turn": turn, "ok": ok, "violations": m["violations"],
        "deadlock": bool(m["deadlock"]), "front_skew": m["front_skew"], "legs_done_at": done,
        "acknowledged": acknowledged,
    }  # fmt: skip


def _boxes(text: str) -> list[tuple[int, int, int]]:
    """``--boxes``: ``LxWxH`` boxes, comma-separated, as the scenario's box (even sides, the
    length at least 4, width and height at least 2)."""
    boxes = []
    for b in text.split(","):
        try:
            sides = tuple(int(v) for v in b.split("x"))
        except ValueError:
            sides = ()
        if len(sides) != 3 or any(v % 2 for v in sides) or sides[0] < 4 or min(sides) < 2:
            raise argparse.ArgumentTypeError(
                f"{b!r}: a box is LENGTHxWIDTHxHEIGHT, even sides, length >= 4, others >= 2"
            )
        boxes.append(sides)
    return boxes


def _positive(text: str) -> int:
    """``--max-steps``: a whole number of steps, at least 1."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: a number of steps, at least 1")
    return n


def _families(text: str) -> list[str]:
    """``--routes``: families of :data:`ROUTES`, comma-separated."""
    families = [f for f in text.split(",") if f]
    for f in families:
        if f not in ROUTES:
            raise argparse.ArgumentTypeError(f"{f!r}: choose from {', '.join(ROUTES)}")
    return families


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--side", type=int, default=8)
    p.add_argument("--model", default="serial")
    p.add_argument("--seeds", type=int, default=5, help="seeds 1 .. N")
    p.add_argument("--drop", type=float, default=0.0)
    p.add_argument("--at", type=int, default=60)
    p.add_argument("--reach", type=float, default=1.0)
    p.add_argument("--controller-drop", type=float, default=0.0)
    p.add_argument("--sweep", action="store_true", help="the robustness sweep instead")
    p.add_argument("--sides", default="4,6", help="sweep: sides, comma-separated")
    p.add_argument("--first-seed", type=int, default=1, help="sweep: seeds first .. --seeds")
    p.add_argument("--turn", action="store_true", help="a left turn of a box LENGTH x W x H")
    p.add_argument("--length", type=int, default=8, help="turn: the box's length")
    p.add_argument("--width", type=int, default=2, help="turn: the box's width (2 to 8)")
    p.add_argument("--height", type=int, default=2, help="turn: the box's height (2 to 8)")
    p.add_argument("--right", action="store_true", help="turn: a right turn instead")
    p.add_argument(
        "--after", type=int, default=300, help="turn: steps run after the request (a big robot)"
    )
    p.add_argument(
        "--routes", type=_families, default=[], help="the routes sweep: families, comma-separated"
    )
    p.add_argument(
        "--boxes", type=_boxes, default="8x2x2", help="routes: boxes, comma-separated (8x4x2)"
    )
    p.add_argument("--hold", action="store_true", help="how long a reversal during a turn waits")
    p.add_argument(
        "--unbuilt",
        action="store_true",
        help="routes: send the requests the controller refuses (to try them)",
    )
    p.add_argument(
        "--max-steps",
        type=_positive,
        default=3000,
        help="routes: the steps a run may take (twelve side by side with loss need more)",
    )
    args = p.parse_args()
    if args.hold:
        for sides in args.boxes:
            for drop in (0.0, 0.3):
                held = []
                for seed in range(args.first_seed, args.seeds + 1):
                    for model in MODELS:
                        for turn in ("turn-left", "turn-right"):
                            r = reversal_hold(sides, model=model, seed=seed, drop=drop, turn=turn)
                            print(json.dumps(r), flush=True)
                            if r["held"] is not None:
                                held.append(r["held"])
                summary = {"box": "x".join(map(str, sides)), "drop": drop, "runs": len(held)}
                if held:
                    summary.update(least=min(held), median=statistics.median(held), most=max(held))
                print(json.dumps(summary), flush=True)
        return
    if args.routes:
        counts = {"runs": 0, "failed": 0, "violations": 0, "deadlocks": 0}
        for family in args.routes:
            for sides in args.boxes:
                for seed in range(args.first_seed, args.seeds + 1):
                    for model in MODELS:
                        for drop in (0.0, 0.3):
                            for turn in ("turn-left", "turn-right"):
                                try:
                                    r = route_run(
                                        family, sides, seed, model, drop, turn,
                                        unbuilt=args.unbuilt, max_steps=args.max_steps,
                                    )  # fmt: skip
                                except ControlError as e:  # the controller refuses it
                                    p.error(f"{family} on box {'x'.join(map(str, sides))}: {e}")
                                counts["runs"] += 1
                                counts["violations"] += r["violations"]
                                counts["deadlocks"] += r["deadlock"]
                                if not r["ok"]:
                                    counts["failed"] += 1
                                    print(json.dumps(r), flush=True)
        print(json.dumps(counts))
        return
    if args.turn:
        for seed in range(1, args.seeds + 1):
            figures = turn_effect(
                args.length,
                model=args.model,
                seed=seed,
                drop=args.drop,
                at=args.at,
                controller_drop=args.controller_drop,
                right=args.right,
                after=args.after,
                width=args.width,
                height=args.height,
            )
            print(json.dumps(figures))
        return
    if args.sweep:
        runs = failed = 0
        for side in (int(v) for v in args.sides.split(",")):
            for seed in range(args.first_seed, args.seeds + 1):
                for faults in SWEEP_FAULTS:
                    for schedule in SCHEDULES:
                        for model in MODELS:
                            r = sweep_run(side, seed, faults, schedule, model)
                            runs += 1
                            if not r["ok"]:
                                failed += 1
                                print(json.dumps(r), flush=True)
        print(json.dumps({"runs": runs, "failed": failed}))
        return
    for seed in range(1, args.seeds + 1):
        figures = reversal_effect(
            args.side,
            model=args.model,
            seed=seed,
            drop=args.drop,
            at=args.at,
            reach=args.reach,
            controller_drop=args.controller_drop,
        )
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
