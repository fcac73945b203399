"""Sweeps of the cube test (SPEC 7) as experiments: a grid of sizes x algorithms x
models x any scenario parameters x seeds.

    plan = Plan.build(sizes=[4, 6], seeds=[1, 2], models=["serial"],
                      algorithms=["robomotion", "waterflow"],
                      params=[parse_param("faults.drop=0,0.1")])
    rows = run_sweep(plan, jobs=2)      # one row per run, in plan order, whatever ``jobs``
    summary = summarise(plan, rows)     # mean, min and max over the seeds of each group
    write_csv(out / "results.csv", plan.columns, rows)
    write_plots(plan, summary, out)     # figure 6 against n, and one plot a parameter

Every run is done in a fresh worker process (spawned; at most ``jobs`` at a time): a
row's peak memory is then that run's own, measured as ``robomotion run`` measures it.
Rows come back in any order and are put in the plan's order, so the CSV does not
depend on ``jobs``.  ``read_rows`` reads a results file back (``--resume``); files are
written to a temporary name beside the target and renamed into place.
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import itertools
import multiprocessing
import multiprocessing.connection
import signal
import threading
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..output.files import atomic_path
from ..output.plots import (
    PAPER_ROBOMOTION,
    SIZE_PLOTS,
    param_plot_name,
    write_param_plot,
    write_size_plots,
)
from .scenario import ALGORITHMS, MODELS, Scenario, ScenarioError
from .sim import BASELINE_RESULTS

VIOLATION_KINDS = ("stability", "connectivity", "conservation")

RESULT_COLUMNS = (
    "size",
    "modules",
    "algorithm",
    "model",
    "seed",
    "steps",
    "steps_per_unit",
    "sam",
    "actuations",
    "messages_sent",
    "messages_per_unit",
    "messages_delivered",
    "messages_dropped",
    "moves_granted",
    "moves_denied",
    "violations",
    *(f"{kind}_violations" for kind in VIOLATION_KINDS),
    "deadlock",
    "reached",
    "wall_seconds",
    "peak_rss_bytes",
)
"""The columns of ``results.csv`` without parameters; a plan's swept parameters come
right before ``seed`` (``Plan.columns``)."""

MEASURED = ("wall_seconds", "peak_rss_bytes")
"""The columns that are measured, not determined by the seed: they differ between two
sweeps of the same plan; every other column is the same."""

SUMMARISED = (
    "steps",
    "steps_per_unit",
    "sam",
    "actuations",
    "messages_sent",
    "messages_per_unit",
    "messages_delivered",
    "messages_dropped",
    "moves_granted",
    "moves_denied",
    "violations",
    "wall_seconds",
    "peak_rss_bytes",
)
"""The metrics that the summary gives as mean, min and max over the seeds."""

_COUNTED = ("violations", *(f"{kind}_violations" for kind in VIOLATION_KINDS))

SUMMARY_COLUMNS = (
    "size",
    "modules",
    "algorithm",
    "model",
    "runs",
    "reached",
    *_COUNTED,
    "deadlocks",
    *(f"{metric}_{stat}" for metric in SUMMARISED for stat in ("mean", "min", "max")),
)
"""The columns of ``summary.csv`` without parameters (``Plan.summary_columns``):
``violations`` and the kinds are totals over the seeds."""

PAPER_SERIAL = PAPER_ROBOMOTION  # (the name of earlier releases)
PLOTS = SIZE_PLOTS

DEFAULT_SIZES = (4, 6, 8, 10)
DEFAULT_SEEDS = (1, 2, 3)
DEFAULT_MODELS = ("serial", "synchronous", "asynchronous")
DEFAULT_ALGORITHMS = ("robomotion",)

# Scenario keys that have options of their own in a sweep.
GRID_KEYS = {
    "world.size": "--sizes",
    "world.shape": "--sizes",
    "world.sides": "--sizes",
    "run.seed": "--seeds",
    "run.model": "--models",
    "algorithm": "--algorithms",
    "name": "",
}

_INTS = {
    "size", "modules", "seed", "steps", "actuations", "messages_sent", "messages_delivered",
    "messages_dropped", "moves_granted", "moves_denied", "violations", "peak_rss_bytes",
    *(f"{kind}_violations" for kind in VIOLATION_KINDS),
}  # fmt: skip
_FLOATS = {"steps_per_unit", "sam", "messages_per_unit", "wall_seconds"}
_BOOLS = {"deadlock", "reached"}


class SweepError(ValueError):
    """A sweep that cannot be run; the message names the option at fault."""


# -- the plan ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    """One run of a sweep: a cube of side ``size`` under ``model`` from ``seed``."""

    size: int
    seed: int
    model: str
    scenario: Scenario
    algorithm: str = "robomotion"
    params: tuple[tuple[str, Any], ...] = ()

    def describe(self) -> str:
        what = "" if self.algorithm == "robomotion" else f"{self.algorithm}, "
        extra = "".join(f", {k}={v}" for k, v in self.params)
        return f"{what}cube {self.size}, {self.model}{extra}, seed {self.seed}"

    def key(self) -> tuple[str, ...]:
        """What identifies the run in ``results.csv``, as the file writes it."""
        return _key(
            {"size": self.size, "algorithm": self.algorithm, "model": self.model,
             "seed": self.seed, **dict(self.params)},
            [k for k, _ in self.params],
        )  # fmt: skip


def _key(row: Mapping[str, Any], params: Sequence[str]) -> tuple[str, ...]:
    return tuple(str(row[c]) for c in ("size", "algorithm", "model", *params, "seed"))


@dataclass(frozen=True)
class Plan:
    """Every run of a sweep, validated before the first one starts."""

    runs: tuple[Run, ...]
    params: tuple[str, ...] = ()
    base: Scenario = field(default_factory=Scenario.default)

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns of ``results.csv``: the parameters come before ``seed``."""
        i = RESULT_COLUMNS.index("seed")
        return (*RESULT_COLUMNS[:i], *self.params, *RESULT_COLUMNS[i:])

    @property
    def summary_columns(self) -> tuple[str, ...]:
        i = SUMMARY_COLUMNS.index("runs")
        return (*SUMMARY_COLUMNS[:i], *self.params, *SUMMARY_COLUMNS[i:])

    @property
    def groups(self) -> tuple[str, ...]:
        """The keys of a summary group: everything but the seed."""
        return ("size", "algorithm", "model", *self.params)

    def settings(self) -> dict[str, Any]:
        """What the rows of this plan depend on besides their own keys (for ``--resume``):
        the base scenario without the world, seed, model and algorithm, and the
        swept keys."""
        header = self.base.header()
        header.pop("name", None)
        header.pop("description", None)
        header.pop("world", None)
        header.pop("algorithm", None)
        header.pop("convex_transitions", None)
        header["run"].pop("seed", None)
        header["run"].pop("model", None)
        header["run"].pop("goal", None)
        for key in self.params:  # a swept key's base value does not matter
            table, _, name = key.rpartition(".")
            (header.get(table, {}) if table else header).pop(name, None)
        return {"format": "robomotion-sweep", "version": 1, "base": header,
                "params": list(self.params)}  # fmt: skip

    @classmethod
    def build(
        cls,
        sizes: Iterable[int] = DEFAULT_SIZES,
        seeds: Iterable[int] = DEFAULT_SEEDS,
        models: Iterable[str] = DEFAULT_MODELS,
        base: Scenario | None = None,
        changes: Mapping[str, Any] | None = None,
        algorithms: Iterable[str] = DEFAULT_ALGORITHMS,
        params: Sequence[tuple[str, Sequence[Any]]] = (),
    ) -> Plan:
        """The runs ``sizes x algorithms x models x params x seeds``, in that order
        (sizes ascending, the rest in the given order, repeats dropped).

        ``base`` (default: the default scenario) gives everything but the world, the
        seed, the model and the algorithm: faults, runtime options, limits and
        monitors; ``changes`` are dotted scenario keys applied to it first
        (``{"faults.drop": 0.1}``), and ``params`` are the swept keys with their values
        (``[("faults.drop", [0.0, 0.1])]``).  Outputs of the base are dropped: a sweep
        writes no traces.
        """
        sizes, seeds, models, algorithms = (_unique(v) for v in (sizes, seeds, models, algorithms))
        for option, values in (
            ("--sizes", sizes), ("--seeds", seeds), ("--models", models),
            ("--algorithms", algorithms),
        ):  # fmt: skip
            if not values:
                raise SweepError(f"{option}: give at least one value")
        for size in sizes:
            if size < 4 or size % 2:
                raise SweepError(f"--sizes: a cube side must be an even number >= 4, got {size}")
        for seed in seeds:
            if seed < 0:
                raise SweepError(f"--seeds: a seed must be an integer >= 0, got {seed}")
        for model in models:
            if model not in MODELS:
                raise SweepError(f"--models: must be among {', '.join(MODELS)}, got {model!r}")
        for algorithm in algorithms:
            if algorithm not in ALGORITHMS:
                raise SweepError(
                    f"--algorithms: must be among {', '.join(ALGORITHMS)}, got {algorithm!r}"
                )
        base = base or Scenario.default()
        try:
            base = base.override({**(changes or {}), "output.trace": None, "output.json": None})
        except ScenarioError as e:
            raise SweepError(str(e)) from None
        keys = [key for key, _ in params]
        for key, values in params:
            if keys.count(key) > 1:
                raise SweepError(f"--param {key}: given twice; give its values once")
            if not values:
                raise SweepError(f"--param {key}: give at least one value")
        grid = [[(key, v) for v in _unique(values)] for key, values in params]
        runs = []
        for size in sorted(sizes):
            for algorithm in algorithms:
                for model in models:
                    for combo in itertools.product(*grid):
                        for seed in seeds:
                            this = {
                                "name": f"sweep {algorithm} cube{size} {model} seed{seed}",
                                "algorithm": algorithm,
                                "world.size": size,
                                "run.seed": seed,
                                "run.model": model,
                                **dict(combo),
                            }
                            try:
                                s = base.override(this, "--param")
                            except ScenarioError as e:
                                raise SweepError(str(e)) from None
                            runs.append(Run(size, seed, model, s, algorithm, combo))
        return cls(tuple(runs), tuple(keys), base)


