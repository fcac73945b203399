"""The run trace (SPEC 8): JSON Lines, one record per line, or its compact binary form.

    {"type":"header","format":"robomotion-trace","version":1,"seed":7,"scenario":{...}}
    {"type":"init","modules":[[id,x,y,z,"role"],...]}
    {"type":"step","t":1,"moves":[[id,[x,y,z],[x2,y2,z2],"slide"],[id,[..],[..],"push",pid],...]}
    {"type":"roles","t":1,"changes":[[id,"role"],...]}
    {"type":"end","t":T,"metrics":{...}}

``TraceWriter`` streams the records into a ``.part`` file beside the target and
renames it into place when closed, so a crash never leaves a half trace under the
final name; it writes only over a regular file (or a new one), and ``-`` means
standard output, written straight through.  A path ending in ``BINARY_SUFFIX``
(``.rmt``) gets the compact binary form (``trace_binary``), which holds the same
records and converts back to the JSON Lines bytes exactly (``convert_trace``).

``read_trace`` is THE reader of trace files, for ``verify``, ``render`` and
anything else: it tells the two forms apart by their first bytes and yields the
same records from both, after checking the grammar below; anything else raises
``TraceError`` with the line (or record) number, whatever the input: malformed,
nested however deep, a line however long (at most ``MAX_LINE`` bytes).

- The first record is the header (``format``, ``version`` 1, an integer ``seed``,
  a ``scenario`` object), the second the init (modules ``[id, x, y, z, role]``
  with ids ``0..n-1``, each in its own cell, ``z >= 0``).
- Then ``step`` records with increasing ``t >= 1`` (each move ``[id, [x,y,z],
  [x,y,z], kind]``, with the partner's id as a fifth field for a push or pull)
  and ``roles`` records (``t`` not before the last step's).  Roles are those of
  ``ROLES``; record types are those of ``RECORD_TYPES``: anything else is an error.
- The last record is the ``end``: ``t`` (not before the last step), a ``metrics``
  object.  A file with no ``end`` record is an error for every reader ("no end
  record").  A run stopped early (interrupted) writes an ``end`` record with
  ``"incomplete": true`` and the metrics so far: ``robomotion trace verify``
  checks everything it has, reports ``"complete": false``, and exits 0 if it is
  legal and consistent.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Iterator, Mapping, Sequence
from types import TracebackType
from typing import IO, Any

from ..physics.lattice import OFFSET
from .files import refuse_special_file
from .trace_binary import MAGIC, BinaryDecoder, BinaryEncoder, BinaryTraceError

FORMAT = "robomotion-trace"
VERSION = 1
MOVE_KINDS = ("slide", "push", "pull", "convex")
RECORD_TYPES = ("header", "init", "step", "roles", "end")
ROLES = ("free", "lmain", "lchild1", "lchild2", "waterflow", "relay", "flood")
"""Role names a trace may hold: Robomotion's, the Waterflow baseline's, the benchmarks'."""
BINARY_SUFFIX = ".rmt"
STDOUT = "-"
MAX_LINE = 1 << 28
"""Bytes in one record (256 MiB: the init record of 128^3 modules takes about 70)."""

_encode = json.JSONEncoder(separators=(",", ":")).encode


class TraceError(Exception):
    """A trace file that cannot be read as a robomotion trace."""


def is_binary_path(path: str | os.PathLike[str]) -> bool:
    """Whether a trace written to ``path`` takes the compact binary form."""
    return os.fspath(path).endswith(BINARY_SUFFIX)


