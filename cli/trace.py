"""``robomotion trace``: commands on trace files (SPEC 8)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.trace import BINARY_SUFFIX, TraceError, convert_trace

from .common import FAILED, check_trace_file, distinct_paths, fail, one_line_json, out, output_path

app = typer.Typer(help="Commands on trace files.", no_args_is_help=True)


@app.command()
def verify(
    path: Annotated[
        Path, typer.Argument(help="A trace (JSON Lines or binary) written by robomotion run.")
    ],
) -> None:
    """Replay a trace against the move rules and the invariants; print the JSON summary.

    Every figure the end record states is recomputed from the moves. Exit 0 if every
    move is legal, no invariant fails (a baseline's violations need only be counted
    right) and the end metrics match the replay, also for a run stopped early
    ("complete": false); 1 if not, or if the file is not a well-formed trace; 2 if
    it cannot be read.
    """
    check_trace_file(path)
    try:
        summary = verify_trace(path)
    except TraceError as e:
        fail(f"not a valid trace: {e}", FAILED)
    except OSError as e:
        fail(f"{path}: cannot read: {e.strerror or e}")
    except MemoryError:
        fail(f"not a valid trace: {path}: too large to replay in this machine's memory", FAILED)
    typer.echo(one_line_json(summary))
    if not summary["ok"]:
        raise typer.Exit(FAILED)


@app.command()
def convert(
    path: Annotated[Path, typer.Argument(help="A trace, JSON Lines or binary.")],
    dest: Annotated[
        Path,
        typer.Argument(help=f"Where to write it: binary if the name ends in {BINARY_SUFFIX}."),
    ],
) -> None:
    """Write a trace in the other form: binary to JSON Lines (byte for byte the trace
    the run would have written as JSON Lines), or JSON Lines to the compact binary.

    Exit 0 when written; 1 if the input is not a well-formed trace; 2 if a path is bad.
    """
    check_trace_file(path)
    target = output_path(os.fspath(dest), "converted trace")
    distinct_paths({"input trace": path, "converted trace": target})
    try:
        records = convert_trace(path, target)
    except TraceError as e:
        fail(f"not a valid trace: {e}", FAILED)
    except OSError as e:
        fail(f"{e.filename or dest}: cannot write: {e.strerror or e}")
    except MemoryError:
        fail(f"not a valid trace: {path}: too large for this machine's memory", FAILED)
    out.print(f"wrote {target} ({records} records, {target.stat().st_size} bytes)")