def parse_ints(text: str, option: str) -> list[int]:
    """``"4,6,8"`` as ``[4, 6, 8]``; ``SweepError`` naming ``option`` if it is not that."""
    values = []
    for part in text.split(","):
        part = part.strip()
        try:
            values.append(int(part))
        except ValueError:
            raise SweepError(
                f"{option}: expected comma-separated integers such as 4,6,8, got {text!r}"
            ) from None
    return values


def parse_names(text: str) -> list[str]:
    """``"serial, synchronous"`` as ``["serial", "synchronous"]``."""
    return [part.strip() for part in text.split(",") if part.strip()]


def parse_param(text: str, base: Scenario | None = None) -> tuple[str, list[Any]]:
    """``"faults.drop=0,0.1,0.5"`` as ``("faults.drop", [0.0, 0.1, 0.5])``.

    Each value is read as a TOML value (a number, ``true``, a ``[list]``; anything else
    is a string) and checked against the scenario: an integer where the key wants a
    number becomes a float.  ``SweepError`` names the key and the value at fault."""
    key, eq, values = text.partition("=")
    key = key.strip()
    if not eq or not key:
        raise SweepError(f"--param: expected KEY=V1,V2,... such as faults.drop=0,0.1, got {text!r}")
    if key in GRID_KEYS:
        own = GRID_KEYS[key]
        raise SweepError(
            f"--param {key}: " + (f"use {own} for it" if own else "a sweep names its runs itself")
        )
    if key.startswith("output."):
        raise SweepError(f"--param {key}: a sweep writes no traces or metrics files per run")
    base = base or Scenario.default()
    parsed = []
    for part in _split_values(values):
        value = _toml_value(part)
        try:
            s = base.override({key: value}, "--param")
        except ScenarioError as e:
            number = isinstance(value, int) and not isinstance(value, bool)
            try:
                if not number:
                    raise
                s = base.override({key: float(value)}, "--param")
            except ScenarioError:
                raise SweepError(str(e)) from None
        parsed.append(_lookup(s.model_dump(by_alias=True), key))  # as the scenario holds it
    if any(isinstance(v, list) for v in parsed):
        parsed = [tuple(v) if isinstance(v, list) else v for v in parsed]  # (hashable)
    if not parsed:
        raise SweepError(f"--param {key}: give at least one value after '='")
    return key, parsed


