"""What the commands share: the two consoles, error exits, atomic result files."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, NoReturn

import typer
from rich.console import Console

from robomotion_actors.output.files import atomic_path

USAGE = 2  # bad input: a missing or invalid file, a bad option value
FAILED = 1  # the command ran and its answer is "no" (goal missed, illegal trace)

out = Console(highlight=False)
err = Console(stderr=True, highlight=False)


def fail(message: str, code: int = USAGE) -> NoReturn:
    """Print ``robomotion: message`` on stderr (one line, no traceback) and exit."""
    err.print(f"robomotion: {message}", markup=False, soft_wrap=True)
    raise typer.Exit(code)


def check_trace_file(path: Path) -> None:
    """Fail (exit 2) unless ``path`` is a readable file."""
    if not path.exists():
        fail(f"{path}: no such trace file")
    if path.is_dir():
        fail(f"{path}: is a directory, not a trace file")
    if not os.access(path, os.R_OK):
        fail(f"{path}: cannot read the trace file (permission denied)")


def output_path(path: str, what: str) -> Path:
    """A path a result may be written to; its directory is created if missing."""
    p = Path(path)
    if p.is_dir():
        fail(f"{what} {path}: is a directory")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        fail(f"{what} {path}: cannot create its directory: {e.strerror or e}")
    return p


def write_json_atomically(path: Path, obj: Any) -> None:
    """Write ``obj`` as JSON to a temporary file beside ``path``, then rename it into place."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(obj, f, indent=2)
            f.write("\n")


def one_line_json(obj: Any) -> str:
    """``obj`` as a single line of JSON."""
    return json.dumps(obj, separators=(",", ":"))
