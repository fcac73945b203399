"""The compact binary form of a trace (SPEC 8 allows one for large runs).

It holds the same records as the JSON Lines form and converts back to it byte for
byte.  A file is the magic ``MAGIC`` and then one record after another, each a tag
byte and its payload; integers are LEB128 varints (``z`` for zigzag-signed):

    HEADER, END, RAW   varint length, then the record's JSON line (UTF-8, no newline)
    INIT               varint n, then per module: z id, z x, z y, z z, role
    STEP               z (t - previous t), varint count, then count moves
    ROLES              z (t - previous t), varint count, then count times: z id, role

A move is an opcode byte, ``kind * 64 + SRC_GIVEN? + direction``: ``direction`` is
the displacement's index in ``DIRECTIONS`` (the six unit steps, then the twelve
convex diagonals) or ``EXPLICIT`` (three z follow the id).  Then z id, the source
cell as three z only when ``SRC_GIVEN`` is set (else it is where the module stands
after the moves so far, as both sides track it: the mover goes to its target, the
partner of a push or pull by the same displacement), and z partner for a push or
pull.  A role is a varint index into the role names met so far; the next free
index is followed by a new name (varint length, UTF-8) that joins the table.

Every record that does not fit these shapes exactly (a field of another type, an
unknown move kind, a module id the init does not know, a line written in another
layout) is kept verbatim as ``RAW``, so nothing is lost and the conversion to JSON
Lines gives back the very bytes of the JSON Lines trace.

This module knows bytes, not rules: it neither checks nor applies SPEC 2.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import IO, Any

MAGIC = b"\x89RMTRACE\r\n\x1a\n\x01"
"""The first bytes of a binary trace: a PNG-style guard, the name, the version 1."""

HEADER, INIT, STEP, ROLES, END, RAW = range(1, 7)
TAGS = {"header": HEADER, "init": INIT, "step": STEP, "roles": ROLES, "end": END}

KINDS = ("slide", "push", "pull", "convex")
_KIND_INDEX = {k: i for i, k in enumerate(KINDS)}
_UNITS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
DIRECTIONS: tuple[tuple[int, int, int], ...] = _UNITS + tuple(
    (a[0] + b[0], a[1] + b[1], a[2] + b[2])
    for i, a in enumerate(_UNITS)
    for b in _UNITS[i + 1 :]
    if a[0] * b[0] + a[1] * b[1] + a[2] * b[2] == 0 and a != tuple(-v for v in b)
)
_DIRECTION_INDEX = {d: i for i, d in enumerate(DIRECTIONS)}
EXPLICIT = 31
SRC_GIVEN = 32
MAX_VARINT_BYTES = 10  # 64-bit values; anything longer is corrupt

_encode = json.JSONEncoder(separators=(",", ":")).encode


class BinaryTraceError(ValueError):
    """The bytes are not a binary trace (the reader adds where)."""


def _varint(out: bytearray, v: int) -> None:
    while v > 0x7F:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)


def _zigzag(out: bytearray, v: int) -> None:
    _varint(out, (v << 1) if v >= 0 else ((-v) << 1) - 1)


def _plain_int(v: Any) -> bool:
    return type(v) is int and -(1 << 62) <= v < (1 << 62)


def _seq(v: Any) -> bool:
    return type(v) is list or type(v) is tuple  # a writer's tuples encode as JSON arrays


def _cell(v: Any) -> bool:
    return _seq(v) and len(v) == 3 and all(_plain_int(a) for a in v)


class BinaryEncoder:
    """Turns records (as dicts, in trace order) into the binary form's bytes."""

    __slots__ = ("_pos", "_roles", "_last_t")

    def __init__(self) -> None:
        self._pos: list[list[int]] | None = None  # tracked cells, when init ids are 0..n-1
        self._roles: dict[str, int] = {}
        self._last_t = 0

    def magic(self) -> bytes:
        return MAGIC

    def record(self, record: dict[str, Any], line: str | None = None) -> bytes:
        """The bytes of one record; ``line`` is its JSON text if it was read from a file
        (kept verbatim unless the compact form gives back exactly that text)."""
        text = _encode(record) if line is None else line
        out = bytearray()
        kind = record.get("type")
        tag = TAGS.get(kind) if isinstance(kind, str) else None
        if tag in (INIT, STEP, ROLES) and (line is None or text == _encode(record)):
            body = self._compact(tag, record)
            if body is not None:
                out.append(tag)
                out += body
                return bytes(out)
        data = text.encode("utf-8")
        out.append(tag if tag in (HEADER, END) else RAW)
        _varint(out, len(data))
        out += data
        return bytes(out)

    def _compact(self, tag: int, record: dict[str, Any]) -> bytearray | None:
        if tag == INIT:
            return self._init(record)
        if tag == STEP:
            return self._step(record)
        return self._role_changes(record)

    def _role(self, out: bytearray, name: str) -> None:
        index = self._roles.get(name)
        if index is None:
            index = self._roles[name] = len(self._roles)
            _varint(out, index)
            data = name.encode("utf-8")
            _varint(out, len(data))
            out += data
        else:
            _varint(out, index)

    def _init(self, record: dict[str, Any]) -> bytearray | None:
        modules = record.get("modules")
        if list(record) != ["type", "modules"] or not _seq(modules):
            return None
        for m in modules:
            if not _seq(m) or len(m) != 5 or type(m[4]) is not str:
                return None
            if not all(_plain_int(v) for v in m[:4]):
                return None
        out = bytearray()
        _varint(out, len(modules))
        ordered = True
        for i, (mid, x, y, z, role) in enumerate(modules):
            ordered = ordered and mid == i
            _zigzag(out, mid)
            _zigzag(out, x)
            _zigzag(out, y)
            _zigzag(out, z)
            self._role(out, role)
        self._pos = [[m[1], m[2], m[3]] for m in modules] if ordered else None
        return out

    def _t(self, record: dict[str, Any], keys: list[str]) -> int | None:
        t = record.get("t")
        if list(record) != keys or not _plain_int(t):
            return None
        return t

    def _step(self, record: dict[str, Any]) -> bytearray | None:
        t = self._t(record, ["type", "t", "moves"])
        moves = record.get("moves")
        if t is None or not _seq(moves):
            return None
        pos = self._pos
        n = len(pos) if pos is not None else 0
        # Check every move first, so a RAW step leaves the tracked cells untouched.
        for mv in moves:
            if not _seq(mv) or len(mv) not in (4, 5):
                return None
            mid, src, dst, kind = mv[:4]
            k = _KIND_INDEX.get(kind) if type(kind) is str else None
            if k is None or not _plain_int(mid) or not _cell(src) or not _cell(dst):
                return None
            if (len(mv) == 5) != (k in (1, 2)):
                return None
            if len(mv) == 5 and not _plain_int(mv[4]):
                return None
        out = bytearray()
        _zigzag(out, t - self._last_t)
        _varint(out, len(moves))
        for mv in moves:
            mid, src, dst, kind = mv[:4]
            d = (dst[0] - src[0], dst[1] - src[1], dst[2] - src[2])
            direction = _DIRECTION_INDEX.get(d, EXPLICIT)
            tracked = pos is not None and 0 <= mid < n and pos[mid] == list(src)
            op = _KIND_INDEX[kind] * 64 + direction + (0 if tracked else SRC_GIVEN)
            out.append(op)
            _zigzag(out, mid)
            if not tracked:
                _zigzag(out, src[0])
                _zigzag(out, src[1])
                _zigzag(out, src[2])
            if direction == EXPLICIT:
                _zigzag(out, d[0])
                _zigzag(out, d[1])
                _zigzag(out, d[2])
            if len(mv) == 5:
                _zigzag(out, mv[4])
            if pos is not None:
                _track(pos, mid, dst, mv[4] if len(mv) == 5 else None, d)
        self._last_t = t
        return out

    def _role_changes(self, record: dict[str, Any]) -> bytearray | None:
        t = self._t(record, ["type", "t", "changes"])
        changes = record.get("changes")
        if t is None or not _seq(changes):
            return None
        for c in changes:
            if not _seq(c) or len(c) != 2 or not _plain_int(c[0]) or type(c[1]) is not str:
                return None
        out = bytearray()
        _zigzag(out, t - self._last_t)
        _varint(out, len(changes))
        for mid, role in changes:
            _zigzag(out, mid)
            self._role(out, role)
        return out