def _lookup(data: Mapping[str, Any], key: str) -> Any:
    for part in key.split("."):
        data = data[part]
    return data


def _split_values(text: str) -> list[str]:
    """Split at the commas outside brackets: ``[0.05,0.5],[0,1]`` is two values."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts if p.strip()]


def _toml_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _unique(values: Iterable[Any]) -> list[Any]:
    return list(dict.fromkeys(values))


# -- running ----------------------------------------------------------------------------------


class RunError(Exception):
    """A run of the sweep that ended with an error instead of metrics."""


def run_sweep(
    plan: Plan,
    jobs: int = 1,
    done: Mapping[tuple[str, ...], Mapping[str, Any]] | None = None,
    on_start: Callable[[int, list[Run]], None] | None = None,
    on_row: Callable[[list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the plan, at most ``jobs`` runs at a time, each in a fresh worker process;
    return the rows in the plan's order.

    ``done`` maps the keys of runs already finished (``Run.key``) to their rows: those
    runs are not run again.  ``on_start(finished, running)`` is called whenever a run
    starts, and ``on_row(rows so far, in plan order)`` after each run ends (to save
    results as they come).  A run that fails raises ``RunError``; an interrupt stops
    every worker and is raised again.
    """
    if jobs < 1:
        raise SweepError(f"--jobs: must be at least 1, got {jobs}")
    runs = plan.runs
    rows: dict[int, dict[str, Any]] = {}
    for i, run in enumerate(runs):
        if done is not None and run.key() in done:
            rows[i] = {**done[run.key()], **dict(run.params)}
    todo = [i for i in range(len(runs)) if i not in rows]
    todo.reverse()  # popped from the end: in plan order
    spawn = multiprocessing.get_context("spawn")
    running: dict[Any, tuple[int, Any]] = {}
    try:
        while todo or running:
            while todo and len(running) < jobs:
                i = todo.pop()
                with _signals_held():
                    conn, worker = _start(spawn, runs[i].scenario)
                    running[conn] = (i, worker)
                if on_start is not None:
                    on_start(len(rows), [runs[j] for j, _ in running.values()])
            for conn in multiprocessing.connection.wait(list(running)):
                i, worker = running.pop(conn)
                try:
                    metrics = _finish(conn, worker)
                except RunError as e:
                    raise RunError(f"{runs[i].describe()}: the run failed: {e}") from None
                rows[i] = result_row(plan, runs[i], metrics)
                if on_row is not None:
                    on_row([rows[j] for j in sorted(rows)])
    finally:
        for conn, (_, worker) in running.items():  # an interrupt or a failure: stop the others
            _stop(conn, worker)
    return [rows[i] for i in range(len(runs))]


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM wait while a worker is started and taken on (in the main thread).

    Both are the sweep's to handle, never the worker's.  One that comes meanwhile reaches
    the sweep's handler once they are unblocked, after the worker is in the list of those to
    stop (raised in the middle of the start, it left the worker's interpreter reading half
    its instructions: a traceback; raised before the worker was listed, it left the worker
    running, and the sweep waited for it at exit).  The worker starts with them blocked (a
    spawned process inherits the mask) and ignores SIGINT before it unblocks them
    (``_worker``).  The sweep's own handlers are never touched: setting SIGINT to "ignore"
    here, even for a moment, discarded a Ctrl-C already pending (the kernel drops a pending
    signal whose action becomes SIG_IGN), and the sweep ran on to its end."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signals = {signal.SIGINT, signal.SIGTERM}
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    except BaseException:  # a signal that came just before: handled, and raised, here
        signal.pthread_sigmask(signal.SIG_UNBLOCK, signals)
        raise
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, signals)


