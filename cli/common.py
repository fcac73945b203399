"""What the commands share: the two consoles, error exits, atomic result files."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, NoReturn

import typer
from rich.console import Console

from robomotion_actors.output.files import atomic_path, file_kind
from robomotion_actors.runs.scenario import Scenario, ScenarioError, load_scenario

USAGE = 2  # bad input: a missing or invalid file, a bad option value
FAILED = 1  # the command ran and its answer is "no" (goal missed, illegal trace)

out = Console(highlight=False)
err = Console(stderr=True, highlight=False)


def fail(message: str, code: int = USAGE) -> NoReturn:
    """Print ``robomotion: message`` on stderr (one line, no traceback) and exit."""
    one_line = message.replace("\r", "\\r").replace("\n", "\\n")  # names may hold newlines
    err.print(f"robomotion: {one_line}", markup=False, soft_wrap=True)
    raise typer.Exit(code)


def check_trace_file(path: Path) -> None:
    """Fail (exit 2) unless ``path`` is a readable file."""
    if not path.exists():
        fail(f"{path}: no such trace file")
    if path.is_dir():
        fail(f"{path}: is a directory, not a trace file")
    kind = file_kind(path.stat().st_mode)
    if kind != "a regular file":  # /dev/zero would be read for ever
        fail(f"{path}: is {kind}, not a trace file")
    if not os.access(path, os.R_OK):
        fail(f"{path}: cannot read the trace file (permission denied)")


STDOUT = "-"
"""The output path that means standard output, written straight through."""


def output_path(path: str, what: str, *, stdout: bool = False) -> Path:
    """A path a result may be written to, checked before any work is done: a new or
    regular file (a symbolic link is followed) in a directory that exists or can be
    created and that can be written; ``-`` (standard output) only where ``stdout``.
    Anything else (a device such as /dev/null or /dev/full, a directory, a pipe)
    fails with exit 2: results are renamed into place, which would replace it."""
    if path == STDOUT:
        if not stdout:
            fail(f"{what} -: cannot be written to standard output; give a file path")
        return Path(STDOUT)
    p = Path(path)
    real = Path(os.path.realpath(p))
    try:
        mode = real.stat().st_mode
    except FileNotFoundError:
        mode = None
    except OSError as e:
        fail(f"{what} {path}: {e.strerror or e}")
    if mode is not None and file_kind(mode) != "a regular file":
        hint = " (or - for standard output)" if stdout else ""
        fail(f"{what} {path}: is {file_kind(mode)}, not a regular file; give a file path{hint}")
    try:
        real.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        fail(f"{what} {path}: cannot create its directory: {e.strerror or e}")
    try:  # the same kind of file the result will be renamed from, beside it
        fd, probe = tempfile.mkstemp(dir=real.parent, prefix=f".{real.name}.", suffix=".probe")
        os.close(fd)
        os.remove(probe)
    except OSError as e:
        fail(f"{what} {path}: cannot write in {real.parent}: {e.strerror or e}")
    return real if p.is_symlink() else p


def distinct_paths(paths: dict[str, Path | None]) -> None:
    """Fail (exit 2) if two of the named paths are one file (standard output included)."""
    seen: dict[str, str] = {}
    for what, path in paths.items():
        if path is None:
            continue
        key = STDOUT if os.fspath(path) == STDOUT else os.path.realpath(path)
        if key in seen:
            where = "standard output" if key == STDOUT else os.fspath(path)
            fail(f"the {seen[key]} and the {what} are one path: {where}")
        seen[key] = what


def write_json_atomically(path: Path, obj: Any) -> None:
    """Write ``obj`` as JSON to a temporary file beside ``path``, then rename it into place."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(obj, f, indent=2)
            f.write("\n")


def one_line_json(obj: Any) -> str:
    """``obj`` as a single line of JSON."""
    return json.dumps(obj, separators=(",", ":"))


def scenario_or_default(path: Path | None) -> Scenario:
    """The scenario in the TOML file ``path``, or the default one; bad input is one line
    and exit 2."""
    if path is None:
        return Scenario.default()
    try:
        return load_scenario(path)
    except ScenarioError as e:
        fail(str(e))
