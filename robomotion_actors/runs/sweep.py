"""Sweeps of the cube test (SPEC 7) over sizes, seeds and execution models.

    plan = Plan.build(sizes=[4, 6], seeds=[1, 2], models=["serial"])
    rows = run_sweep(plan)              # one row per run, with the keys of RESULT_COLUMNS
    summary = summarise(rows)           # mean, min and max over seeds per size x model
    write_csv(out / "results.csv", RESULT_COLUMNS, rows)
    write_plots(summary, out)           # steps_per_unit.png, sam.png, figure6.png

Every run is done in a fresh worker process, started when the previous one has ended:
a row's peak memory is then that run's own (measured as ``robomotion run`` measures
it), and a sweep never keeps more than one core busy.  Files are written to a
temporary name beside the target and renamed into place.  Matplotlib is imported
only by the plotting functions.
"""

from __future__ import annotations

import asyncio
import csv
import math
import multiprocessing
import signal
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..output.files import atomic_path
from .scenario import MODELS, Scenario, ScenarioError

RESULT_COLUMNS = (
    "size",
    "modules",
    "model",
    "seed",
    "steps",
    "steps_per_unit",
    "sam",
    "actuations",
    "messages_sent",
    "messages_delivered",
    "messages_dropped",
    "moves_granted",
    "moves_denied",
    "violations",
    "deadlock",
    "reached",
    "wall_seconds",
    "peak_rss_bytes",
)

SUMMARISED = (
    "steps",
    "steps_per_unit",
    "sam",
    "actuations",
    "messages_sent",
    "messages_delivered",
    "messages_dropped",
    "moves_granted",
    "moves_denied",
    "wall_seconds",
    "peak_rss_bytes",
)
"""The metrics that the summary gives as mean, min and max over the seeds."""

SUMMARY_COLUMNS = (
    "size",
    "modules",
    "model",
    "runs",
    "reached",
    "violations",
    "deadlocks",
    *(f"{metric}_{stat}" for metric in SUMMARISED for stat in ("mean", "min", "max")),
)

PAPER_SERIAL = ((10**3, 12.33, 0.098), (80**3, 13.43, 0.075))
"""The paper's serial-model figures: (modules n, time steps per unit distance, SAM rate)."""

DEFAULT_SIZES = (4, 6, 8, 10)
DEFAULT_SEEDS = (1, 2, 3)
DEFAULT_MODELS = ("serial", "synchronous", "asynchronous")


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

    def describe(self) -> str:
        return f"cube {self.size}, {self.model}, seed {self.seed}"


@dataclass(frozen=True)
class Plan:
    """Every run of a sweep, validated before the first one starts."""

    runs: tuple[Run, ...]

    @classmethod
    def build(
        cls,
        sizes: Iterable[int] = DEFAULT_SIZES,
        seeds: Iterable[int] = DEFAULT_SEEDS,
        models: Iterable[str] = DEFAULT_MODELS,
        base: Scenario | None = None,
        changes: Mapping[str, Any] | None = None,
    ) -> Plan:
        """The runs ``sizes x seeds x models`` (sizes ascending, the rest in the given order).

        ``base`` (default: the default scenario) gives everything but the world, the seed
        and the model: faults, runtime options, limits and monitors; ``changes`` are
        dotted scenario keys applied to it first (``{"faults.drop": 0.1}``).  Outputs of
        the base are dropped: a sweep writes no traces.
        """
        sizes, seeds, models = (_unique(v) for v in (sizes, seeds, models))
        for option, values in (("--sizes", sizes), ("--seeds", seeds), ("--models", models)):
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
        base = base or Scenario.default()
        try:
            base = base.override({**(changes or {}), "output.trace": None, "output.json": None})
        except ScenarioError as e:
            raise SweepError(str(e)) from None
        runs = []
        for size in sorted(sizes):
            for model in models:
                for seed in seeds:
                    s = base.override(
                        {
                            "name": f"sweep cube{size} {model} seed{seed}",
                            "world.size": size,
                            "run.seed": seed,
                            "run.model": model,
                        }
                    )
                    runs.append(Run(size, seed, model, s))
        return cls(tuple(runs))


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


def _unique(values: Iterable[Any]) -> list[Any]:
    return list(dict.fromkeys(values))


# -- running ----------------------------------------------------------------------------------


