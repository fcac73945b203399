"""``robomotion trace render``: a picture of a trace at one step, and an HTML replay."""

from __future__ import annotations

import os
from functools import partial
from pathlib import Path
from typing import Annotated

import typer

from robomotion_actors.checks.goal import ScenarioUnreadable, expectations
from robomotion_actors.output.files import atomic_path
from robomotion_actors.output.render import AZIM, ELEV, load_replay, render_html, render_png
from robomotion_actors.output.trace import TraceError

from .common import check_trace_file, distinct_paths, fail, out, output_path


def render(
    path: Annotated[
        Path, typer.Argument(help="A trace (JSON Lines or binary) written by robomotion run.")
    ],
    step: Annotated[
        int | None, typer.Option(help="Draw the configuration at the end of this step.")
    ] = None,
    png: Annotated[
        Path | None,
        typer.Option(
            "--out", help="The picture; default: the trace's name with .png (-stepT.png)."
        ),
    ] = None,
    page: Annotated[
        Path | None,
        typer.Option("--html", help="Also write a self-contained interactive 3D replay here."),
    ] = None,
    azim: Annotated[
        float, typer.Option(help="View direction around the vertical, degrees (-90: from -y).")
    ] = AZIM,
    elev: Annotated[float, typer.Option(help="View height above the ground, degrees.")] = ELEV,
) -> None:
    """Draw the robot at one step of a trace (default: the last) as an isometric picture.

    Exit 0 when written; 2 if the trace is missing or invalid, or the step is not in it.
    """
    check_trace_file(path)
    if step is not None and step < 0:
        fail(f"--step: must be a step number >= 0, got {step}")
    try:
        replay = load_replay(path)
    except TraceError as e:
        fail(f"not a valid trace: {e}")
    except OSError as e:
        fail(f"{path}: cannot read: {e.strerror or e}")
    except MemoryError:
        fail(f"not a valid trace: {path}: too large to draw in this machine's memory")
    scenario = replay.header.get("scenario")
    try:  # the distance as the run measured it (along its route); else SPEC 7's mean x
        expect = expectations(scenario if isinstance(scenario, dict) else {}, replay.n)
    except ScenarioUnreadable:
        pass
    else:
        start = replay.cells
        replay.measure(expect.tracker(sum(c[0] for c in start), sum(c[1] for c in start)))
    if step is not None and step > replay.last:
        fail(f"--step: the trace ends at step {replay.last}, got {step}")
    if png is None:
        suffix = ".png" if step is None else f"-step{step}.png"
        stem = path.name.removesuffix(".jsonl").removesuffix(".json").removesuffix(".rmt")
        png = path.with_name(stem + suffix)
    if not -90 <= elev <= 90:
        fail(f"--elev: must be between -90 and 90 degrees, got {elev}")
    targets = [
        (
            output_path(os.fspath(png), "picture"),
            partial(render_png, replay, step=step, azim=azim, elev=elev),
        )
    ]
    if page is not None:
        targets.append(
            (
                output_path(os.fspath(page), "page"),
                partial(render_html, replay, step=step, azim=azim, elev=elev),
            )
        )
    distinct_paths(
        {"trace": path, "picture": targets[0][0], "page": targets[-1][0] if page else None}
    )
    for target, draw in targets:
        try:
            with atomic_path(target) as tmp:
                draw(tmp)
        except OSError as e:
            fail(f"{target}: cannot write: {e.strerror or e}")
        out.print(f"wrote {target}")