class TraceWriter:
    """Write one trace, atomically.  Use as a context manager, or call ``close``."""

    __slots__ = ("path", "part_path", "_file", "_last_t", "_state", "_binary")

    def __init__(
        self, path: str | os.PathLike[str], seed: int, scenario: Mapping[str, Any]
    ) -> None:
        self.path = os.fspath(path)
        self._binary: BinaryEncoder | None = None
        self._file: IO[Any]
        if self.path == STDOUT:
            self.part_path = None
            self._file = sys.stdout
        else:
            self.path = os.path.realpath(self.path)  # a link: write the file it names
            refuse_special_file(self.path)
            self.part_path = self.path + ".part"
            if is_binary_path(self.path):
                self._binary = BinaryEncoder()
                self._file = open(self.part_path, "wb", buffering=1 << 20)
                self._file.write(self._binary.magic())
            else:
                self._file = open(
                    self.part_path, "w", encoding="utf-8", newline="\n", buffering=1 << 20
                )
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
        if self._binary is not None:
            self._file.write(self._binary.record(record))
            return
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
        """The last record: the final step ``T`` and the run's metrics; ``incomplete``
        for a run stopped before its end (the metrics are those so far)."""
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
        if self.part_path is None:
            raise ValueError("a trace written to standard output cannot be continued")
        self._file.flush()
        raw = self._file if self._binary is not None else self._file.buffer
        return raw.tell(), self._last_t, self._state

    def encoder(self) -> BinaryEncoder | None:
        """The binary form's encoder (it carries state from record to record), which
        ``continued`` needs to go on with a binary trace; ``None`` for JSON Lines."""
        return self._binary

    @classmethod
    def continued(
        cls,
        path: str | os.PathLike[str],
        prefix: str | os.PathLike[str],
        position: tuple[int, int, str],
        encoder: BinaryEncoder | None = None,
    ) -> TraceWriter:
        """A writer that goes on from ``position`` of an earlier trace: the first
        bytes of ``prefix`` (a trace, or a ``.part`` file) up to there, then what
        is written next.  The prefix is copied, or cut in place when it is this
        trace's own ``.part`` file.  A binary trace needs the ``encoder`` it was being
        written with (as saved at ``position``)."""
        offset, last_t, state = position
        if is_binary_path(path) and encoder is None:
            raise ValueError(f"{os.fspath(path)}: a binary trace is continued with its encoder")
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
        if is_binary_path(path):
            self._binary = encoder
            self._file = open(self.part_path, "ab", buffering=1 << 20)
        else:
            self._binary = None
            self._file = open(
                self.part_path, "a", encoding="utf-8", newline="\n", buffering=1 << 20
            )
        self._last_t = last_t
        self._state = state
        return self

    def close(self) -> None:
        """Flush the trace and move it into place under its final name."""
        if self.part_path is None:
            self._file.flush()
            return
        if self._file.closed:
            return
        self._file.close()
        os.replace(self.part_path, self.path)

    def abort(self) -> None:
        """Drop the partial trace; nothing appears under the final name."""
        if self.part_path is None:
            self._file.flush()
            return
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


# -- reading ---------------------------------------------------------------------------------


def _raw_records(path: str | os.PathLike[str]) -> Iterator[tuple[str, dict[str, Any], str | None]]:
    """``(where, record, line)`` for every record of either form, before any grammar
    check; ``line`` is the record's JSON text when the file holds it verbatim."""
    name = os.fspath(path)
    try:
        f = open(name, "rb")
    except OSError as e:
        raise TraceError(f"{name}: cannot open: {e.strerror or e}") from e
    with f:
        try:
            start = f.read(len(MAGIC))
            if start == MAGIC:
                yield from _binary_records(name, f)
            elif start[:8] == MAGIC[:8] or (start and MAGIC.startswith(start)):
                raise TraceError(
                    f"{name}: not a valid binary trace: truncated, or a version this "
                    f"reader does not know"
                )
            else:
                f.seek(0)
                yield from _text_records(name, f)
        except OSError as e:
            raise TraceError(f"{name}: cannot read: {e.strerror or e}") from None
        except MemoryError:
            raise TraceError(f"{name}: too large to read in this machine's memory") from None


def _binary_records(name: str, f: IO[bytes]) -> Iterator[tuple[str, dict[str, Any], str | None]]:
    number = 0
    try:
        for record, line in BinaryDecoder(f, b""):
            number += 1
            yield f"{name}: record {number}", record, line
    except BinaryTraceError as e:
        raise TraceError(f"{name}: record {number + 1}: not a valid binary trace: {e}") from None