def _track(
    pos: list[list[int]], mid: int, dst: list[int], partner: int | None, d: tuple[int, int, int]
) -> None:
    """Where the modules stand after a move, as both the encoder and the decoder see it."""
    n = len(pos)
    if 0 <= mid < n:
        pos[mid] = list(dst)
    if partner is not None and 0 <= partner < n and partner != mid:
        p = pos[partner]
        pos[partner] = [p[0] + d[0], p[1] + d[1], p[2] + d[2]]


class _Bytes:
    """A forward-only reader over a binary file, refilled in large chunks."""

    __slots__ = ("f", "buf", "i", "consumed")

    def __init__(self, f: IO[bytes], start: bytes) -> None:
        self.f = f
        self.buf = start
        self.i = 0
        self.consumed = 0

    def _fill(self, k: int) -> None:
        rest = self.buf[self.i :]
        chunk = self.f.read(max(k - len(rest), 1 << 20))
        self.consumed += self.i
        self.buf = rest + chunk
        self.i = 0
        if len(self.buf) < k:
            raise BinaryTraceError("truncated: the file ends inside a record")

    def at_end(self) -> bool:
        if self.i < len(self.buf):
            return False
        self.consumed += self.i
        self.buf = self.f.read(1 << 20)
        self.i = 0
        return not self.buf

    def byte(self) -> int:
        if self.i >= len(self.buf):
            self._fill(1)
        b = self.buf[self.i]
        self.i += 1
        return b

    def take(self, k: int) -> bytes:
        if self.i + k > len(self.buf):
            self._fill(k)
        data = self.buf[self.i : self.i + k]
        self.i += k
        return data

    def varint(self) -> int:
        buf, i = self.buf, self.i
        if i < len(buf) and buf[i] < 0x80:  # the common one-byte case
            self.i = i + 1
            return buf[i]
        v = shift = 0
        for _ in range(MAX_VARINT_BYTES):
            b = self.byte()
            v |= (b & 0x7F) << shift
            if b < 0x80:
                return v
            shift += 7
        raise BinaryTraceError("corrupt: an integer longer than 64 bits")

    def zigzag(self) -> int:
        v = self.varint()
        return (v >> 1) if not v & 1 else -((v + 1) >> 1)


