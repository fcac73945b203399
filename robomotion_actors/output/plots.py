"""The pictures of a sweep, drawn from its summary rows (one row per group of seeds).

    write_size_plots(summary, out)        # steps_per_unit.png, sam.png, figure6.png
    write_param_plot(summary, "faults.drop", others, out)   # param-faults.drop.png

A summary row holds ``size``, ``modules``, ``algorithm``, ``model``, the swept
parameters, and ``METRIC_mean``, ``METRIC_min`` and ``METRIC_max`` over the seeds of
each metric.  Every line is the mean over the seeds, with bars from the min to the
max.  Matplotlib is imported only when something is drawn; every file is written to a
temporary name and renamed into place.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .files import atomic_path

PAPER_ROBOMOTION = ((10**3, 12.33, 0.098), (80**3, 13.43, 0.075))
"""The paper's Robomotion figures, serial model: (modules n, steps per unit, SAM rate)."""

SIZE_PLOTS = ("steps_per_unit.png", "sam.png", "figure6.png")

_ALGORITHM_NAMES = {"robomotion": "Robomotion", "waterflow": "Waterflow"}
_ALGORITHM_MARKERS = {"robomotion": ("o", "-"), "waterflow": ("s", "--")}
_MODEL_COLOURS = {
    "serial": ("#1f77b4", "#d62728"),  # (Robomotion, a baseline)
    "synchronous": ("#ff7f0e", "#8c564b"),
    "asynchronous": ("#2ca02c", "#9467bd"),
    "wallclock": ("#17becf", "#e377c2"),
}
_SIZE_PANELS = {
    "steps_per_unit": ("time steps per unit distance", 1.0, "{:.2f}"),
    "sam": ("SAM rate (%)", 100.0, "{:.1f}%"),
}
_PARAM_PANELS = (
    ("steps_per_unit", "time steps per unit distance"),
    ("messages_per_unit", "messages sent per unit distance"),
    ("violations", "violations (checks that found one)"),
    ("deadlock", "deadlocked runs (of the seeds)"),
)


def param_plot_name(key: str) -> str:
    """The file of the plot against parameter ``key``: ``param-faults.drop.png``."""
    return f"param-{key}.png"


def label(group: Mapping[str, Any], keys: Sequence[str]) -> str:
    """``Waterflow, serial, faults.drop=0.1``: the algorithm, then the other keys' values."""
    parts = []
    for key in keys:
        value = group[key]
        if key == "algorithm":
            parts.append(_ALGORITHM_NAMES.get(value, str(value)))
        elif key == "model":
            parts.append(str(value))
        elif key == "size":
            parts.append(f"side {value}")
        else:
            parts.append(f"{key}={value}")
    return ", ".join(parts)


def _style(group: Mapping[str, Any], index: int | None) -> dict[str, Any]:
    """Marker and line by algorithm; colour by model, or by ``index`` when lines of
    one model differ in other keys (the same colour for both algorithms)."""
    algorithm = group.get("algorithm", "robomotion")
    marker, line = _ALGORITHM_MARKERS.get(algorithm, ("D", "-."))
    if index is None:
        robo, other = _MODEL_COLOURS.get(group.get("model", ""), ("#7f7f7f", "#bcbd22"))
        colour = robo if algorithm == "robomotion" else other
    else:
        import matplotlib

        colour = matplotlib.colormaps["tab10"](index % 10)
    return {"color": colour, "marker": marker, "linestyle": line}


def _colours(groups: Sequence[tuple[dict[str, Any], Any]]) -> list[int | None]:
    """For each line: ``None`` (colour by model) if the lines differ only in algorithm and
    model, else the index of its values other than the algorithm."""

    def rest(group: Mapping[str, Any]) -> tuple:
        return tuple(str(v) for k, v in group.items() if k != "algorithm")

    combos = list(dict.fromkeys(rest(g) for g, _ in groups))
    models = {str(g.get("model")) for g, _ in groups}
    if len(combos) <= len(models):
        return [None] * len(groups)
    return [combos.index(rest(g)) for g, _ in groups]


def _groups(
    summary: Sequence[Mapping[str, Any]], keys: Sequence[str]
) -> list[tuple[dict[str, Any], list[Mapping[str, Any]]]]:
    """The summary rows split by the values of ``keys``, in order of first appearance."""
    groups: dict[tuple, tuple[dict[str, Any], list[Mapping[str, Any]]]] = {}
    for s in summary:
        k = tuple(str(s[key]) for key in keys)
        if k not in groups:
            groups[k] = ({key: s[key] for key in keys}, [])
        groups[k][1].append(s)
    return list(groups.values())


def _line(ax: Any, points: list[tuple[float, float, float, float]], **style: Any) -> None:
    """Means with bars from min to max."""
    points.sort()
    x = [p[0] for p in points]
    mean = [p[1] for p in points]
    # (a mean of equal values may round a hair past them: no negative bar)
    below = [max(0.0, p[1] - p[2]) for p in points]
    above = [max(0.0, p[3] - p[1]) for p in points]
    ax.errorbar(x, mean, yerr=[below, above], markersize=5, capsize=3, linewidth=1.6, **style)


# -- against the size: figure 6 ----------------------------------------------------------------