def _text_records(name: str, f: IO[bytes]) -> Iterator[tuple[str, dict[str, Any], str | None]]:
    number = 0
    while True:
        raw = f.readline(MAX_LINE + 1)
        if not raw:
            return
        number += 1
        where = f"{name}:{number}"
        if len(raw) > MAX_LINE:
            raise TraceError(f"{where}: a record longer than {MAX_LINE} bytes")
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise TraceError(f"{where}: not UTF-8 text: {e}") from None
        text = line[:-1] if line.endswith("\n") else line
        try:
            record = json.loads(text, parse_constant=_no_constant)
        except RecursionError:
            raise TraceError(f"{where}: malformed JSON: nested too deeply") from None
        except ValueError as e:
            raise TraceError(f"{where}: malformed JSON: {str(e)[:200]}") from None
        if not isinstance(record, dict):
            raise TraceError(f"{where}: a record must be a JSON object")
        yield where, record, text


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def numbered_records(path: str | os.PathLike[str]) -> Iterator[tuple[str, dict[str, Any]]]:
    """Yield ``(where, record)`` for every record of a trace, grammar checked; ``where``
    is ``path:line`` (or ``path: record N`` in the binary form), for messages."""
    for where, record, _ in _checked(_raw_records(path), os.fspath(path)):
        yield where, record


def read_trace(path: str | os.PathLike[str]) -> Iterator[dict[str, Any]]:
    """Yield the records of a trace in file order, grammar checked (``TraceError``)."""
    for _, record in numbered_records(path):
        yield record


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


REACH = OFFSET - 2
"""How far from the origin a recorded cell may lie, along each axis: inside the
lattice's packed coordinates with room for a pushed module's step beyond."""


def _cell(v: Any, where: str) -> None:
    if not isinstance(v, list) or len(v) != 3 or not all(_is_int(a) for a in v):
        raise TraceError(f"{where}: {_show(v)} is not a cell [x, y, z]")
    if not all(-REACH <= a <= REACH for a in v):
        raise TraceError(
            f"{where}: cell {_show(v)} is outside the lattice (|x|, |y|, |z| <= {REACH})"
        )


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def _checked(
    records: Iterator[tuple[str, dict[str, Any], str | None]], name: str
) -> Iterator[tuple[str, dict[str, Any], str | None]]:
    """The grammar of the module docstring, the same for every reader."""
    state = "header"
    n = 0
    last_t = 0
    for where, record, line in records:
        kind = record.get("type")
        if not isinstance(kind, str):
            raise TraceError(f'{where}: record has no "type"')
        if kind not in RECORD_TYPES:
            raise TraceError(f"{where}: unknown record type {_show(kind)}")
        if state == "end":
            raise TraceError(f"{where}: a {kind!r} record after the end record")
        if state == "header":
            if kind != "header" or record.get("format") != FORMAT:
                raise TraceError(f"{where}: the first record must be a {FORMAT} header")
            if record.get("version") != VERSION:
                version = _show(record.get("version"))
                raise TraceError(f"{where}: trace version {version}, not {VERSION}")
            if not _is_int(record.get("seed")) or not isinstance(record.get("scenario"), dict):
                raise TraceError(f"{where}: the header needs an integer seed and a scenario object")
            state = "init"
        elif state == "init":
            if kind != "init":
                raise TraceError(f"{where}: the second record must be the init record")
            n = _check_init(record, where)
            state = "body"
        elif kind in ("header", "init"):
            raise TraceError(f"{where}: a second {kind!r} record")
        elif kind == "step":
            t = record.get("t")
            if not _is_int(t) or t <= last_t:
                raise TraceError(f"{where}: step t={_show(t)} does not follow step {last_t}")
            moves = record.get("moves")
            if not isinstance(moves, list):
                raise TraceError(f"{where}: a step record needs a list of moves")
            for move in moves:
                _check_move(move, where, n)
            last_t = t
        elif kind == "roles":
            t = record.get("t")
            changes = record.get("changes")
            if not _is_int(t) or not isinstance(changes, list):
                raise TraceError(f"{where}: a roles record needs an integer t and a changes list")
            if t < last_t:
                raise TraceError(f"{where}: a roles record for step {t} after step {last_t}")
            for change in changes:
                if (
                    not isinstance(change, list)
                    or len(change) != 2
                    or not _is_int(change[0])
                    or not 0 <= change[0] < n
                    or not isinstance(change[1], str)
                ):
                    raise TraceError(
                        f"{where}: a role change must be [id, role], got {_show(change)}"
                    )
                if change[1] not in ROLES:
                    raise TraceError(f"{where}: unknown role {_show(change[1])}")
        else:  # end
            t = record.get("t")
            if not _is_int(t) or t < last_t:
                raise TraceError(f"{where}: end t={_show(t)} is before the last step {last_t}")
            if not isinstance(record.get("metrics"), dict):
                raise TraceError(f"{where}: the end record has no metrics object")
            if "incomplete" in record and not isinstance(record["incomplete"], bool):
                raise TraceError(f"{where}: the end record's incomplete must be true or false")
            state = "end"
        yield where, record, line
    if state == "header":
        raise TraceError(f"{name}: empty file, not a trace")
    if state == "init":
        raise TraceError(f"{name}: the trace ends after its header (no init record)")
    if state != "end":
        raise TraceError(f"{name}: no end record (a truncated trace?)")


