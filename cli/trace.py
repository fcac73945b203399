"""``robomotion trace``: commands on trace files (SPEC 8)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.trace import TraceError

from .common import FAILED, check_trace_file, fail, one_line_json

app = typer.Typer(help="Commands on trace files.", no_args_is_help=True)


@app.command()
def verify(
    path: Annotated[Path, typer.Argument(help="A trace (JSON Lines) written by robomotion run.")],
) -> None:
    """Replay a trace against the move rules and the invariants; print the JSON summary.

    Exit 0 if every move is legal, no invariant fails and the end metrics match the
    replay; 1 if not (or if the file is not a well-formed trace); 2 if it cannot be read.
    """
    check_trace_file(path)
    try:
        summary = verify_trace(path)
    except TraceError as e:
        fail(f"not a valid trace: {e}", FAILED)
    except OSError as e:
        fail(f"{path}: cannot read: {e.strerror or e}")
    typer.echo(one_line_json(summary))
    if not summary["ok"]:
        raise typer.Exit(FAILED)
