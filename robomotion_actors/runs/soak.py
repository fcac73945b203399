"""The soak: many seeded faulty runs, each checked for safety and then for liveness.

    case = draw_case(7, 42)          # run 42 of the soak of seed 7: every parameter drawn
    row, outcome = run_case(case)    # the run, and its row of the table
    rows = run_soak(7, 1000, jobs=2) # rows in index order, whatever the number of jobs

Every run of a soak has two phases (SPEC 3 and 5, the paper's promise):

- **safety**: steps ``1 .. heal_at`` under the drawn faults (drop up to 0.5,
  duplication, delay, a bounded mailbox, skipped turns and pauses, slow moves),
  with the invariants checked at every step;
- **liveness**: from step ``heal_at + 1`` the faults are healed (what was already
  drawn, messages in flight and moves under way, runs its course) and the robot
  must reach its goal within ``bound`` more steps.  A stall (no move for the
  watchdog's steps) is a deadlock, reported with the stuck L-groups.

A run's parameters depend only on the soak seed and the run's index (each drawn
from its own stream), so the soak of 30 runs is the start of the soak of 1,000
of the same seed, and ``robomotion soak --seed S --replay I`` replays run ``I``.
Each case is also a plain scenario (``Case.scenario``): ``robomotion run`` runs
it to the same trace.

Some runs are steered (SPEC 6): up to three REVERSE-DIRECTION requests at random
steps of the safety phase, the controller's first broadcast reaching a drawn
fraction of the modules and its copies lost with a drawn ``controller_drop``
(healed with the other faults).  The goal stays the distance along +x: after an
odd number of reversals the soak adds one more at step ``heal_at + 1``, the first
of the liveness phase, and the liveness bound counts the distance a reversed
robot may have lost (``liveness_bound``).

Some runs turn (``draw_turn``, a stream of its own, so the other runs keep every
parameter): a box of one of the cross-sections ``TURN_SECTIONS`` (one tunnel, two or three
stacked, two side by side, two by two, and the larger turns up to four by four, the cube of
side 8's; four or more side by side at least ``TURN_LENGTH`` slices long) on an L-shaped route,
``d`` units along +x and then ``e`` along +y (a left turn) or -y (a right one), the
CHANGE-DIRECTION requested when the robot has come ``d`` units, in whichever phase that falls;
the liveness bound adds ``turn_cost`` for the old section to come round the corner.
"""

from __future__ import annotations

import asyncio
import math
import multiprocessing
import os
import signal
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from multiprocessing.connection import wait
from typing import Any

from ..random_streams import stream
from .controller import TURN_LANES_LONG, TURN_LENGTH, steering_refusal
from .scenario import Scenario
from .sim import Outcome

SOAK_MODELS = ("serial", "synchronous", "asynchronous")
SIDES = (4, 6, 8, 10, 12)
SIDE_WEIGHTS = (40, 27, 17, 10, 6)  # most runs small
WIDTHS = (2, 4, 6, 8, 10, 12)
WIDTH_WEIGHTS = (25, 25, 20, 14, 10, 6)
MAX_SIDE = 12
WATCHDOG = 200  # steps without a move, in either phase, before a deadlock is declared
REVERSAL_COUNTS = (0, 1, 2, 3)
REVERSAL_WEIGHTS = (55, 25, 12, 8)  # most runs 0 or 1
STEPS_PER_UNIT_FASTEST = 8  # no run goes faster (fault-free at best: 9 steps a unit over 20)
STEPS_PER_UNIT_LIVENESS = 40  # a fault-free robot needs 10.6 to 23.3 steps a unit
SETTLE = 200  # steps for what the healed faults leave to settle
REVERSAL_COST = 100  # steps a reversal may take to turn the robot round
TURN_SHARE = 0.15  # of the runs turn
# Cross-sections (width, height) of the turning runs: one tunnel; two or three stacked; two side
# by side; two by two; and the larger turns (three or four side by side or stacked, grids up to
# four by four: the cube of side 8's).  A run of four or more side by side is drawn at least
# TURN_LENGTH slices long (runs/controller.py; the table's draws: a shorter robot turns too).
TURN_SECTIONS = (
    (2, 2), (2, 4), (2, 6), (4, 2), (4, 4),
    (6, 2), (2, 8), (6, 4), (4, 6), (6, 6), (8, 2), (8, 4), (8, 8),
)  # fmt: skip
TURN_COST = 300  # steps a turn may cost, for a tunnel or two each way (fault-free: 50 to 90;
# README, "How long a turn takes"); a turn of k > 2 tunnels one way may cost k - 1 times that
# (the cube of side 8, four by four: 237 to 264 fault-free, up to 456 with drop 0.3)