def _start(spawn: Any, scenario: Scenario) -> tuple[Any, Any]:
    """Start a worker for one run (within ``_signals_held``); return the end of the pipe its
    result comes on, and the worker process."""
    receive, send = spawn.Pipe(duplex=False)
    # Not daemonic: a large run checks its invariants in a process of its own
    # (checks/monitors/process.py), which a daemonic process may not start; every path
    # stops the worker all the same (``_stop``).
    worker = spawn.Process(target=_worker, args=(scenario, send), daemon=False)
    worker.start()
    send.close()
    return receive, worker


def _finish(conn: Any, worker: Any) -> dict[str, Any]:
    """The metrics a worker sent, once it has ended."""
    try:
        status, value = conn.recv()
    except EOFError:
        worker.join()
        raise RunError(f"the worker process died (exit code {worker.exitcode})") from None
    finally:
        conn.close()
    worker.join()
    if status != "ok":
        raise RunError(value)
    return value


def _stop(conn: Any, worker: Any) -> None:
    """Stop a worker: SIGTERM (its run ends there, its monitor process stopped), and if it
    has not ended within ``_STOP_WAIT`` seconds, SIGKILL."""
    worker.terminate()
    worker.join(_STOP_WAIT)
    if worker.exitcode is None:
        worker.kill()
        worker.join()
    conn.close()


