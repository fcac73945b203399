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

    [faults]                  # every field of transport.Faults
    drop = 0.3

    [runtime]                 # asynchronous and wallclock models only
    latency = [0.05, 0.5]

    [output]
    trace = "runs/faults.jsonl"
    json = "runs/faults.json"

Every table forbids unknown keys. ``load_scenario`` turns every problem (a
missing file, bad TOML, a bad key or value) into a ``ScenarioError`` whose
message names the key, such as ``faults.drop: must be between 0 and 1, got 1.5``.
"""

from __future__ import annotations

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
    if not v > 0:
        raise ValueError(f"must be greater than 0, got {v}")
    return v


def _jitter(v: float) -> float:
    if not 0.0 <= v < 1.0:
        raise ValueError(f"must be at least 0 and below 1, got {v}")
    return v


def _latency(v: list[float]) -> list[float]:
    if len(v) != 2:
        raise ValueError(f"must be [low, high], two numbers of steps, got {v}")
    lo, hi = v
    if not 0.0 <= lo <= hi:
        raise ValueError(f"must be [low, high] with 0 <= low <= high, got {v}")
    return v


Probability = Annotated[StrictFloat, AfterValidator(_probability)]
Count = Annotated[StrictInt, AfterValidator(_at_least(0))]
Positive = Annotated[StrictInt, AfterValidator(_at_least(1))]
Side = Annotated[StrictInt, AfterValidator(_even_at_least(4))]
Width = Annotated[StrictInt, AfterValidator(_even_at_least(2))]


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
                check(side)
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
        return self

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
    seed: Count = 1
    max_steps: Positive = 100_000
    goal: Positive | None = None  # units of distance along +x; default: length - 1
    monitor_every: Count = 1  # 0: monitors off; k: check every k steps
    watchdog: Count = 200  # steps without a move before a deadlock; 0: off


class FaultsConfig(_Table):
    """SPEC 5 faults; the fields and meanings of ``transport.Faults``."""

    drop: Probability = 0.0
    controller_drop: Probability = 0.0
    duplicate: Probability = 0.0
    delay_max: Count = 0
    mailbox_capacity: Count = 0
    skip_turn: Probability = 0.0
    pause: Probability = 0.0
    pause_max: Count = 0
    move_delay_max: Positive = 1

    def to_faults(self) -> Faults:
        return Faults(**self.model_dump())


class RuntimeConfig(_Table):
    """Options of the asynchronous and wall-clock models (left out: the runtime's defaults)."""

    latency: Annotated[list[StrictFloat], AfterValidator(_latency)] | None = None
    period_jitter: Annotated[StrictFloat, AfterValidator(_jitter)] | None = None
    seconds_per_step: Annotated[StrictFloat, AfterValidator(_positive)] | None = None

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


class OutputConfig(_Table):
    """Where results go; relative paths are taken from the current directory."""

    trace: StrictStr | None = None  # JSON Lines trace (SPEC 8)
    # the metrics as one JSON object (``json`` in the file; the attribute name
    # ``json`` is taken by pydantic's BaseModel)
    json_path: StrictStr | None = Field(default=None, alias="json")


class Scenario(_Table):
    """One run, as a scenario file describes it."""

    name: StrictStr = "default"
    description: StrictStr = ""
    # robomotion | waterflow (the surface-flow baseline of the paper's figure 6)
    algorithm: Literal["robomotion", "waterflow"] = "robomotion"
    convex_transitions: StrictBool = False  # baselines only (SPEC 2); Robomotion never
    world: WorldConfig = Field(default_factory=WorldConfig)
    run: RunConfig = Field(default_factory=RunConfig)
    faults: FaultsConfig = Field(default_factory=FaultsConfig)
    runtime: RuntimeConfig = Field(default_factory=RuntimeConfig)
    output: OutputConfig = Field(default_factory=OutputConfig)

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
    def _waterflow_needs_convex(self) -> Scenario:
        if self.algorithm == "waterflow" and not self.convex_transitions:
            raise ValueError(
                'algorithm = "waterflow" needs convex_transitions = true (it moves over '
                "the top edge and down the front with convex transitions)"
            )
        return self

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
        """The distance to travel: ``run.goal``, else the length along ``x`` minus 1."""
        return self.run.goal if self.run.goal is not None else self.world.length - 1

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
        data = self.model_dump(mode="json", exclude={"output"})
        data["run"]["goal"] = self.goal
        return data

    def to_simulation(
        self,
        overrides: Mapping[str, Any] | None = None,
        *,
        trace_path: str | os.PathLike[str] | None = None,
        progress: Callable[[int, float], None] | None = None,
    ):
        """The ``Simulation`` of this scenario (with ``overrides`` applied first).

        ``trace_path`` replaces ``output.trace`` for this simulation only."""
        from .sim import Simulation  # the simulation pulls in the whole runtime

        s = self.override(overrides) if overrides else self
        path = trace_path if trace_path is not None else s.output.trace
        return Simulation(
            s.world.layout(s.algorithm),
            algorithm=s.algorithm,
            model=s.run.model,
            seed=s.run.seed,
            goal=s.goal,
            max_steps=s.run.max_steps,
            faults=s.faults.to_faults(),
            monitor_every=s.run.monitor_every,
            watchdog=s.run.watchdog,
            trace_path=os.fspath(path) if path is not None else None,
            scenario=s.header(),
            convex_transitions=s.convex_transitions,
            runtime_options=s.runtime.options(s.run.model),
            progress=progress,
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
    "FaultsConfig",
    "OutputConfig",
    "RunConfig",
    "RuntimeConfig",
    "Scenario",
    "ScenarioError",
    "WorldConfig",
    "load_scenario",
]