def write_size_plots(
    summary: Sequence[Mapping[str, Any]], out: Path, lines: Sequence[str] = ("algorithm", "model")
) -> list[Path]:
    """``steps_per_unit.png``, ``sam.png`` and ``figure6.png`` (the two side by side, as
    the paper's figure 6) in ``out``: a line per value of ``lines`` (the algorithm, the
    model and any swept parameter), against the number of modules; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    counts = sorted({s["runs"] for s in summary}) or [0]
    seeds = str(counts[0]) if len(counts) == 1 else f"{counts[0]} to {counts[-1]}"
    note = f"mean over {seeds} seed{'s' if seeds != '1' else ''}, bars from min to max"
    titles = {"steps_per_unit": "time steps per unit distance", "sam": "SAM rate"}
    names = [_ALGORITHM_NAMES.get(a, a) for a in dict.fromkeys(s["algorithm"] for s in summary)]
    what = " and ".join(names) or "Robomotion"
    written = []
    for metric, title in titles.items():
        fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
        _size_panel(ax, summary, metric, lines)
        ax.set_title(f"{what}, cube test: {title}\n({note})", fontsize=11)
        written.append(_save(fig, out / f"{metric}.png"))
        plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
    for ax, (metric, title) in zip(axes, titles.items(), strict=True):
        _size_panel(ax, summary, metric, lines)
        ax.set_title(title[0].upper() + title[1:])
    fig.suptitle(
        f"{what}: the cube test as in Slee and Reif's figure 6 ({note})", fontweight="bold"
    )
    written.append(_save(fig, out / "figure6.png"))
    plt.close(fig)
    return written


def _size_panel(
    ax: Any, summary: Sequence[Mapping[str, Any]], metric: str, lines: Sequence[str]
) -> None:
    ylabel, scale, fmt = _SIZE_PANELS[metric]
    groups = _groups(summary, lines)
    for (group, rows), index in zip(groups, _colours(groups), strict=True):
        points = [
            (
                s["modules"],
                s[f"{metric}_mean"] * scale,
                s[f"{metric}_min"] * scale,
                s[f"{metric}_max"] * scale,
            )
            for s in rows
            if s[f"{metric}_mean"] is not None
        ]
        if not points:
            continue
        _line(ax, points, label=label(group, lines) + " (this simulator)", **_style(group, index))
    paper_n = [p[0] for p in PAPER_ROBOMOTION]
    paper_v = [(p[1] if metric == "steps_per_unit" else p[2]) * scale for p in PAPER_ROBOMOTION]
    ax.plot(
        paper_n,
        paper_v,
        color="black",
        linestyle=":",
        marker="*",
        markersize=11,
        linewidth=1.2,
        label="paper: Robomotion (serial)",
        zorder=5,
    )
    for i, (x, y) in enumerate(zip(paper_n, paper_v, strict=True)):
        right = i == len(paper_n) - 1  # the last label goes left of its point, inside the axes
        ax.annotate(
            f"paper: {fmt.format(y)}",
            (x, y),
            textcoords="offset points",
            xytext=(-7 if right else 7, 9),
            ha="right" if right else "left",
            fontsize=8,
            bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "edgecolor": "none",
                  "alpha": 0.8},
            zorder=6,
        )  # fmt: skip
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
    ax.set_ylabel(ylabel)
    lo, hi = ax.get_ylim()
    ax.set_ylim(0, hi * 1.12)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")


# -- against a parameter ---------------------------------------------------------------------


def write_param_plot(
    summary: Sequence[Mapping[str, Any]], key: str, others: Sequence[str], out: Path
) -> Path:
    """``param-KEY.png``: steps per unit distance, messages per unit distance,
    violations and deadlocks against ``key`` (a scenario key, or ``size``), a line per
    value of the ``others`` keys, with the spread over the seeds."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    values = list(dict.fromkeys(s[key] for s in summary))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    position = {v: (float(v) if numeric else i) for i, v in enumerate(values)}
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.4), layout="constrained")
    seeds = max((s["runs"] for s in summary), default=0)
    for ax, (metric, title) in zip(axes.flat, _PARAM_PANELS, strict=True):
        groups = _groups(summary, others)
        for (group, rows), index in zip(groups, _colours(groups), strict=True):
            if metric == "deadlock":
                points = [(position[s[key]], s["deadlocks"], s["deadlocks"], s["deadlocks"])
                          for s in rows]  # fmt: skip
            else:
                points = [
                    (position[s[key]], s[f"{metric}_mean"], s[f"{metric}_min"],
                     s[f"{metric}_max"])
                    for s in rows
                    if s[f"{metric}_mean"] is not None
                ]  # fmt: skip
            if not points:
                continue
            _line(ax, points, label=label(group, others), **_style(group, index))
        ax.set_title(title[0].upper() + title[1:])
        ax.set_xlabel("cube side" if key == "size" else key)
        if not numeric:
            ax.set_xticks(range(len(values)), [str(v) for v in values])
        lo, hi = ax.get_ylim()
        ax.set_ylim(0, max(hi * 1.12, 1.0))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    name = "the cube side" if key == "size" else key
    fig.suptitle(
        f"The cube test against {name} (mean over {seeds} seed{'s' if seeds != 1 else ''}, "
        "bars from min to max)",
        fontweight="bold",
    )
    path = _save(fig, out / param_plot_name(key))
    plt.close(fig)
    return path


def _save(fig: Any, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    return path


__all__ = [
    "PAPER_ROBOMOTION",
    "SIZE_PLOTS",
    "label",
    "param_plot_name",
    "write_param_plot",
    "write_size_plots",
]
