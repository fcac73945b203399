"""Scenario files: one run described in TOML, validated at the edge.

    name = "faults"
    description = "A cube of side 6 under message loss"
    algorithm = "robomotion"  # or "waterflow", the baseline (convex_transitions on)

    [world]
    shape = "cube"            # or "box" with sides = [a, b, c]
    size = 6

    [run]
    model = "serial"          # serial | synchronous | asynchronous | wallclock
    seed = 1
    max_steps = 100000
    # goal = 5                # default: the length along x minus 1
    monitor_every = 1         # 0: monitors off
    watchdog = 200            # steps without a move before a deadlock is declared
    heal_at = 0               # the faults stop at the end of this step; 0: never

    [faults]                  # every field of transport.Faults
    drop = 0.3

    [runtime]                 # asynchronous and wallclock models only
    latency = [0.05, 0.5]

    [output]
    trace = "runs/faults.jsonl"
    json = "runs/faults.json"

    [controller]              # the external controller (SPEC 6)
    reach = 1.0               # fraction of the modules its first broadcast reaches
    repeat_every = 1          # steps between repeats, until every tunnel acknowledged

    [[control]]               # requests, sent in order, one at a time
    request = "reverse"       # reverse | turn-left | turn-right (turns: [a, 2, 2], [a, 2, 4])
    at = 40                   # at this step, or: at_distance = 2.5 (units travelled)

    [[route]]                 # instead of run.goal: legs travelled in order (runs/route.py)
    direction = "+x"          # +x | -x | +y | -y (y legs after a turn)
    length = 3                # units; the goal is the sum of the legs' lengths

Every table forbids unknown keys. ``load_scenario`` turns every problem (a
missing file, bad TOML, a bad key or value) into a ``ScenarioError`` whose
message names the key, such as ``faults.drop: must be between 0 and 1, got 1.5``.

Every value is bounded: numbers meant to be finite refuse NaN and infinities; a
robot whose estimated memory (``estimated_bytes``) exceeds this machine's is
refused up front with the estimate; and a scenario that can never progress (every
message lost, every turn skipped, every turn paused) is refused rather than run.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
    field_validator,
    model_validator,
)

from ..transport import Faults
from .builders import LAYOUTS, Layout
from .controller import steering_refusal

MODELS = ("serial", "synchronous", "asynchronous", "wallclock")
ALGORITHMS = ("robomotion", "waterflow")  # Waterflow: the surface-flow baseline
TIMED_MODELS = ("asynchronous", "wallclock")  # the models that read [runtime]
DEFAULT_SIZE = 6


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the source and the key(s)."""

    def __init__(self, source: str, problems: list[tuple[str, str]]) -> None:
        self.source = source
        self.problems = problems
        text = "; ".join(f"{key}: {why}" if key else why for key, why in problems)
        super().__init__(f"{source}: {text}")


# -- value types with messages that say what is allowed ------------------------------------------


def _probability(v: float) -> float:
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"must be between 0 and 1, got {v}")
    return v


def _at_least(lo: int) -> Callable[[int], int]:
    def check(v: int) -> int:
        if v < lo:
            raise ValueError(f"must be an integer >= {lo}, got {v}")
        return v

    return check


def _even_at_least(lo: int) -> Callable[[int], int]:
    def check(v: int) -> int:
        if v < lo or v % 2:
            raise ValueError(f"must be an even number >= {lo}, got {v}")
        return v

    return check


def _positive(v: float) -> float:
    if not 0 < v <= MAX_SECONDS_PER_STEP:
        raise ValueError(f"must be a number of seconds in (0, {MAX_SECONDS_PER_STEP}], got {v}")
    return v


def _jitter(v: float) -> float:
    if not 0.0 <= v < 1.0:
        raise ValueError(f"must be at least 0 and below 1, got {v}")
    return v


def _latency(v: list[float]) -> list[float]:
    if len(v) != 2:
        raise ValueError(f"must be [low, high], two numbers of steps, got {v}")
    lo, hi = v
    if not all(math.isfinite(x) for x in v):
        raise ValueError(f"must be two finite numbers of steps, got {v}")
    if not 0.0 <= lo <= hi <= MAX_LATENCY:
        raise ValueError(f"must be [low, high] with 0 <= low <= high <= {MAX_LATENCY}, got {v}")
    return v