MAX_TEXT = 1 << 28  # bytes of one JSON record in the binary form (as for a JSON Lines line)


class BinaryDecoder:
    """Yields ``(record, line)`` from a binary trace: the record as a dict and, for a
    record kept verbatim, its JSON text (``None`` when the compact form rebuilt it)."""

    def __init__(self, f: IO[bytes], start: bytes) -> None:
        self.src = _Bytes(f, start)
        self.roles: list[str] = []
        self.pos: list[list[int]] | None = None
        self.last_t = 0

    def __iter__(self) -> Iterator[tuple[dict[str, Any], str | None]]:
        src = self.src
        while not src.at_end():
            tag = src.byte()
            if tag in (HEADER, END, RAW):
                yield self._text(tag)
            elif tag == INIT:
                yield self._init(), None
            elif tag == STEP:
                yield self._step(), None
            elif tag == ROLES:
                yield self._role_changes(), None
            else:
                raise BinaryTraceError(f"corrupt: unknown record tag {tag}")

    def _text(self, tag: int) -> tuple[dict[str, Any], str]:
        k = self.src.varint()
        if k > MAX_TEXT:
            raise BinaryTraceError(f"a record of {k} bytes, more than the {MAX_TEXT} allowed")
        try:
            line = self.src.take(k).decode("utf-8")
            record = json.loads(line, parse_constant=_no_constant)
        except (ValueError, RecursionError) as e:
            raise BinaryTraceError(f"corrupt record text: {str(e)[:200]}") from None
        if not isinstance(record, dict):
            raise BinaryTraceError("corrupt record text: not a JSON object")
        wanted = {HEADER: "header", END: "end"}.get(tag)
        if wanted is not None and record.get("type") != wanted:
            raise BinaryTraceError(f"corrupt: a {wanted} record of type {record.get('type')!r}")
        return record, line

    def _role(self) -> str:
        index = self.src.varint()
        if index < len(self.roles):
            return self.roles[index]
        if index > len(self.roles):
            raise BinaryTraceError(f"corrupt: role index {index} before it is named")
        k = self.src.varint()
        if k > 1000:
            raise BinaryTraceError(f"corrupt: a role name of {k} bytes")
        try:
            name = self.src.take(k).decode("utf-8")
        except UnicodeDecodeError:
            raise BinaryTraceError("corrupt: a role name that is not UTF-8") from None
        self.roles.append(name)
        return name

    def _init(self) -> dict[str, Any]:
        src = self.src
        n = src.varint()
        modules = []
        ordered = True
        for i in range(n):
            mid, x, y, z = src.zigzag(), src.zigzag(), src.zigzag(), src.zigzag()
            modules.append([mid, x, y, z, self._role()])
            ordered = ordered and mid == i
        self.pos = [[m[1], m[2], m[3]] for m in modules] if ordered else None
        return {"type": "init", "modules": modules}

    def _step(self) -> dict[str, Any]:
        src = self.src
        t = self.last_t + src.zigzag()
        count = src.varint()
        pos = self.pos
        n = len(pos) if pos is not None else 0
        moves: list[list[Any]] = []
        for _ in range(count):
            op = src.byte()
            k, given, direction = op >> 6, op & SRC_GIVEN, op & 31
            mid = src.zigzag()
            if given:
                cell = [src.zigzag(), src.zigzag(), src.zigzag()]
            elif pos is not None and 0 <= mid < n:
                cell = list(pos[mid])
            else:
                raise BinaryTraceError(f"corrupt: module {mid} has no known cell to move from")
            if direction == EXPLICIT:
                d = (src.zigzag(), src.zigzag(), src.zigzag())
            elif direction < len(DIRECTIONS):
                d = DIRECTIONS[direction]
            else:
                raise BinaryTraceError(f"corrupt: unknown move direction {direction}")
            dst = [cell[0] + d[0], cell[1] + d[1], cell[2] + d[2]]
            kind = KINDS[k]
            if k in (1, 2):
                partner = src.zigzag()
                moves.append([mid, cell, dst, kind, partner])
            else:
                partner = None
                moves.append([mid, cell, dst, kind])
            if pos is not None:
                _track(pos, mid, dst, partner, d)
        self.last_t = t
        return {"type": "step", "t": t, "moves": moves}

    def _role_changes(self) -> dict[str, Any]:
        src = self.src
        t = self.last_t + src.zigzag()
        count = src.varint()
        changes = [[src.zigzag(), self._role()] for _ in range(count)]
        return {"type": "roles", "t": t, "changes": changes}


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")