@dataclass(frozen=True)
class Case:
    """One run of a soak, every parameter explicit (drawn, or shrunk)."""

    sides: tuple[int, int, int]  # length along x, width, height
    model: str
    seed: int  # the run's own seed (faults, schedules)
    drop: float = 0.0
    duplicate: float = 0.0
    delay_max: int = 0
    mailbox_capacity: int = 0
    skip_turn: float = 0.0
    pause: float = 0.0
    pause_max: int = 0
    move_delay_max: int = 1
    latency: tuple[float, float] | None = None  # asynchronous model only
    period_jitter: float | None = None  # asynchronous model only
    heal_at: int = 1  # the last step of the safety phase
    bound: int = 1000  # steps the liveness phase may take to reach the goal
    stop_at: int | None = None  # stop earlier than heal_at + bound (a shrunk violation)
    # REVERSE-DIRECTION requests (SPEC 6) at these steps of the safety phase (drawn
    # by ``draw_controller_requests``); after an odd number, one more at heal_at + 1.
    reversals: tuple[int, ...] = ()
    reach: float = 1.0  # the fraction of the modules the first broadcast reaches
    controller_drop: float = 0.0  # a fault: healed at heal_at with the others
    # CHANGE-DIRECTION (``draw_turn``): "left" or "right" ("": none), requested when the
    # robot has come ``turn_at`` units along +x, its route then ``leg2`` units along +y / -y
    turn: str = ""
    turn_at: int = 0
    leg2: int = 0
    name: str = "soak case"

    def __post_init__(self) -> None:
        if list(self.reversals) != sorted(set(self.reversals)) or any(
            not 1 <= r <= self.heal_at for r in self.reversals
        ):
            raise ValueError(
                f"reversals: distinct increasing steps from 1 to heal_at ({self.heal_at}),"
                f" got {self.reversals}"
            )
        if not 0.0 < self.reach <= 1.0:
            raise ValueError(f"reach: must be above 0 and at most 1, got {self.reach}")
        if self.turn:
            if self.turn not in ("left", "right") or self.turn_at < 1 or self.leg2 < 1:
                raise ValueError(
                    f"turn: left or right, after turn_at >= 1 units, then leg2 >= 1 units; got "
                    f"{self.turn!r}, {self.turn_at}, {self.leg2}"
                )
            a, b, c = self.sides
            refused = steering_refusal(b // 2, c // 2, "turn-" + self.turn, 0, 0, a)
            if refused or self.reversals:
                raise ValueError(
                    f"turn: a box that turns, with no reversal, got {self.sides} with "
                    f"reversals {self.reversals}" + (f" ({refused})" if refused else "")
                )

    @property
    def requests(self) -> tuple[int, ...]:
        """The steps of every reversal request of the run: the drawn ones, and after an
        odd number of them one at ``heal_at + 1``, so that the robot ends going +x."""
        if len(self.reversals) % 2:
            return (*self.reversals, self.heal_at + 1)
        return self.reversals

    @property
    def reversed_steps(self) -> int:
        """Steps of the safety phase with the robot asked to go -x (from an odd-numbered
        request to the next, or to the end of the phase)."""
        r = self.requests
        return sum(r[i + 1] - r[i] for i in range(0, len(r) - 1, 2))

    @property
    def drawn_bound(self) -> int:
        """The liveness bound of this case as the soak draws it (``liveness_bound``)."""
        bound = liveness_bound(self.goal, len(self.requests), self.reversed_steps)
        return bound + turn_cost(self.sides) if self.turn else bound

    @property
    def modules(self) -> int:
        a, b, c = self.sides
        return a * b * c

    @property
    def goal(self) -> int:
        """The distance to travel: along +x, or along the route of a turning run."""
        return self.turn_at + self.leg2 if self.turn else self.sides[0] - 1

    @property
    def route(self) -> list[dict[str, Any]]:
        """A turning run's legs (``[[route]]``); empty for the others."""
        if not self.turn:
            return []
        return [
            {"direction": "+x", "length": self.turn_at},
            {"direction": "+y" if self.turn == "left" else "-y", "length": self.leg2},
        ]

    @property
    def max_steps(self) -> int:
        end = self.heal_at + self.bound
        return end if self.stop_at is None else min(end, self.stop_at)

    def faults(self) -> dict[str, Any]:
        return {
            "drop": self.drop,
            "controller_drop": self.controller_drop,
            "duplicate": self.duplicate,
            "delay_max": self.delay_max,
            "mailbox_capacity": self.mailbox_capacity,
            "skip_turn": self.skip_turn,
            "pause": self.pause,
            "pause_max": self.pause_max,
            "move_delay_max": self.move_delay_max,
        }

    def steering(self) -> dict[str, Any]:
        """The controller's columns of the row: ``reach``, and ``requests``, the steps of
        every reversal request (the drawn ones and any added at ``heal_at + 1``)."""
        turn = f"{self.turn} at {self.turn_at}, then {self.leg2}" if self.turn else ""
        return {"reach": self.reach, "requests": " ".join(map(str, self.requests)), "turn": turn}

    def scenario(self) -> Scenario:
        """This case as a scenario (the same run under ``robomotion run``)."""
        a, b, c = self.sides
        world: dict[str, Any] = (
            {"shape": "cube", "size": a} if a == b == c else {"shape": "box", "sides": [a, b, c]}
        )
        steering: dict[str, Any] = {}
        if self.requests:
            steering["controller"] = {"reach": self.reach}
            steering["control"] = [{"request": "reverse", "at": at} for at in self.requests]
        if self.turn:
            steering["controller"] = {"reach": self.reach}
            steering["control"] = [{"request": f"turn-{self.turn}", "at_distance": self.turn_at}]
            steering["route"] = self.route
        runtime: dict[str, Any] = {}
        if self.model == "asynchronous":
            if self.latency is not None:
                runtime["latency"] = list(self.latency)
            if self.period_jitter is not None:
                runtime["period_jitter"] = self.period_jitter
        return Scenario.from_dict(
            {
                "name": self.name,
                "description": f"{self.describe()}: safety to step {self.heal_at}, "
                f"then the goal within {self.bound} steps",
                "world": world,
                "run": {
                    "model": self.model,
                    "seed": self.seed,
                    "max_steps": self.max_steps,
                    "monitor_every": 1,
                    "watchdog": WATCHDOG,
                    "heal_at": self.heal_at,
                },
                "faults": self.faults(),
                "runtime": runtime,
                **steering,
            },
            source=self.name,
        )

    def describe(self) -> str:
        a, b, c = self.sides
        shape = f"cube {a}" if a == b == c else f"box {a}x{b}x{c}"
        on = [
            f"{k} {v}" for k, v in self.faults().items() if v and (k != "move_delay_max" or v > 1)
        ]
        text = f"{shape}, {self.model}, seed {self.seed}; " + (", ".join(on) or "no faults")
        if self.reversals:
            added = f" (and {self.heal_at + 1} added)" if len(self.reversals) % 2 else ""
            reach = f", reach {self.reach}" if self.reach < 1 else ""
            text += f"; reversals at {', '.join(map(str, self.reversals))}{added}{reach}"
        if self.turn:
            reach = f", reach {self.reach}" if self.reach < 1 else ""
            way = "+y" if self.turn == "left" else "-y"
            text += f"; +x {self.turn_at}, turn {self.turn}, {way} {self.leg2}{reach}"
        return text


def _choose(rng: Any, values: Sequence[int], weights: Sequence[int], most: int) -> int:
    allowed = [(v, w) for v, w in zip(values, weights, strict=True) if v <= most]
    return rng.choices([v for v, _ in allowed], [w for _, w in allowed])[0]


def _maybe(rng: Any, p_off: float, draw: Callable[[], float]) -> float:
    """0 with probability ``p_off``, else ``draw()`` rounded to 3 decimals."""
    return 0.0 if rng.random() < p_off else round(draw(), 3)


def draw_case(soak_seed: int, index: int, max_side: int = MAX_SIDE) -> Case:
    """Run ``index`` of the soak of ``soak_seed``: shape, model, faults, phases."""
    rng = stream(soak_seed, f"soak/run/{index}")
    if rng.random() < 0.5:
        side = _choose(rng, SIDES, SIDE_WEIGHTS, max_side)
        sides = (side, side, side)
    else:
        sides = (
            _choose(rng, SIDES, SIDE_WEIGHTS, max_side),
            _choose(rng, WIDTHS, WIDTH_WEIGHTS, max_side),
            _choose(rng, WIDTHS, WIDTH_WEIGHTS, max_side),
        )
    model = SOAK_MODELS[rng.randrange(len(SOAK_MODELS))]
    pause = _maybe(rng, 0.5, lambda: rng.uniform(0.001, 0.05))
    latency = period_jitter = None
    if model == "asynchronous":
        lo = round(rng.uniform(0.0, 0.2), 3)
        latency = (lo, round(lo + rng.uniform(0.05, 0.8), 3))
        period_jitter = round(rng.uniform(0.0, 0.3), 3)
    goal = sides[0] - 1
    case = Case(
        sides=sides,
        model=model,
        seed=rng.randrange(1, 2**31),
        drop=_maybe(rng, 0.15, lambda: rng.uniform(0.0, 0.5)),
        duplicate=_maybe(rng, 0.4, lambda: rng.uniform(0.0, 0.3)),
        delay_max=rng.randint(0, 5),
        mailbox_capacity=0 if rng.random() < 0.5 else rng.randint(1, 8),
        skip_turn=_maybe(rng, 0.4, lambda: rng.uniform(0.0, 0.3)),
        pause=pause,
        pause_max=rng.randint(1, 10) if pause else 0,
        move_delay_max=rng.randint(1, 4),
        latency=latency,
        period_jitter=period_jitter,
        heal_at=rng.randint(1, 30 * goal),
        name=f"soak seed {soak_seed} run {index}",
    )
    steered = draw_controller_requests(stream(soak_seed, f"soak/controller/{index}"), case)
    case = replace(case, **steered)
    turn = draw_turn(stream(soak_seed, f"soak/turn/{index}"), case, max_side)
    if turn:
        case = replace(case, **turn)
    return replace(case, bound=case.drawn_bound)


def turn_cost(sides: Sequence[int]) -> int:
    """Steps the liveness bound allows a turn of a box of ``sides``: ``TURN_COST`` for up to
    two tunnels each way, ``k - 1`` times it for ``k`` tunnels the wider way."""
    return TURN_COST * max(1, max(sides[1], sides[2]) // 2 - 1)


def draw_turn(rng: Any, case: Case, max_side: int = MAX_SIDE) -> dict[str, Any]:
    """A turning run in ``TURN_SHARE`` of the runs, drawn from ``rng``, a stream of its own
    (``{}``: not this one): a cross-section of ``TURN_SECTIONS``, the case's length (at least
    ``TURN_LENGTH`` for four or more tunnels side by side); a left or a right turn requested
    after 1 to ``length / 2`` units along +x, then 2 to ``length`` units along +y or -y; no
    reversal; the controller's reach and loss as for reversals.  With ``max_side``, only the
    cross-sections whose sides (and length) fit it."""
    if rng.random() >= TURN_SHARE:
        return {}
    sections = [
        s
        for s in TURN_SECTIONS
        if max(s) <= max_side and (s[0] // 2 < TURN_LANES_LONG or TURN_LENGTH <= max_side)
    ]
    section = sections[rng.randrange(len(sections))]
    a = case.sides[0]
    if section[0] // 2 >= TURN_LANES_LONG:
        a = max(a, TURN_LENGTH)
    reach = 1.0 if rng.random() < 0.5 else round(rng.uniform(0.05, 1.0), 3)
    return {
        "sides": (a, *section),
        "turn": "left" if rng.random() < 0.5 else "right",
        "turn_at": rng.randint(1, max(1, a // 2)),
        "leg2": rng.randint(2, a),
        "reversals": (),
        "reach": reach,
        "controller_drop": _maybe(rng, 0.25, lambda: rng.uniform(0.0, 0.5)),
    }


def liveness_bound(goal: int, reversals: int = 0, reversed_steps: int = 0) -> int:
    """Steps the liveness phase may take: 40 a unit (a fault-free robot needs 10.6 to
    23.3, serial to synchronous) for the goal and for the distance a reversed robot may have
    lost (at most 1 unit every 8 steps it went -x in the safety phase), 200 for what
    the healed faults leave to settle, and 100 for each reversal to turn it round."""
    lost = math.ceil(reversed_steps / STEPS_PER_UNIT_FASTEST)
    return STEPS_PER_UNIT_LIVENESS * (goal + lost) + SETTLE + REVERSAL_COST * reversals


def draw_controller_requests(rng: Any, case: Case) -> dict[str, Any]:
    """The controller's part of ``case`` (SPEC 6), drawn from ``rng``, a stream of its
    own (so drawing it shifts no other parameter): 0 to 3 REVERSE-DIRECTION requests
    (most runs 0 or 1) at distinct random steps of the safety phase ``1 .. heal_at``;
    for a steered run, the first broadcast's ``reach`` (1 half the time, else 0.05 to
    1) and ``controller_drop`` (0 a quarter of the time, else up to 0.5).  Turns
    (CHANGE-DIRECTION) are drawn apart (``draw_turn``)."""
    count = rng.choices(REVERSAL_COUNTS, REVERSAL_WEIGHTS)[0]
    count = min(count, case.heal_at)
    if not count:
        return {"reversals": (), "reach": 1.0, "controller_drop": 0.0}
    steps = tuple(sorted(rng.sample(range(1, case.heal_at + 1), count)))
    reach = 1.0 if rng.random() < 0.5 else round(rng.uniform(0.05, 1.0), 3)
    return {
        "reversals": steps,
        "reach": reach,
        "controller_drop": _maybe(rng, 0.25, lambda: rng.uniform(0.0, 0.5)),
    }


# -- one run ----------------------------------------------------------------------------------

ROW_COLUMNS = (
    "index",
    "shape",
    "modules",
    "model",
    "seed",
    "drop",
    "duplicate",
    "delay_max",
    "mailbox_capacity",
    "skip_turn",
    "pause",
    "pause_max",
    "move_delay_max",
    "controller_drop",
    "reach",
    "requests",
    "turn",
    "heal_at",
    "bound",
    "steps",
    "reached",
    "reached_in",
    "violations",
    "deadlock",
    "outcome",
    "messages_dropped",
    "moves_granted",
    "wall_seconds",
    "command",
)
DETERMINED = tuple(c for c in ROW_COLUMNS if c != "wall_seconds")
"""The columns that the soak seed alone fixes (the same whatever ``--jobs``)."""

OK, VIOLATION, DEADLOCK, SLOW, ERROR = "ok", "violation", "deadlock", "too slow", "error"


def classify(case: Case, outcome: Outcome) -> str:
    """``ok``, or what went wrong first: a violation, a deadlock, or the goal not
    reached within the liveness bound."""
    m = outcome.metrics
    if m["violations"]:
        return VIOLATION
    if m["deadlock"]:
        return DEADLOCK
    if not m["reached"]:
        return SLOW
    return OK


@dataclass
class CaseResult:
    """A run of a case: its row, and what a report of a failure needs."""

    row: dict[str, Any]
    outcome: str
    first_violation: dict[str, Any] | None = None
    stuck: dict[str, Any] | None = None
    details: dict[str, Any] = field(default_factory=dict)
    interrupted: bool = False  # stopped at a step boundary when asked (``should_stop``)


def run_case(
    case: Case,
    *,
    index: int = -1,
    command: str = "",
    trace_path: str | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> CaseResult:
    """Run ``case`` in this process, both phases; its row and failure report.
    ``should_stop`` is asked at every step boundary: when it says so, the run ends
    there (``CaseResult.interrupted``; its trace is marked incomplete)."""
    sim = case.scenario().to_simulation(trace_path=trace_path)
    outcome = asyncio.run(sim.run(should_stop=should_stop))
    m = outcome.metrics
    kind = classify(case, outcome)
    steps = m["steps"]
    a, b, c = case.sides
    row = {
        "index": index,
        "shape": f"{a}x{b}x{c}",
        "modules": case.modules,
        "model": case.model,
        "seed": case.seed,
        **case.faults(),
        **case.steering(),
        "heal_at": case.heal_at,
        "bound": case.bound,
        "steps": steps,
        "reached": m["reached"],
        "reached_in": ("safety" if steps <= case.heal_at else "liveness") if m["reached"] else "",
        "violations": m["violations"],
        "deadlock": m["deadlock"],
        "outcome": kind,
        "messages_dropped": m["messages_dropped"],
        "moves_granted": m["moves_granted"],
        "wall_seconds": round(m["wall_seconds"], 3),
        "command": command,
    }
    result = CaseResult(row, kind, interrupted=outcome.interrupted)
    if outcome.violations:
        v = outcome.violations[0]
        result.first_violation = {
            "step": v.step,
            "kind": v.kind,
            "modules": list(v.modules[:20]),
            "detail": v.detail,
        }
    if kind in (DEADLOCK, SLOW):
        result.stuck = outcome.deadlock or sim.stuck_report(steps)
        phase = "safety" if result.stuck["step"] <= case.heal_at else "liveness"
        result.stuck = {**result.stuck, "phase": phase}
    return result


def replay_command(soak_seed: int, index: int, max_side: int = MAX_SIDE) -> str:
    """The one command that replays run ``index`` of the soak of ``soak_seed``."""
    extra = f" --max-side {max_side}" if max_side != MAX_SIDE else ""
    return f"robomotion soak --seed {soak_seed} --replay {index}{extra}"


def soak_run(soak_seed: int, index: int, max_side: int = MAX_SIDE) -> CaseResult:
    """Run ``index`` of a soak, as the soak runs it (a crash of the run is its row too)."""
    case = draw_case(soak_seed, index, max_side)
    command = replay_command(soak_seed, index, max_side)
    try:
        return run_case(case, index=index, command=command)
    except Exception as e:  # a bug of the simulator, reported as the run's outcome
        return error_result(case, index, command, f"{type(e).__name__}: {e}")


def error_result(case: Case, index: int, command: str, why: str) -> CaseResult:
    a, b, c = case.sides
    row = {col: "" for col in ROW_COLUMNS}
    row.update(
        index=index,
        shape=f"{a}x{b}x{c}",
        modules=case.modules,
        model=case.model,
        seed=case.seed,
        **case.faults(),
        **case.steering(),
        heal_at=case.heal_at,
        bound=case.bound,
        outcome=ERROR,
        command=command,
    )
    return CaseResult(row, ERROR, details={"error": why})


# -- many runs, in worker processes ------------------------------------------------------------


def _worker(conn: Any) -> None:
    """A worker process: run the soak runs it is sent, one at a time, until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the soak itself handles Ctrl-C
    try:
        while True:
            task = conn.recv()
            if task is None:
                return
            soak_seed, index, max_side = task
            conn.send((index, soak_run(soak_seed, index, max_side)))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        return
    finally:
        conn.close()


class Workers:
    """``jobs`` worker processes, owned here: every one is stopped on every path
    (the end, an error, an interrupt), as a nursery does."""

    def __init__(self, jobs: int, target: Callable[[Any], None] | None = None) -> None:
        self.jobs = jobs
        self._target = target or _worker  # what a worker process runs (tests replace it)
        self._spawn = multiprocessing.get_context("spawn")
        self._procs: dict[Any, Any] = {}  # connection -> process
        self.abort = False  # stop the workers at once on exit, not after their run

    def start_one(self) -> Any:
        parent, child = self._spawn.Pipe(duplex=True)
        proc = self._spawn.Process(target=self._target, args=(child,), daemon=True)
        proc.start()
        child.close()
        self._procs[parent] = proc
        return parent

    def retire(self, conn: Any) -> int | None:
        """Forget a worker that died; its exit code."""
        proc = self._procs.pop(conn)
        conn.close()
        proc.join(5)
        return proc.exitcode

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, *exc: object) -> None:
        for conn, proc in self._procs.items():
            if exc[0] is None and not self.abort:
                try:
                    conn.send(None)
                except OSError:
                    pass
            else:
                proc.terminate()
        for conn, proc in self._procs.items():
            proc.join(5)
            if proc.is_alive():
                proc.kill()
                proc.join()
            conn.close()
        self._procs.clear()


def run_soak(
    soak_seed: int,
    runs: int,
    *,
    jobs: int | None = None,
    max_side: int = MAX_SIDE,
    on_result: Callable[[dict[int, CaseResult]], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    worker: Callable[[Any], None] | None = None,
) -> dict[int, CaseResult]:
    """Runs ``0 .. runs - 1`` of the soak of ``soak_seed`` in ``jobs`` worker
    processes (default: the number of cores); the results by index.

    ``on_result(results so far)`` is called after each run; when ``should_stop()``
    says so, no further run is started and the running ones are stopped.  A worker
    process that dies mid-run makes that run an error row, and a fresh worker
    takes its place (``worker``: what each process runs, ``_worker`` by default)."""
    jobs = max(1, min(jobs or os.cpu_count() or 1, runs)) if runs else 0
    results: dict[int, CaseResult] = {}
    todo = iter(range(runs))
    busy: dict[Any, int] = {}  # worker connection -> the index it runs
    with Workers(jobs, worker) as workers:

        def give(conn: Any) -> bool:
            index = next(todo, None)
            if index is None or (should_stop is not None and should_stop()):
                return False
            conn.send((soak_seed, index, max_side))
            busy[conn] = index
            return True

        for _ in range(jobs):
            conn = workers.start_one()
            if not give(conn):
                break
        while busy:
            for conn in wait(list(busy), timeout=0.5):
                index = busy.pop(conn)
                try:
                    got, result = conn.recv()
                except (EOFError, OSError):
                    code = workers.retire(conn)
                    case = draw_case(soak_seed, index, max_side)
                    why = f"the worker process died (exit code {code})"
                    result = error_result(
                        case, index, replay_command(soak_seed, index, max_side), why
                    )
                    got = index
                    conn = workers.start_one()
                results[got] = result
                if on_result is not None:
                    on_result(results)
                give(conn)
            if should_stop is not None and should_stop():
                workers.abort = True
                break
    return dict(sorted(results.items()))


# -- the table and the summary -----------------------------------------------------------------


def summarise(
    results: Mapping[int, CaseResult], runs: int, elapsed: float | None = None
) -> dict[str, Any]:
    """Counts over the soak: outcomes, by model and by size, and how close the
    liveness phases came to their bound."""
    rows = [r.row for r in results.values()]
    outcomes = {k: 0 for k in (OK, VIOLATION, DEADLOCK, SLOW, ERROR)}
    for r in results.values():
        outcomes[r.outcome] += 1
    by_model: dict[str, dict[str, int]] = {}
    by_size: dict[int, dict[str, int]] = {}
    for row in rows:
        for key, table in ((row["model"], by_model), (max(_sides(row["shape"])), by_size)):
            t = table.setdefault(key, {"runs": 0, "ok": 0})  # type: ignore[arg-type]
            t["runs"] += 1
            t["ok"] += row["outcome"] == OK
    live = [
        (row["steps"] - row["heal_at"]) / row["bound"]
        for row in rows
        if row["reached_in"] == "liveness"
    ]
    return {
        "runs": runs,
        "finished": len(results),
        "complete": len(results) == runs,
        "outcomes": outcomes,
        "violations": sum(row["violations"] or 0 for row in rows),
        "deadlocks": outcomes[DEADLOCK],
        "reached_in_safety": sum(row["reached_in"] == "safety" for row in rows),
        "reached_in_liveness": len(live),
        "liveness_share_of_bound_max": round(max(live), 3) if live else None,
        "modules_max": max((row["modules"] for row in rows), default=0),
        "steps_total": sum(row["steps"] or 0 for row in rows),
        "by_model": dict(sorted(by_model.items())),
        "by_size": dict(sorted(by_size.items())),
        "wall_seconds": round(elapsed, 1) if elapsed is not None else None,
    }


def _sides(shape: str) -> list[int]:
    return [int(v) for v in shape.split("x")]


def failures(results: Mapping[int, CaseResult]) -> list[CaseResult]:
    return [r for r in results.values() if r.outcome != OK]


def markdown(results: Mapping[int, CaseResult], summary: Mapping[str, Any], command: str) -> str:
    """The soak's page: the command that made it, the summary, every failure with
    its report, and every run with the command that replays it."""
    o = summary["outcomes"]
    done = summary["finished"]
    lines = [
        "# Soak",
        "",
        f"Made by `{command}`"
        + ("" if summary["complete"] else f" (interrupted: {done} of {summary['runs']} runs)")
        + ".",
        "",
        "Each run: a safety phase under the drawn faults, every step checked, to step",
        "`heal_at`; then the faults are healed and the goal must be reached within `bound`",
        "more steps (a stall of 200 steps is a deadlock).  A steered run sends",
        "REVERSE-DIRECTION at the steps in `requests`: the drawn ones, and after an odd",
        "number of them one more at `heal_at + 1`, so that it ends going +x; its bound",
        "counts the distance it may have lost going -x and 100 steps a request.",
        "",
        "| runs | ok | violations | deadlocks | too slow | errors | reached in safety"
        " | reached in liveness | liveness steps / bound, max | largest robot | wall time |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        f"| {done} | {o[OK]} | {summary['violations']} | {o[DEADLOCK]} | {o[SLOW]} | {o[ERROR]}"
        f" | {summary['reached_in_safety']} | {summary['reached_in_liveness']}"
        f" | {summary['liveness_share_of_bound_max']} | {summary['modules_max']} modules"
        f" | {summary['wall_seconds']} s |",
        "",
        "| by model | runs | ok |",
        "|---|---|---|",
        *(f"| {k} | {v['runs']} | {v['ok']} |" for k, v in summary["by_model"].items()),
        "",
        "| by largest side | runs | ok |",
        "|---|---|---|",
        *(f"| {k} | {v['runs']} | {v['ok']} |" for k, v in summary["by_size"].items()),
        "",
        "## Failures",
        "",
    ]
    bad = failures(results)
    if not bad:
        lines.append("None.")
    for r in bad:
        lines.append(f"- run {r.row['index']}: {r.outcome}; replay: `{r.row['command']}`")
        if r.first_violation:
            lines.append(f"  - first violation: `{r.first_violation}`")
        if r.stuck:
            groups = r.stuck["lgroups"]
            lines.append(
                f"  - stuck at step {r.stuck['step']} ({r.stuck['phase']} phase),"
                f" {len(groups)} L-groups: `{groups[:6]}`"
            )
        if r.details:
            lines.append(f"  - {r.details}")
    lines += ["", "## Every run", ""]
    cols = [c for c in ROW_COLUMNS]
    lines.append("| " + " | ".join(cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for r in results.values():
        cells = [f"`{r.row[c]}`" if c == "command" else str(r.row[c]) for c in cols]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


__all__ = [
    "DETERMINED",
    "ROW_COLUMNS",
    "Case",
    "CaseResult",
    "classify",
    "draw_case",
    "draw_controller_requests",
    "liveness_bound",
    "markdown",
    "replay_command",
    "run_case",
    "run_soak",
    "soak_run",
    "summarise",
]
