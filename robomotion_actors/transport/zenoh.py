"""The Zenoh fabric: sessions, sealed frames, and the transport of an actor host.

Everything a multi-host run sends travels as one *frame* per Zenoh put, on the key
``robomotion/<run>/<process>`` of the process it is meant for (one subscriber per
process, routing to actors inside Python):

    frame = MAC (16 bytes) + msgpack [run, sender, kind, seq, payload]

The MAC is a keyed BLAKE2b of the rest under the run's secret key, so a frame
that was forged (or sealed under another key), one sealed for another run, one
replayed (its ``seq`` not above the last one seen from that sender) or one that
is not well formed is dropped and counted, never acted on.  Actor messages go
in ``MAIL`` frames whose payload holds one ``protocols.codec.encode_batch``
frame, many actor messages per put.

Sessions are opened with multicast scouting off, ``scouting/delay`` 0, on the
endpoints given (loopback by default), and publishers that block rather than
drop under congestion, with reliable delivery: any loss is the seeded fault
policy's, never the network's.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
from pathlib import Path
from typing import Any

import msgpack

from .mail import HostTransport as HostTransport  # compiled with the mail
from .mail import Letter, MailError
from .mail import pack_mail as pack_mail  # the services' door to mail
from .mail import unpack_mail as _unpack_mail

KEY_ENV = "ROBOMOTION_ZENOH_KEY"  # the run's secret key (hex), never logged
MAC_BYTES = 16
PREFIX = "robomotion"

# Frame kinds.
HELLO, SETUP, READY, GO, REQ, MAIL, COUNTS, STOP, FINAL, BYE, ASK, ANSWER, CONTROL = range(1, 14)
KIND_NAMES = {
    HELLO: "hello", SETUP: "setup", READY: "ready", GO: "go", REQ: "requests", MAIL: "mail",
    COUNTS: "counters", STOP: "stop", FINAL: "final", BYE: "bye", ASK: "ask", ANSWER: "answer",
    CONTROL: "control",
}  # fmt: skip


class FabricError(RuntimeError):
    """The fabric failed: a process died, did not join in time, or a session
    could not be opened.  The message is one line that names what failed."""


class FrameError(ValueError):
    """A frame was dropped; ``reason`` is one of ``REJECTED``."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


REJECTED = ("malformed", "forged", "foreign", "replayed")


# -- the run's key ---------------------------------------------------------------------------------


def read_key(key_file: str | None = None) -> bytes:
    """The run's secret key: from ``key_file`` if given, else the environment
    variable ``ROBOMOTION_ZENOH_KEY`` (hex).  :class:`FabricError` if neither."""
    if key_file:
        try:
            raw = Path(key_file).read_bytes().strip()
        except OSError as e:
            raise FabricError(f"key file {key_file}: {e.strerror or e}") from None
        if not raw:
            raise FabricError(f"key file {key_file}: is empty")
        return hashlib.sha256(raw).digest()
    text = os.environ.get(KEY_ENV, "").strip()
    if not text:
        raise FabricError(f"no run key: set {KEY_ENV} (hex) or give a key file")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise FabricError(f"{KEY_ENV} must be hex digits") from None
    if len(key) < 16:
        raise FabricError(f"{KEY_ENV} must hold at least 16 bytes (32 hex digits)")
    return key


# -- frames ----------------------------------------------------------------------------------------


