"""The run trace (SPEC 8): JSON Lines, one record per line.

    {"type":"header","format":"robomotion-trace","version":1,"seed":7,"scenario":{...}}
    {"type":"init","modules":[[id,x,y,z,"role"],...]}
    {"type":"step","t":1,"moves":[[id,[x,y,z],[x2,y2,z2],"slide"],[id,[..],[..],"push",pid],...]}
    {"type":"roles","t":1,"changes":[[id,"role"],...]}
    {"type":"end","t":T,"metrics":{...}}

``TraceWriter`` streams the records into a ``.part`` file beside the target and
renames it into place when closed, so a crash never leaves a half trace under the
final name.  ``read_trace`` yields the records back, raising ``TraceError`` with
the line number on anything that is not one JSON object per line.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator, Mapping, Sequence
from types import TracebackType
from typing import Any

FORMAT = "robomotion-trace"
VERSION = 1
MOVE_KINDS = ("slide", "push", "pull", "convex")

_encode = json.JSONEncoder(separators=(",", ":")).encode


class TraceError(Exception):
    """A trace file that cannot be read as a robomotion trace."""


class TraceWriter:
    """Write one trace, atomically.  Use as a context manager, or call ``close``."""

    __slots__ = ("path", "part_path", "_file", "_last_t", "_state")

    def __init__(
        self, path: str | os.PathLike[str], seed: int, scenario: Mapping[str, Any]
    ) -> None:
        self.path = os.fspath(path)
        self.part_path = self.path + ".part"
        self._file = open(self.part_path, "w", encoding="utf-8", newline="\n", buffering=1 << 20)
        self._last_t = 0
        self._state = "header"
        self._write(
            {
                "type": "header",
                "format": FORMAT,
                "version": VERSION,
                "seed": seed,
                "scenario": dict(scenario),
            }
        )

    def _write(self, record: dict[str, Any]) -> None:
        self._file.write(_encode(record))
        self._file.write("\n")

    def _expect(self, *states: str) -> None:
        if self._state not in states:
            raise ValueError(f"trace record out of order: after {self._state!r}")

    def init(self, modules: Sequence[Sequence[Any]]) -> None:
        """The initial modules, each ``(id, x, y, z, role)``."""
        self._expect("header")
        self._write({"type": "init", "modules": [list(m) for m in modules]})
        self._state = "init"

    def step(self, t: int, moves: Sequence[Sequence[Any]]) -> None:
        """The moves of step ``t`` in application order; a step with no move is left out.

        Each move is ``(id, (x, y, z), (x2, y2, z2), kind)``, with the partner's id as a
        fifth element for ``"push"`` and ``"pull"``.
        """
        self._expect("init", "step")
        if t <= self._last_t:
            raise ValueError(f"step {t} written after step {self._last_t}")
        self._last_t = t
        if moves:
            self._write({"type": "step", "t": t, "moves": moves})
            self._state = "step"

    def roles(self, t: int, changes: Sequence[Sequence[Any]]) -> None:
        """Role changes at step ``t``, each ``(id, role)`` (for the viewer)."""
        self._expect("init", "step")
        if changes:
            self._write({"type": "roles", "t": t, "changes": changes})

    def end(self, t: int, metrics: Mapping[str, Any], *, incomplete: bool = False) -> None:
        """The last record: the final step ``T`` and the run's metrics.  A run stopped
        before its end (interrupted) says so: ``"incomplete": true``, with the
        metrics so far."""
        self._expect("init", "step")
        if t < self._last_t:
            raise ValueError(f"end at step {t} before the last step {self._last_t}")
        record: dict[str, Any] = {"type": "end", "t": t}
        if incomplete:
            record["incomplete"] = True
        record["metrics"] = dict(metrics)
        self._write(record)
        self._state = "end"

    def position(self) -> tuple[int, int, str]:
        """Where the trace stands: bytes written (flushed to the ``.part`` file), the
        last step written, and the last record's kind; ``continued`` takes them."""
        self._file.flush()
        return self._file.buffer.tell(), self._last_t, self._state

    @classmethod
    def continued(
        cls,
        path: str | os.PathLike[str],
        prefix: str | os.PathLike[str],
        position: tuple[int, int, str],
    ) -> TraceWriter:
        """A writer that goes on from ``position`` of an earlier trace: the first
        bytes of ``prefix`` (a trace, or a ``.part`` file) up to there, then what
        is written next.  The prefix is copied, or cut in place when it is this
        trace's own ``.part`` file."""
        offset, last_t, state = position
        self = cls.__new__(cls)
        self.path = os.fspath(path)
        self.part_path = self.path + ".part"
        if os.path.exists(self.part_path) and os.path.samefile(prefix, self.part_path):
            with open(self.part_path, "r+b") as f:
                f.truncate(offset)
        else:
            with open(prefix, "rb") as src, open(self.part_path, "wb") as dst:
                left = offset
                while left > 0:
                    chunk = src.read(min(left, 1 << 20))
                    if not chunk:
                        raise ValueError(f"{os.fspath(prefix)}: shorter than {offset} bytes")
                    dst.write(chunk)
                    left -= len(chunk)
        self._file = open(self.part_path, "a", encoding="utf-8", newline="\n", buffering=1 << 20)
        self._last_t = last_t
        self._state = state
        return self

    def close(self) -> None:
        """Flush the trace and move it into place under its final name."""
        if self._file.closed:
            return
        self._file.close()
        os.replace(self.part_path, self.path)

    def abort(self) -> None:
        """Drop the partial trace; nothing appears under the final name."""
        if not self._file.closed:
            self._file.close()
        try:
            os.remove(self.part_path)
        except FileNotFoundError:
            pass

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def trace_hash(path: str | os.PathLike[str]) -> str:
    """The SHA-256 of the trace file's bytes, in hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def numbered_records(path: str | os.PathLike[str]) -> Iterator[tuple[int, dict[str, Any]]]:
    """Yield ``(line number, record)`` for every line of a trace."""
    name = os.fspath(path)
    try:
        f = open(name, encoding="utf-8")
    except OSError as e:
        raise TraceError(f"{name}: cannot open: {e.strerror or e}") from e
    with f:
        try:
            for number, line in enumerate(f, 1):
                try:
                    record = json.loads(line)
                except ValueError as e:
                    raise TraceError(f"{name}:{number}: malformed JSON: {e}") from None
                if not isinstance(record, dict):
                    raise TraceError(f"{name}:{number}: a record must be a JSON object")
                if not isinstance(record.get("type"), str):
                    raise TraceError(f'{name}:{number}: record has no "type"')
                yield number, record
        except UnicodeDecodeError as e:
            raise TraceError(f"{name}: not UTF-8 text: {e}") from None


def read_trace(path: str | os.PathLike[str]) -> Iterator[dict[str, Any]]:
    """Yield the records of a trace in file order."""
    for _, record in numbered_records(path):
        yield record