def _check_init(record: dict[str, Any], where: str) -> int:
    modules = record.get("modules")
    if not isinstance(modules, list) or not modules:
        raise TraceError(f"{where}: init needs a non-empty list of modules")
    n = len(modules)
    seen = [False] * n
    taken: dict[tuple[int, int, int], int] = {}
    for entry in modules:
        if (
            not isinstance(entry, list)
            or len(entry) != 5
            or not all(_is_int(a) for a in entry[:4])
            or not isinstance(entry[4], str)
        ):
            raise TraceError(f"{where}: init module {_show(entry)} is not [id, x, y, z, role]")
        mid, x, y, z, role = entry
        _cell(entry[1:4], where)
        if not 0 <= mid < n or seen[mid]:
            raise TraceError(f"{where}: module ids must be 0..{n - 1}, each once (got {mid})")
        seen[mid] = True
        if z < 0:
            raise TraceError(f"{where}: module {mid} starts below the ground at {[x, y, z]}")
        if (x, y, z) in taken:
            raise TraceError(f"{where}: modules {taken[(x, y, z)]} and {mid} share {[x, y, z]}")
        if role not in ROLES:
            raise TraceError(f"{where}: unknown role {_show(role)} of module {mid}")
        taken[(x, y, z)] = mid
    return n


def _check_move(move: Any, where: str, n: int) -> None:
    if not isinstance(move, list) or len(move) < 4:
        raise TraceError(f"{where}: a move must be [id, [x,y,z], [x,y,z], kind(, partner)]")
    mid, src, dest, kind = move[:4]
    if kind not in MOVE_KINDS:
        raise TraceError(f"{where}: unknown move kind {_show(kind)}")
    carry = kind in ("push", "pull")
    if carry and len(move) != 5:
        raise TraceError(f"{where}: a {kind} needs the partner's module id as a fifth field")
    if len(move) != (5 if carry else 4):
        raise TraceError(f"{where}: a {kind} move has 4 fields, not {len(move)}")
    if not _is_int(mid) or not 0 <= mid < n:
        raise TraceError(f"{where}: {_show(mid)} is not a module id")
    if carry and (not _is_int(move[4]) or not 0 <= move[4] < n):
        raise TraceError(f"{where}: {_show(move[4])} is not a module id")
    _cell(src, where)
    _cell(dest, where)


# -- converting ------------------------------------------------------------------------------


def convert_trace(
    src: str | os.PathLike[str], dest: str | os.PathLike[str], *, binary: bool | None = None
) -> int:
    """Write the trace ``src`` to ``dest`` in the other form (or the form ``binary``
    says), atomically; a JSON Lines trace comes back from the binary one byte for
    byte.  Returns the number of records."""
    dest_name = os.path.realpath(os.fspath(dest))
    refuse_special_file(dest_name)
    if binary is None:
        binary = is_binary_path(dest_name)
    part = dest_name + ".part"
    count = 0
    try:
        with open(part, "wb", buffering=1 << 20) as out:
            encoder = BinaryEncoder() if binary else None
            if encoder is not None:
                out.write(encoder.magic())
            for _, record, line in _checked(_raw_records(src), os.fspath(src)):
                if encoder is not None:
                    out.write(encoder.record(record, line))
                else:
                    out.write((line if line is not None else _encode(record)).encode("utf-8"))
                    out.write(b"\n")
                count += 1
        os.replace(part, dest_name)
    except BaseException:
        try:
            os.remove(part)
        except FileNotFoundError:
            pass
        raise
    return count