def _at_most(hi: int) -> Callable[[int], int]:
    def check(v: int) -> int:
        if v > hi:
            raise ValueError(f"must be at most {hi:,}, got {v:,}")
        return v

    return check


def _text(limit: int) -> Callable[[str], str]:
    def check(v: str) -> str:
        if len(v) > limit:
            raise ValueError(f"must be at most {limit} characters, got {len(v)}")
        return v

    return check


def _path(v: str) -> str:
    if not v:
        raise ValueError("must be a path, got an empty string")
    if "\0" in v:
        raise ValueError("must be a path, got a string with a NUL character")
    if len(v) > MAX_PATH:
        raise ValueError(f"must be a path of at most {MAX_PATH} characters, got {len(v)}")
    return v


MAX_SIDE = 1 << 16
"""The longest side of a world: far inside the lattice's packed coordinates (2^19)."""
MAX_STEPS = 10**9
MAX_DELAY = 10**6  # steps of any fault delay or pause
MAX_LATENCY = 1e6  # steps
MAX_SECONDS_PER_STEP = 3600.0
MAX_SEED = 2**63 - 1
MAX_PATH = 4096
BYTES_PER_MODULE = 2_100
"""Peak memory of a run per module (measured: 169 MB at 40^3, 1.04 GB at 80^3)."""
BASE_BYTES = 60 * 2**20
"""Peak memory of a run with no module: the interpreter and the libraries."""

Probability = Annotated[StrictFloat, AfterValidator(_probability)]
Count = Annotated[StrictInt, AfterValidator(_at_least(0))]
Positive = Annotated[StrictInt, AfterValidator(_at_least(1))]
Steps = Annotated[StrictInt, AfterValidator(_at_least(0)), AfterValidator(_at_most(MAX_STEPS))]
Delay = Annotated[StrictInt, AfterValidator(_at_least(0)), AfterValidator(_at_most(MAX_DELAY))]
Side = Annotated[StrictInt, AfterValidator(_even_at_least(4))]
Width = Annotated[StrictInt, AfterValidator(_even_at_least(2))]
Name = Annotated[StrictStr, AfterValidator(_text(200))]
Description = Annotated[StrictStr, AfterValidator(_text(10_000))]
OutputPath = Annotated[StrictStr, AfterValidator(_path)]


def estimated_bytes(modules: int) -> int:
    """The peak memory a run of ``modules`` modules is expected to take."""
    return BASE_BYTES + BYTES_PER_MODULE * modules


