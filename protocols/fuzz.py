"""Hostile frames for fuzzing whatever receives bytes from the wire (the codec, the
:class:`~protocols.ingress.Ingress`, every transport), drawn from a seeded
``random.Random`` so a failure replays from its seed.

    rng = random.Random(7)
    for case in hostile_frames(rng, 1000, n_modules=64):
        transport_under_test.receive(case.frame)       # must drop and count, never raise
        # case.kind says what was done to the frame; case.expect which count it lands in

Each case is a :class:`Case` ``(kind, frame, batch, expect, dest)``: ``batch`` tells
a batch frame from a one-envelope frame (sent to module ``dest``), and ``expect``
names the ingress count the frame must land in (``"messages"`` for a good one,
``None`` when a mutation may or may not have kept it well formed, such as a flipped
bit).  Any transport can use
these with its own frames by passing ``good`` (well-formed frames to mutate).
"""

from __future__ import annotations

import random
from collections.abc import Iterator, Sequence
from typing import NamedTuple

import msgpack

from .codec import MAX_DEST, encode, encode_batch
from .ingress import KNOWN_KINDS, MAX_FRAME
from .messages import INT_MAX, INT_MIN, MAX_BODY, MAX_CORR, MAX_KIND, Envelope

__all__ = ["KINDS", "Case", "good_envelope", "hostile_frames"]


class Case(NamedTuple):
    """One fuzz input: what kind of hostility, the bytes, where it must be counted, and
    (for a one-envelope frame, which names no module itself) the module it is for."""

    kind: str
    frame: bytes
    batch: bool
    expect: str | None
    dest: int = 0


KINDS = (
    "good",
    "random",
    "truncated",
    "bitflip",
    "oversized",
    "unknown_kind",
    "unknown_module",
    "wrong_types",
    "out_of_range",
    "deep",
    "empty",
)
"""The kinds of case ``hostile_frames`` draws, in equal shares."""


def good_envelope(rng: random.Random) -> Envelope:
    """A well-formed envelope of a known kind."""
    tag = rng.randrange(3)
    corr = 0 if tag == 0 else rng.randint(1, MAX_CORR)
    body = tuple(rng.randint(INT_MIN, INT_MAX) for _ in range(rng.randrange(MAX_BODY + 1)))
    return (tag, rng.choice(sorted(KNOWN_KINDS)), corr, body)


def _good(rng: random.Random, n_modules: int, batch: bool) -> bytes:
    if not batch:
        return encode(good_envelope(rng))
    items = [
        (rng.randrange(n_modules), rng.randrange(6), good_envelope(rng))
        for _ in range(rng.randint(1, 8))
    ]
    return encode_batch(items)


def _unknown_kind(rng: random.Random) -> int:
    while True:
        kind = rng.randrange(MAX_KIND + 1)
        if kind not in KNOWN_KINDS:
            return kind


def _hostile(
    rng: random.Random,
    count: int,
    *,
    n_modules: int,
    good: Sequence[bytes] = (),
    max_frame: int = MAX_FRAME,
) -> Iterator[Case]:
    for i in range(count):
        kind = KINDS[i % len(KINDS)] if i < len(KINDS) else rng.choice(KINDS)
        batch = rng.random() < 0.5
        base = rng.choice(good) if good else _good(rng, n_modules, batch)
        if good:
            batch = isinstance(msgpack.unpackb(base, use_list=False)[0], tuple)
        if kind == "good":
            yield Case(kind, base, batch, "messages")
        elif kind == "random":
            data = rng.randbytes(rng.randint(1, 64))
            yield Case(kind, data, batch, None)
        elif kind == "truncated":
            yield Case(kind, base[: rng.randrange(1, len(base))], batch, "dropped_malformed")
        elif kind == "bitflip":
            data = bytearray(base)
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            yield Case(kind, bytes(data), batch, None)
        elif kind == "oversized":
            pad = max_frame + 1 - len(base)
            yield Case(kind, base + b"\xc0" * max(pad, 1), batch, "dropped_oversized")
        elif kind == "unknown_kind":
            env = good_envelope(rng)
            env = (env[0], _unknown_kind(rng), env[2], env[3])
            frame = encode_batch([(0, 0, env)]) if batch else encode(env)
            yield Case(kind, frame, batch, "dropped_unknown_kind")
        elif kind == "unknown_module":
            env = good_envelope(rng)
            if batch:
                dest = rng.randint(n_modules, MAX_DEST)
                yield Case(kind, encode_batch([(dest, 0, env)]), True, "dropped_unknown_module")
            else:  # a one-envelope frame names no module: the receiver is told it
                dest = rng.choice([n_modules, n_modules + 1, MAX_DEST, -1])
                yield Case(kind, encode(env), False, "dropped_unknown_module", dest)
        elif kind == "wrong_types":
            bad = rng.choice([True, 1.5, "kind", None, b"x", [1.5], {"a": 1}])
            env_list: list[object] = list(good_envelope(rng))
            env_list[rng.randrange(4)] = bad
            item: object = [0, 0, env_list] if batch else env_list
            frame = msgpack.packb([item] if batch else item)
            yield Case(kind, frame, batch, "dropped_malformed")
        elif kind == "out_of_range":
            tag, k, corr, body = good_envelope(rng)
            field = rng.randrange(4)
            if field == 0:
                tag = rng.choice([-1, 3, 2**40])
            elif field == 1:
                k = rng.choice([-1, MAX_KIND + 1, 2**63])
            elif field == 2:
                corr = rng.choice([-5, MAX_CORR + 1]) if tag else 7
            else:
                body = (INT_MAX + 1,) * rng.randint(1, 3) if rng.random() < 0.5 else (0,) * 99
            frame = msgpack.packb([[0, 0, [tag, k, corr, body]]] if batch else [tag, k, corr, body])
            yield Case(kind, frame, batch, "dropped_malformed")
        elif kind == "deep":
            depth = rng.randint(100, max(100, min(5000, max_frame - 1)))
            yield Case(kind, b"\x91" * depth + b"\x00", batch, "dropped_malformed")
        else:  # empty
            yield Case(kind, b"", batch, "dropped_malformed")


def hostile_frames(
    rng: random.Random,
    count: int,
    *,
    n_modules: int,
    good: Sequence[bytes] = (),
    max_frame: int = MAX_FRAME,
) -> Iterator[Case]:
    """``count`` cases for a receiver of ``n_modules`` modules whose frames may be at
    most ``max_frame`` bytes; mutations start from ``good`` frames if given."""
    for case in _hostile(rng, count, n_modules=n_modules, good=good, max_frame=max_frame):
        if case.kind != "unknown_module" or case.batch:
            case = case._replace(dest=rng.randrange(n_modules))
        yield case