_STOP_WAIT = 10.0


def _terminated(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)  # the run's ``finally`` stops what it started


def _worker(scenario: Scenario, send: Any) -> None:
    """The body of a worker process: run, send back the metrics or the error."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the sweep to handle
    signal.signal(signal.SIGTERM, _terminated)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        send.send(("ok", asyncio.run(scenario.to_simulation().run()).metrics))
    except Exception as e:
        send.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        send.close()


def result_row(plan: Plan, run: Run, metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The row of ``results.csv`` for one run."""
    kinds = metrics.get("violations_by_kind", {})
    goal = metrics.get("goal") or run.scenario.goal
    row: dict[str, Any] = {
        "size": run.size,
        "algorithm": run.algorithm,
        "model": run.model,
        "seed": run.seed,
        **dict(run.params),
        "messages_per_unit": metrics["messages_sent"] / goal,
        **{f"{kind}_violations": kinds.get(kind, 0) for kind in VIOLATION_KINDS},
    }
    for column in plan.columns:
        if column not in row:
            row[column] = metrics[column]
    return {column: row[column] for column in plan.columns}


def row_succeeded(row: Mapping[str, Any]) -> bool:
    """The run reached its goal with no deadlock and no violation; for a baseline,
    stability violations are counted, not failed (``sim.succeeded``)."""
    if not row["reached"] or row["deadlock"]:
        return False
    if row["algorithm"] == "robomotion":
        return row["violations"] == 0
    return all(row[f"{k}_violations"] == 0 for k in VIOLATION_KINDS if k not in BASELINE_RESULTS)


def succeeded(rows: Iterable[Mapping[str, Any]]) -> bool:
    """Whether every run succeeded (``row_succeeded``)."""
    return all(row_succeeded(r) for r in rows)


# -- reading a results file back --------------------------------------------------------------