class Sealer:
    """Seals the frames one process sends, and opens (checks) the ones it gets.

    ``seq`` grows with every frame a process sends, to whichever destination, so
    a receiver only ever accepts a higher ``seq`` from a sender than the last one;
    what it drops it counts in ``rejected``."""

    __slots__ = ("key", "run", "name", "seq", "last", "rejected")

    def __init__(self, key: bytes, run: str, name: str) -> None:
        self.key = key
        self.run = run
        self.name = name
        self.seq = 0
        self.last: dict[str, int] = {}
        self.rejected = dict.fromkeys(REJECTED, 0)

    def _mac(self, body: bytes) -> bytes:
        return hashlib.blake2b(body, key=self.key, digest_size=MAC_BYTES).digest()

    def seal(self, kind: int, payload: Any) -> bytes:
        self.seq += 1
        body = msgpack.packb((self.run, self.name, kind, self.seq, payload))
        return self._mac(body) + body

    def open(self, data: bytes) -> tuple[str, int, Any]:
        """``(sender, kind, payload)`` of a frame; :class:`FrameError` (counted) if
        it must be dropped."""
        try:
            return self._open(data)
        except FrameError as e:
            self.rejected[e.reason] += 1
            raise

    def _open(self, data: bytes) -> tuple[str, int, Any]:
        if len(data) <= MAC_BYTES:
            raise FrameError("malformed", f"{len(data)} bytes is too short for a frame")
        mac, body = data[:MAC_BYTES], data[MAC_BYTES:]
        if not hmac.compare_digest(mac, self._mac(body)):
            raise FrameError("forged", "the MAC does not match the run's key")
        try:
            frame = msgpack.unpackb(body, use_list=False, raw=False, strict_map_key=False)
        except Exception as e:  # msgpack raises several unrelated types
            raise FrameError("malformed", f"not msgpack: {type(e).__name__}") from None
        if type(frame) is not tuple or len(frame) != 5:
            raise FrameError("malformed", "a frame is [run, sender, kind, seq, payload]")
        run, sender, kind, seq, payload = frame
        if type(run) is not str or type(sender) is not str:
            raise FrameError("malformed", "run and sender must be strings")
        if type(kind) is not int or kind not in KIND_NAMES or type(seq) is not int:
            raise FrameError("malformed", f"unknown frame kind {kind!r}")
        if run != self.run:
            raise FrameError("foreign", f"sealed for run {run[:40]!r}")
        if seq <= self.last.get(sender, 0):
            raise FrameError("replayed", f"seq {seq} from {sender[:40]} was seen already")
        self.last[sender] = seq
        return sender, kind, payload


# -- mail: actor messages between hosts ------------------------------------------------------------


def unpack_mail(payload: Any, n_modules: int) -> list[Letter]:
    """The letters of a ``MAIL`` payload (:mod:`.mail`); :class:`FrameError` if malformed."""
    try:
        return _unpack_mail(payload, n_modules)
    except MailError as e:
        raise FrameError("malformed", str(e)) from None


# -- sessions --------------------------------------------------------------------------------------


def session_config(
    *,
    mode: str = "peer",
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    config_file: str | None = None,
) -> Any:
    """A Zenoh configuration: the JSON5 file if given (TLS, say), then mode and
    endpoints, multicast scouting off and ``scouting/delay`` 0."""
    import zenoh

    if config_file:
        try:
            conf = zenoh.Config.from_file(config_file)
        except Exception as e:  # zenoh raises ZError with the parser's message
            raise FabricError(f"zenoh config {config_file}: {e}") from None
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/delay", "0")
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if connect is not None:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    # A process started before the one it connects to retries soon (Zenoh's
    # default first retry after 1 s, then 2 s, would be most of a short run).
    if mode == "client":  # a client started before its router waits for it (10 s), as peers do
        conf.insert_json5("connect/timeout_ms", "10000")
    conf.insert_json5(
        "connect/retry",
        '{"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 1.5}',
    )
    return conf


def open_session(conf: Any) -> Any:
    """Open a session, or :class:`FabricError` with Zenoh's reason."""
    import zenoh

    try:
        return zenoh.open(conf)
    except Exception as e:
        raise FabricError(f"cannot open a zenoh session: {e}") from None


def key(run: str, name: str) -> str:
    """The key expression of process ``name``'s inbox in run ``run``."""
    return f"{PREFIX}/{run}/{name}"


def alive_key(run: str, name: str = "*") -> str:
    """The liveliness key of process ``name`` (``*``: all of them) in run ``run``."""
    return f"{PREFIX}/{run}/alive/{name}"