def machine_bytes() -> int:
    """The memory this process may use: the machine's, or its control group's limit."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            limit = f.read().strip()
        if limit.isdigit():
            total = min(total, int(limit))
    except OSError:
        pass
    return total


def _bytes(v: float) -> str:
    return f"{v / 2**30:,.1f} GiB" if v < 2**70 else f"{v:.2e} bytes"


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True, frozen=True)


# -- the tables -----------------------------------------------------------------------------------


class WorldConfig(_Table):
    """The start configuration (SPEC 7): a Robomotion cube or box on the ground."""

    shape: Literal["cube", "box"] = "cube"
    size: Side | None = None  # cube only; 6 when neither size nor sides is given
    sides: list[StrictInt] | None = None  # box only: [length along x, width, height]

    @model_validator(mode="before")
    @classmethod
    def _default_size(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("shape", "cube") == "cube":
            if "size" not in data and "sides" not in data:
                return {**data, "size": DEFAULT_SIZE}
        return data

    @field_validator("sides")
    @classmethod
    def _box_sides(cls, v: list[int] | None) -> list[int] | None:
        if v is None:
            return v
        if len(v) != 3:
            raise ValueError(f"must be [length, width, height], got {v}")
        checks = (_even_at_least(4), _even_at_least(2), _even_at_least(2))
        for name, check, side in zip(("length", "width", "height"), checks, v, strict=True):
            try:
                _at_most(MAX_SIDE)(check(side))
            except ValueError as e:
                raise ValueError(f"the box {name} {e}") from None
        return v

    @model_validator(mode="after")
    def _shape_fits(self) -> WorldConfig:
        if self.shape == "cube" and self.sides is not None:
            raise ValueError('"sides" is for shape = "box"; a cube takes "size"')
        if self.shape == "box":
            if self.size is not None:
                raise ValueError('"size" is for shape = "cube"; a box takes "sides = [a, b, c]"')
            if self.sides is None:
                raise ValueError('shape = "box" needs "sides = [length, width, height]"')
        n, need, have = self.modules, estimated_bytes(self.modules), machine_bytes()
        if need > have:
            raise ValueError(
                f"{self.describe()} is {n:,} modules: a run needs about {_bytes(need)} "
                f"of memory ({BYTES_PER_MODULE:,} bytes a module), more than the "
                f"{_bytes(have)} of this machine"
            )
        if self.shape == "cube" and self.size > MAX_SIDE:  # type: ignore[operator]
            raise ValueError(f"size must be at most {MAX_SIDE:,}, got {self.size:,}")
        return self

    @property
    def modules(self) -> int:
        """How many modules the world holds."""
        if self.shape == "cube":
            return self.size**3  # type: ignore[operator]
        a, b, c = self.sides  # type: ignore[misc]
        return a * b * c

    @property
    def length(self) -> int:
        """Extent along ``x``, the direction of travel."""
        return self.size if self.shape == "cube" else self.sides[0]  # type: ignore[index,return-value]

    def layout(self, algorithm: str = "robomotion") -> Layout:
        cube, box = LAYOUTS[algorithm]
        if self.shape == "cube":
            return cube(self.size)  # type: ignore[arg-type]
        return box(*self.sides)  # type: ignore[misc]

    def describe(self) -> str:
        if self.shape == "cube":
            return f"cube of side {self.size}"
        a, b, c = self.sides  # type: ignore[misc]
        return f"box {a} x {b} x {c}"


class RunConfig(_Table):
    """How the run goes: execution model, seed, limits, monitors."""

    model: Literal["serial", "synchronous", "asynchronous", "wallclock"] = "serial"
    seed: Annotated[Count, AfterValidator(_at_most(MAX_SEED))] = 1
    max_steps: Annotated[Positive, AfterValidator(_at_most(MAX_STEPS))] = 100_000
    # units of distance along +x; default: length - 1
    goal: Annotated[Positive, AfterValidator(_at_most(MAX_STEPS))] | None = None
    monitor_every: Steps = 1  # 0: monitors off; k: check every k steps
    watchdog: Steps = 200  # steps without a move before a deadlock; 0: off
    heal_at: Steps = 0  # the faults stop at the end of this step (a soak's safety phase); 0: never


class FaultsConfig(_Table):
    """SPEC 5 faults; the fields and meanings of ``transport.Faults``."""

    drop: Probability = 0.0
    controller_drop: Probability = 0.0
    duplicate: Probability = 0.0
    delay_max: Delay = 0
    mailbox_capacity: Annotated[Count, AfterValidator(_at_most(MAX_STEPS))] = 0
    skip_turn: Probability = 0.0
    pause: Probability = 0.0
    pause_max: Delay = 0
    move_delay_max: Annotated[Positive, AfterValidator(_at_most(MAX_DELAY))] = 1

    @model_validator(mode="after")
    def _can_progress(self) -> FaultsConfig:
        # drop = 1 is refused by the scenario unless run.heal_at ends it (a blackout)
        if self.skip_turn == 1.0:
            raise ValueError("skip_turn = 1 skips every turn: the robot can never move")
        if self.pause == 1.0 and self.pause_max > 0:
            raise ValueError("pause = 1 pauses every turn: the robot can never move")
        return self

    def to_faults(self) -> Faults:
        return Faults(**self.model_dump())


class RuntimeConfig(_Table):
    """Options of the asynchronous and wall-clock models (left out: the runtime's defaults)."""

    latency: Annotated[list[StrictFloat], AfterValidator(_latency)] | None = None
    period_jitter: Annotated[StrictFloat, AfterValidator(_jitter)] | None = None
    seconds_per_step: Annotated[StrictFloat, AfterValidator(_positive)] | None = None  # finite

    def options(self, model: str) -> dict[str, Any]:
        """The keyword arguments for the runtime of ``model`` (none for the stepped models)."""
        if model not in TIMED_MODELS:
            return {}
        opts: dict[str, Any] = {}
        if self.latency is not None:
            opts["latency"] = tuple(self.latency)
        if self.period_jitter is not None:
            opts["period_jitter"] = self.period_jitter
        if model == "wallclock" and self.seconds_per_step is not None:
            opts["seconds_per_step"] = self.seconds_per_step
        return opts


class ControllerConfig(_Table):
    """The external controller (SPEC 6): how far its broadcasts reach, how often it repeats."""

    reach: Annotated[StrictFloat, AfterValidator(_probability)] = 1.0
    repeat_every: Positive = 1

    @field_validator("reach")
    @classmethod
    def _reaches_someone(cls, v: float) -> float:
        if v <= 0.0:
            raise ValueError(f"must be above 0 (a broadcast that reaches nobody), got {v}")
        return v


class ControlEntry(_Table):
    """One scheduled request: at a step, or once the robot has travelled a distance (as for
    the goal: the mean ``x`` of the modules minus its value at step 0, or with a route the
    distance travelled along it)."""

    request: Literal["reverse", "turn-left", "turn-right"]
    at: Positive | None = None
    at_distance: StrictFloat | StrictInt | None = None

    @model_validator(mode="after")
    def _one_time(self) -> ControlEntry:
        if (self.at is None) == (self.at_distance is None):
            raise ValueError('give exactly one of "at" (a step) and "at_distance" (units)')
        return self

    def entry(self) -> tuple[str, int | None, float | None]:
        d = None if self.at_distance is None else float(self.at_distance)
        return (self.request, self.at, d)


MAX_LEGS = 64

# Where each request heads a robot heading h (a turn is a quarter turn seen from above).
_HEADING = {
    "reverse": {"+x": "-x", "-x": "+x", "+y": "-y", "-y": "+y"},
    "turn-left": {"+x": "+y", "+y": "-x", "-x": "-y", "-y": "+x"},
    "turn-right": {"+x": "-y", "-y": "-x", "-x": "+y", "+y": "+x"},
}


def headed(heading: str, request: str) -> str:
    """The heading (``+x``, ``-x``, ``+y``, ``-y``) of a robot heading ``heading`` once
    ``request`` (``reverse``, ``turn-left``, ``turn-right``) has taken effect."""
    return _HEADING[request][heading]


class Leg(_Table):
    """One leg of a route (``runs/route.py``): ``length`` units towards ``direction``, as
    the centre of mass goes from where the leg before ended."""

    direction: Literal["+x", "-x", "+y", "-y"]
    length: Annotated[Positive, AfterValidator(_at_most(MAX_STEPS))]


class OutputConfig(_Table):
    """Where results go; relative paths are taken from the current directory."""

    trace: OutputPath | None = None  # the trace (SPEC 8): JSON Lines, or binary if *.rmt
    # the metrics as one JSON object (``json`` in the file; the attribute name
    # ``json`` is taken by pydantic's BaseModel)
    json_path: OutputPath | None = Field(default=None, alias="json")


def _endpoints(v: list[str] | None) -> list[str] | None:
    for e in v or ():
        proto, sep, rest = e.partition("/")
        if not sep or not proto or not rest:
            raise ValueError(f"an endpoint is PROTOCOL/ADDRESS (tcp/127.0.0.1:7447), got {e!r}")
    return v


Endpoints = Annotated[list[StrictStr], AfterValidator(_endpoints)]


class ZenohConfig(_Table):
    """A multi-host run over Eclipse Zenoh (``--transport zenoh``); loopback by default.
    Left out of the trace header: where the processes run does not shape the run."""

    run_id: StrictStr | None = None  # key expressions sit under it; default: random per run
    mode: Literal["peer", "client"] = "peer"  # of the authority and the hosts
    listen: Endpoints | None = None  # the authority's; default tcp/127.0.0.1:<free port>
    connect: Endpoints | None = None  # what every process connects to (a router, say)
    config: StrictStr | None = None  # a Zenoh JSON5 file for anything else (TLS, ...)
    key_file: StrictStr | None = None  # the run's secret key; default: a fresh random one
    join_timeout: Annotated[StrictFloat, AfterValidator(_positive)] = 10.0  # late joiners


class Scenario(_Table):
    """One run, as a scenario file describes it."""

    name: Name = "default"
    description: Description = ""
    # robomotion | waterflow (the surface-flow baseline of the paper's figure 6)
    algorithm: Literal["robomotion", "waterflow"] = "robomotion"
    convex_transitions: StrictBool = False  # baselines only (SPEC 2); Robomotion never
    world: WorldConfig = Field(default_factory=WorldConfig)
    run: RunConfig = Field(default_factory=RunConfig)
    faults: FaultsConfig = Field(default_factory=FaultsConfig)
    runtime: RuntimeConfig = Field(default_factory=RuntimeConfig)
    output: OutputConfig = Field(default_factory=OutputConfig)
    zenoh: ZenohConfig = Field(default_factory=ZenohConfig)
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    control: list[ControlEntry] = Field(default_factory=list)
    # the legs of a route, instead of run.goal (runs/route.py); none: run.goal along +x
    route: list[Leg] = Field(default_factory=list, max_length=MAX_LEGS)

    @model_validator(mode="before")
    @classmethod
    def _waterflow_turns_corners(cls, data: Any) -> Any:
        # Waterflow climbs over the top and turns down the front with convex moves:
        # on by default for it (an explicit false is refused below).
        if isinstance(data, dict) and data.get("algorithm") == "waterflow":
            if "convex_transitions" not in data:
                return {**data, "convex_transitions": True}
        return data

    @model_validator(mode="after")
    def _messages_get_through(self) -> Scenario:
        if self.faults.drop == 1.0 and not self.run.heal_at:
            raise ValueError(
                "faults: drop = 1 loses every message and run.heal_at = 0 never ends it: "
                "the robot can never move"
            )
        return self

    @model_validator(mode="after")
    def _one_goal(self) -> Scenario:
        if self.route and self.run.goal is not None:
            raise ValueError("give run.goal or [[route]], not both (a route's goal is its length)")
        if sum(leg.length for leg in self.route) > MAX_STEPS:
            raise ValueError(f"route: the legs' lengths add up to more than {MAX_STEPS:,}")
        return self

    @model_validator(mode="after")
    def _steering_is_built(self) -> Scenario:
        turns = sum(c.request != "reverse" for c in self.control)
        if not turns:
            return self
        if self.world.shape == "box":
            length = self.world.sides[0]
            lanes, levels = self.world.sides[1] // 2, self.world.sides[2] // 2
        else:
            length = self.world.size
            lanes = levels = self.world.size // 2
        order = self._control_in_order()
        done = {"reverse": 0, "turn": 0}
        for c in order:
            why = steering_refusal(lanes, levels, c.request, done["turn"], done["reverse"], length)
            if why is not None:
                raise ValueError(f"control: {why} (this robot: {lanes} x {levels} tunnels)")
            done["reverse" if c.request == "reverse" else "turn"] += 1
        return self

    @model_validator(mode="after")
    def _waterflow_needs_convex(self) -> Scenario:
        if self.algorithm == "waterflow" and not self.convex_transitions:
            raise ValueError(
                'algorithm = "waterflow" needs convex_transitions = true (it moves over '
                "the top edge and down the front with convex transitions)"
            )
        return self

    def _control_in_order(self) -> list[ControlEntry]:
        """The ``[[control]]`` requests in the order the simulation makes them: by step, then
        by distance."""
        return sorted(self.control, key=lambda c: (c.at is None, c.at or 0, c.at_distance or 0))

    def unsteered_leg(self) -> str | None:
        """Why a leg of the route could never be done (``None``: every leg could be).

        A robot only ever goes the way it heads: +x at the start, turned round by a reversal
        and a quarter turn by a turn (left: counter-clockwise seen from above), its
        ``[[control]]`` requests in the order the simulation makes them.  A leg that no request
        heads it along, after the legs before it, would leave the run going to ``max_steps``.
        Asked by ``robomotion run`` once its options are applied: a wall-clock run may be
        steered live (``robomotion control``), so its route is not judged in advance."""
        if not self.route or self.run.model == "wallclock":
            return None
        order = self._control_in_order()
        heads = ["+x"]
        for c in order:
            heads.append(headed(heads[-1], c.request))
        at = 0
        for k, leg in enumerate(self.route):
            while heads[at] != leg.direction and at + 1 < len(heads):
                at += 1
            if heads[at] != leg.direction:
                after = f"after leg {k}" if k else "from the start"
                return (
                    f"route[{k}]: leg {k + 1} goes {leg.direction}, but {after} the "
                    f"[[control]] requests never head the robot that way (it heads "
                    f"{', then '.join(heads)}): add the request that turns it there"
                )
        return None

    @classmethod
    def default(cls) -> Scenario:
        """A Robomotion cube of side 6, serial model, seed 1, monitors every step."""
        return cls(
            name="default",
            description="A Robomotion cube of side 6 travels 5 units (serial model, seed 1)",
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "scenario") -> Scenario:
        """Validate a parsed scenario; ``ScenarioError`` names every bad key."""
        try:
            return cls.model_validate(data)
        except ValidationError as e:
            raise ScenarioError(source, _problems(e)) from None

    @property
    def goal(self) -> int:
        """The distance to travel: along the route if there is one (the sum of its legs),
        else ``run.goal``, else the length along ``x`` minus 1."""
        if self.route:
            return sum(leg.length for leg in self.route)
        return self.run.goal if self.run.goal is not None else self.world.length - 1

    @property
    def legs(self) -> list[tuple[str, int]]:
        """The route's legs as ``(direction, length)`` (empty: no route)."""
        return [(leg.direction, leg.length) for leg in self.route]

    def override(
        self, changes: Mapping[str, Any], source: str = "command-line options"
    ) -> Scenario:
        """A copy with dotted keys replaced (``{"run.seed": 3, "faults.drop": 0.1}``),
        validated again.  Setting ``world.size`` makes the world a cube of that side
        whose goal is its own default."""
        data = self.model_dump(by_alias=True)
        for key, value in changes.items():
            if key == "algorithm" and "convex_transitions" not in changes:
                # each algorithm's own default for convex moves (see the validators)
                data["convex_transitions"] = value == "waterflow"
            if key == "world.size":
                data["world"] = {"shape": "cube", "size": value}
                data["run"]["goal"] = None
                continue
            table, _, field = key.rpartition(".")
            target = data[table] if table else data
            if field not in target:
                raise ScenarioError(source, [(key, "unknown key")])
            target[field] = value
        return Scenario.from_dict(data, source)

    def header(self) -> dict[str, Any]:
        """The scenario as the trace header records it: everything that shapes the run
        (the goal resolved), nothing about where the results go."""
        data = self.model_dump(mode="json", exclude={"output", "zenoh"})
        data["run"]["goal"] = self.goal
        if not data["route"]:
            del data["route"]  # (a run without a route keeps the header it always had)
        return data

    def to_simulation(
        self,
        overrides: Mapping[str, Any] | None = None,
        *,
        trace_path: str | os.PathLike[str] | None = None,
        progress: Callable[[int, float], None] | None = None,
        restore: Mapping[str, Any] | None = None,
    ):
        """The ``Simulation`` of this scenario (with ``overrides`` applied first).

        ``trace_path`` replaces ``output.trace`` for this simulation only; ``restore``
        (a checkpoint's state) continues a run instead of building its world."""
        from .sim import Simulation  # the simulation pulls in the whole runtime

        s = self.override(overrides) if overrides else self
        path = trace_path if trace_path is not None else s.output.trace
        return Simulation(
            s.world.layout(s.algorithm) if restore is None else None,
            algorithm=s.algorithm,
            model=s.run.model,
            seed=s.run.seed,
            goal=s.goal,
            max_steps=s.run.max_steps,
            faults=s.faults.to_faults(),
            monitor_every=s.run.monitor_every,
            watchdog=s.run.watchdog,
            heal_at=s.run.heal_at,
            trace_path=os.fspath(path) if path is not None else None,
            scenario=s.header(),
            convex_transitions=s.convex_transitions,
            runtime_options=s.runtime.options(s.run.model),
            progress=progress,
            control=[c.entry() for c in s.control],
            controller_options=s.controller.model_dump(),
            route=s.legs,
            restore=dict(restore) if restore is not None else None,
        )


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate a scenario file; ``ScenarioError`` on any problem.

    A file without ``name`` is named after itself (``configs/cube4.toml``: ``cube4``)."""
    p = Path(path)
    source = os.fspath(path)
    try:
        with p.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(source, [("", "no such scenario file")]) from None
    except IsADirectoryError:
        raise ScenarioError(source, [("", "is a directory, not a scenario file")]) from None
    except OSError as e:
        raise ScenarioError(source, [("", f"cannot read: {e.strerror or e}")]) from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(source, [("", f"not valid TOML: {e}")]) from None
    except UnicodeDecodeError as e:
        raise ScenarioError(source, [("", f"not UTF-8 text: {e}")]) from None
    data.setdefault("name", p.stem)
    return Scenario.from_dict(data, source)


# -- pydantic errors as one line per key ----------------------------------------------------------

_TYPE_WORDS = {
    "int_type": "an integer",
    "float_type": "a number",
    "bool_type": "true or false",
    "string_type": "a string",
    "list_type": "an array",
    "model_type": "a table",
    "dataclass_type": "a table",
}


def _problems(error: ValidationError) -> list[tuple[str, str]]:
    return [(_key(e["loc"]), _message(e)) for e in error.errors()]


def _key(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            if not (part and all(c.isalnum() or c in "_-" for c in part) and part.isascii()):
                part = json.dumps(part)  # a key the file quoted: quoted here, on one line
            out += f".{part}" if out else part
    return out


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _message(e: Any) -> str:
    kind = e["type"]
    ctx = e.get("ctx") or {}
    got = e.get("input")
    if kind == "extra_forbidden":
        allowed = _allowed_keys(e["loc"][:-1])
        return "unknown key" + (f" (allowed: {', '.join(allowed)})" if allowed else "")
    if kind == "missing":
        return "required key is missing"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}, got {_show(got)}"
    if kind in _TYPE_WORDS:
        return f"must be {_TYPE_WORDS[kind]}, got {_show(got)}"
    if kind == "value_error":
        err = ctx.get("error")
        return str(err) if err is not None else e["msg"]
    if kind == "too_long" or kind == "too_short":
        return f"has the wrong length, got {_show(got)}"
    return f"{e['msg'][:1].lower()}{e['msg'][1:]}, got {_show(got)}"


def _allowed_keys(loc: tuple[int | str, ...]) -> list[str]:
    """The keys allowed in the table at ``loc`` (empty if it is not a table)."""
    model: Any = Scenario
    for part in loc:
        fields = getattr(model, "model_fields", None)
        if not fields or part not in fields:
            return []
        model = _table_of(fields[part].annotation)
    fields = getattr(model, "model_fields", None)
    return sorted(f.alias or name for name, f in fields.items()) if fields else []


def _table_of(annotation: Any) -> Any:
    is_table = isinstance(annotation, type) and issubclass(annotation, BaseModel)
    return annotation if is_table else None


__all__ = [
    "ALGORITHMS",
    "MODELS",
    "ControlEntry",
    "ControllerConfig",
    "FaultsConfig",
    "Leg",
    "OutputConfig",
    "RunConfig",
    "RuntimeConfig",
    "Scenario",
    "ScenarioError",
    "WorldConfig",
    "ZenohConfig",
    "load_scenario",
]