def read_rows(path: Path, plan: Plan) -> dict[tuple[str, ...], dict[str, Any]]:
    """The rows of a ``results.csv`` written for ``plan`` (same columns), by run key.

    ``SweepError`` if the file is not such a file: it was made by another kind of sweep."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            columns = tuple(reader.fieldnames or ())
            if columns != plan.columns:
                raise SweepError(
                    f"--resume: {path} has the columns of another sweep "
                    f"({', '.join(columns) or 'none'}); expected {', '.join(plan.columns)}"
                )
            rows = {}
            for n, raw in enumerate(reader, start=2):
                if None in raw or any(v is None for v in raw.values()):
                    raise SweepError(f"--resume: {path}:{n}: not a complete row")
                row = _typed(plan.columns, raw, f"{path}:{n}")
                rows[_key(row, plan.params)] = row
            return rows
    except UnicodeDecodeError as e:
        raise SweepError(f"--resume: {path}: not UTF-8 text: {e}") from None
    except csv.Error as e:
        raise SweepError(f"--resume: {path}: not a CSV file: {e}") from None


def _typed(columns: Sequence[str], raw: Mapping[str, str], where: str) -> dict[str, Any]:
    """A row with its values as the sweep makes them (CSV gives strings; the values of
    parameters stay strings until ``run_sweep`` puts the plan's own in their place)."""
    row: dict[str, Any] = {}
    try:
        for column in columns:
            v = raw[column]
            if not isinstance(v, str):
                row[column] = v
            elif column in _INTS:
                row[column] = int(v)
            elif column in _FLOATS:
                row[column] = float(v) if v not in ("", "None") else None
            elif column in _BOOLS:
                if v not in ("True", "False"):
                    raise ValueError(f"{column}: expected True or False, got {v!r}")
                row[column] = v == "True"
            else:
                row[column] = v
    except (KeyError, ValueError) as e:
        raise SweepError(f"--resume: {where}: not a row of this sweep: {e}") from None
    return row


def kept_rows(
    plan: Plan, done: Mapping[tuple[str, ...], Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """The rows of a results file (``read_rows``) that are not runs of ``plan``, in the
    file's order: an earlier sweep with the same settings over other sizes, seeds,
    models, algorithms or parameter values.  ``--resume`` keeps them beside this plan's
    rows (a sweep extended by a size loses nothing); their parameter values are read
    back as the plan's would be (``0.1`` a number, not a string)."""
    mine = {run.key() for run in plan.runs}
    kept = []
    for key, row in done.items():
        if key in mine:
            continue
        kept.append({**row, **{k: _toml_value(str(row[k])) for k in plan.params}})
    return kept


def with_kept(
    kept: Sequence[Mapping[str, Any]], rows: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """``kept`` and this plan's ``rows`` as one list, sizes ascending (stable: at one
    size the kept rows first, in their order, then the plan's in its order)."""
    return sorted([*map(dict, kept), *map(dict, rows)], key=lambda r: int(r["size"]))


# -- summaries --------------------------------------------------------------------------------


def summarise(plan: Plan, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per group of seeds (size, algorithm, model, parameters), sizes
    ascending, the rest in the rows' order: the number of runs, how many reached the
    goal, the violations (of each kind) and deadlocks in all, and the mean, min and
    max of ``SUMMARISED``."""
    keys = plan.groups
    groups: dict[tuple[str, ...], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(str(r[k]) for k in keys), []).append(r)
    summary = []
    for group in groups.values():
        first = group[0]
        s: dict[str, Any] = {k: first[k] for k in keys}
        s["modules"] = first["modules"]
        s["runs"] = len(group)
        s["reached"] = sum(bool(r["reached"]) for r in group)
        for column in _COUNTED:
            s[column] = sum(r.get(column, 0) for r in group)
        s["deadlocks"] = sum(bool(r["deadlock"]) for r in group)
        for metric in SUMMARISED:
            values = [r[metric] for r in group if r.get(metric) is not None]
            s[f"{metric}_mean"] = sum(values) / len(values) if values else None
            s[f"{metric}_min"] = min(values) if values else None
            s[f"{metric}_max"] = max(values) if values else None
        summary.append({c: s.get(c) for c in plan.summary_columns})
    summary.sort(key=lambda s: s["size"])  # (stable: the rest keep the plan's order)
    return summary


def growth(summary: Sequence[Mapping[str, Any]], plan: Plan) -> list[dict[str, Any]]:
    """For each line of figure 6 with three sizes or more: the least-squares line of
    the mean steps per unit distance against the cube side ``n^(1/3)``, and how well
    it fits (``r2``, 1 for a perfect line)."""
    lines: dict[tuple[str, ...], list[tuple[float, float]]] = {}
    others = [k for k in plan.groups if k != "size"]
    for s in summary:
        if s["steps_per_unit_mean"] is not None:
            key = tuple(str(s[k]) for k in others)
            lines.setdefault(key, []).append((float(s["size"]), s["steps_per_unit_mean"]))
    out = []
    for key, points in lines.items():
        if len(points) < 3:
            continue
        n = len(points)
        mx = sum(p[0] for p in points) / n
        my = sum(p[1] for p in points) / n
        sxx = sum((p[0] - mx) ** 2 for p in points)
        sxy = sum((p[0] - mx) * (p[1] - my) for p in points)
        syy = sum((p[1] - my) ** 2 for p in points)
        slope = sxy / sxx
        r2 = (sxy * sxy / (sxx * syy)) if syy > 0 else 1.0
        out.append(
            {**dict(zip(others, key, strict=True)), "sizes": n, "slope": slope,
             "intercept": my - slope * mx, "r2": r2}
        )  # fmt: skip
    return out


def write_csv(path: Path, columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> None:
    """Write ``rows`` as CSV with a header of ``columns``, atomically."""
    with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def write_plots(plan: Plan, summary: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    """Figure 6 against n (``steps_per_unit.png``, ``sam.png``, ``figure6.png``), and
    for the size and every swept parameter with two values or more a plot against it
    (``param-size.png``, ``param-KEY.png``); returns their paths."""
    lines = [k for k in plan.groups if k != "size"]
    written = write_size_plots(summary, out, lines)
    for key in plan_plots(plan, summary):
        others = [k for k in plan.groups if k != key]
        written.append(write_param_plot(summary, key, others, out))
    return written


def plan_plots(plan: Plan, summary: Sequence[Mapping[str, Any]]) -> list[str]:
    """The keys that get a plot of their own: the size and the swept parameters, each
    with two values or more in ``summary``."""
    return [k for k in ("size", *plan.params) if len({str(s[k]) for s in summary}) > 1]


def output_names(plan: Plan) -> list[str]:
    """Every file a sweep of ``plan`` may write in its directory."""
    return ["results.csv", "summary.csv", "sweep.json", *SIZE_PLOTS,
            *(param_plot_name(k) for k in ("size", *plan.params))]  # fmt: skip


def stale_outputs(directory: Path) -> list[Path]:
    """Files an earlier sweep may have left in ``directory``: its summary, its plots
    (``param-*.png`` included) and its results."""
    names = ["results.csv", "summary.csv", "sweep.json", *SIZE_PLOTS]
    found = [directory / n for n in names if (directory / n).is_file()]
    found += sorted(p for p in directory.glob("param-*.png") if p.is_file())
    return found


__all__ = [
    "DEFAULT_ALGORITHMS",
    "DEFAULT_MODELS",
    "DEFAULT_SEEDS",
    "DEFAULT_SIZES",
    "MEASURED",
    "PAPER_SERIAL",
    "PLOTS",
    "RESULT_COLUMNS",
    "SUMMARY_COLUMNS",
    "VIOLATION_KINDS",
    "Plan",
    "Run",
    "RunError",
    "SweepError",
    "atomic_path",
    "growth",
    "kept_rows",
    "output_names",
    "parse_ints",
    "parse_names",
    "parse_param",
    "plan_plots",
    "read_rows",
    "result_row",
    "row_succeeded",
    "run_sweep",
    "stale_outputs",
    "succeeded",
    "summarise",
    "with_kept",
    "write_csv",
    "write_plots",
]