def run_sweep(
    plan: Plan,
    on_start: Callable[[int, Run], None] | None = None,
    on_row: Callable[[list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the plan, one run at a time, each in a fresh worker process; return the rows.

    ``on_start(i, run)`` is called before run ``i``, and ``on_row(rows so far)`` after
    each run (to save results as they come, for instance).  A run that fails raises
    ``RunError``; an interrupt stops the worker and is raised again.
    """
    rows: list[dict[str, Any]] = []
    for i, run in enumerate(plan.runs):
        if on_start is not None:
            on_start(i, run)
        try:
            metrics = _in_worker(run.scenario)
        except RunError as e:
            raise RunError(f"{run.describe()}: the run failed: {e}") from None
        rows.append(result_row(run, metrics))
        if on_row is not None:
            on_row(rows)
    return rows


class RunError(Exception):
    """A run of the sweep that ended with an error instead of metrics."""


def _in_worker(scenario: Scenario) -> dict[str, Any]:
    """The metrics of one run of ``scenario``, done in a fresh (spawned) process."""
    spawn = multiprocessing.get_context("spawn")
    receive, send = spawn.Pipe(duplex=False)
    worker = spawn.Process(target=_worker, args=(scenario, send), daemon=True)
    worker.start()
    send.close()
    try:
        status, value = receive.recv()
    except EOFError:
        worker.join()
        raise RunError(f"the worker process died (exit code {worker.exitcode})") from None
    except BaseException:  # an interrupt: the worker ignores it, so stop it here
        worker.terminate()
        worker.join()
        raise
    finally:
        receive.close()
    worker.join()
    if status != "ok":
        raise RunError(value)
    return value


def _worker(scenario: Scenario, send: Any) -> None:
    """The body of a worker process: run, send back the metrics or the error."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the sweep to handle
    try:
        send.send(("ok", asyncio.run(scenario.to_simulation().run()).metrics))
    except Exception as e:
        send.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        send.close()


def result_row(run: Run, metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The row of ``results.csv`` for one run."""
    row = {"size": run.size, "model": run.model, "seed": run.seed}
    for column in RESULT_COLUMNS:
        if column not in row:
            row[column] = metrics[column]
    return {column: row[column] for column in RESULT_COLUMNS}


def succeeded(rows: Iterable[Mapping[str, Any]]) -> bool:
    """Whether every run reached its goal with no violation and no deadlock."""
    return all(r["reached"] and r["violations"] == 0 and not r["deadlock"] for r in rows)


def summarise(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per size x model: the number of runs, how many reached the goal, the
    violations and deadlocks in all, and the mean, min and max of ``SUMMARISED``."""
    groups: dict[tuple[int, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["size"], r["model"]), []).append(r)
    order = {model: i for i, model in enumerate(_unique(r["model"] for r in rows))}
    summary = []
    for (size, model), group in sorted(groups.items(), key=lambda g: (g[0][0], order[g[0][1]])):
        s: dict[str, Any] = {
            "size": size,
            "modules": group[0]["modules"],
            "model": model,
            "runs": len(group),
            "reached": sum(bool(r["reached"]) for r in group),
            "violations": sum(r["violations"] for r in group),
            "deadlocks": sum(bool(r["deadlock"]) for r in group),
        }
        for metric in SUMMARISED:
            values = [r[metric] for r in group if r[metric] is not None]
            s[f"{metric}_mean"] = sum(values) / len(values) if values else None
            s[f"{metric}_min"] = min(values) if values else None
            s[f"{metric}_max"] = max(values) if values else None
        summary.append(s)
    return summary




def write_csv(path: Path, columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> None:
    """Write ``rows`` as CSV with a header of ``columns``, atomically."""
    with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


# -- plots ------------------------------------------------------------------------------------

PLOTS = ("steps_per_unit.png", "sam.png", "figure6.png")

_MODEL_STYLE = {
    "serial": ("#1f77b4", "o"),
    "synchronous": ("#ff7f0e", "s"),
    "asynchronous": ("#2ca02c", "^"),
    "wallclock": ("#d62728", "v"),
}
_PANELS = {
    "steps_per_unit": ("time steps per unit distance", 1.0, "{:.2f}"),
    "sam": ("SAM rate (%)", 100.0, "{:.1f}%"),
}


def write_plots(summary: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    """``steps_per_unit.png``, ``sam.png`` and ``figure6.png`` (the two side by side, as
    the paper's figure 6) in ``out``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    seeds = max((s["runs"] for s in summary), default=0)
    note = f"mean over {seeds} seed{'s' if seeds != 1 else ''}, bars from min to max"
    titles = {"steps_per_unit": "time steps per unit distance", "sam": "SAM rate"}
    written = []
    for metric, title in titles.items():
        fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
        _panel(ax, summary, metric)
        ax.set_title(f"Robomotion cube test: {title}\n({note})", fontsize=11)
        written.append(_save(fig, out / f"{metric}.png"))
        plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
    for ax, (metric, title) in zip(axes, titles.items(), strict=True):
        _panel(ax, summary, metric)
        ax.set_title(title[0].upper() + title[1:])
    fig.suptitle(f"Robomotion cube test as in Slee and Reif's figure 6 ({note})", fontweight="bold")
    written.append(_save(fig, out / "figure6.png"))
    plt.close(fig)
    return written


def _panel(ax: Any, summary: Sequence[Mapping[str, Any]], metric: str) -> None:
    """One metric against the number of modules: a line per model, min-max error bars."""
    label, scale, fmt = _PANELS[metric]
    models = _unique(s["model"] for s in summary)
    for model in models:
        points = sorted(
            (s["modules"], s[f"{metric}_mean"], s[f"{metric}_min"], s[f"{metric}_max"])
            for s in summary
            if s["model"] == model and s[f"{metric}_mean"] is not None
        )
        if not points:
            continue
        n = [p[0] for p in points]
        mean = [p[1] * scale for p in points]
        below = [(p[1] - p[2]) * scale for p in points]
        above = [(p[3] - p[1]) * scale for p in points]
        colour, marker = _MODEL_STYLE.get(model, ("#7f7f7f", "D"))
        ax.errorbar(
            n,
            mean,
            yerr=[below, above],
            color=colour,
            marker=marker,
            markersize=5,
            capsize=3,
            linewidth=1.6,
            label=f"{model} (this simulator)",
        )
    paper_n = [p[0] for p in PAPER_SERIAL]
    paper_v = [(p[1] if metric == "steps_per_unit" else p[2]) * scale for p in PAPER_SERIAL]
    ax.plot(
        paper_n,
        paper_v,
        color="black",
        linestyle=":",
        marker="*",
        markersize=11,
        linewidth=1.2,
        label="paper (serial)",
        zorder=5,
    )
    for i, (x, y) in enumerate(zip(paper_n, paper_v, strict=True)):
        right = i == len(paper_n) - 1  # the last label goes left of its point, inside the axes
        ax.annotate(
            f"paper: {fmt.format(y)}",
            (x, y),
            textcoords="offset points",
            xytext=(-7 if right else 7, -16),
            ha="right" if right else "left",
            fontsize=8,
            bbox={
                "boxstyle": "round,pad=0.2",
                "facecolor": "white",
                "edgecolor": "none",
                "alpha": 0.8,
            },
            zorder=6,
        )
    ax.set_xscale("log")
    sides = sorted({round(s["modules"] ** (1 / 3)) for s in summary} | {10, 80})
    ticks = [side**3 for side in sides]
    labels, last = [], 0.0
    for side in sides:  # label a tick only if it is clear of the last label
        far = math.log10(side**3 / last) > 0.25 if last else True
        labels.append(f"${side}^3$" if far else "")
        last = side**3 if far else last
    ax.set_xticks(ticks, labels)
    ax.minorticks_off()
    ax.set_xlim(min(ticks) / 1.6, max(ticks) * 1.6)
    ax.set_xlabel("modules in the robot, n")
    ax.set_ylabel(label)
    lo, hi = ax.get_ylim()
    ax.set_ylim(0, hi * 1.12)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")


def _save(fig: Any, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    return path


__all__ = [
    "DEFAULT_MODELS",
    "DEFAULT_SEEDS",
    "DEFAULT_SIZES",
    "PAPER_SERIAL",
    "PLOTS",
    "RESULT_COLUMNS",
    "SUMMARY_COLUMNS",
    "Plan",
    "Run",
    "RunError",
    "SweepError",
    "atomic_path",
    "parse_ints",
    "parse_names",
    "result_row",
    "run_sweep",
    "succeeded",
    "summarise",
    "write_csv",
    "write_plots",
]
