"""Hostile wire input at the Zenoh transport (issue 8: "at the codec and at every transport").

The frames a host or the authority receives are opened by ``Sealer.open`` (MAC, run, sequence)
and actor mail by ``unpack_mail``. A peer that holds the run's key can still send garbage (a bug,
or a compromised host): every hostile frame of ``protocols.fuzz``, sealed with the right key,
must be dropped as ``malformed`` and counted, never raise anything else, and never be kept.
No Zenoh session is needed for this: these are the functions the sessions' handlers call.
"""

from __future__ import annotations

import random
import tracemalloc

import msgpack
import pytest

from protocols.fuzz import KINDS, hostile_frames
from robomotion_actors.transport.zenoh import MAIL, FrameError, Sealer, pack_mail, unpack_mail

N = 64
KEY = bytes(range(32))
SMALL = 1 << 16  # oversized frames: past 64 KiB (the MAC of 16 MiB frames is slow to test)


def mail_payload(frame: bytes, rng: random.Random) -> tuple[bytes, bytes]:
    """A mail payload whose batch part is ``frame``, beside well-formed per-message ints for as
    many messages as the batch claims (or a random count)."""
    try:
        claimed = len(msgpack.unpackb(frame, strict_map_key=False))
    except Exception:
        claimed = rng.randrange(1, 5)
    claimed = min(claimed, 10_000)
    # the per-message ints in columns: every sent round, then every sender, stamp and due step
    srcs = [rng.randrange(N) for _ in range(claimed)]
    ints = [1] * claimed + srcs + [0] * claimed + [2] * claimed
    return frame, msgpack.packb(ints)


def test_every_hostile_mail_payload_is_malformed_or_good_never_an_error() -> None:
    rng = random.Random(11)
    seen = dict.fromkeys(KINDS, 0)
    for case in hostile_frames(rng, 3000, n_modules=N, max_frame=SMALL):
        if not case.batch:
            continue
        seen[case.kind] += 1
        try:
            letters = unpack_mail(mail_payload(case.frame, rng), N)
        except FrameError as e:
            assert e.reason == "malformed"
            assert case.kind != "good"
            continue
        # kept: only what is well formed, for modules of this run, of kinds roles know
        assert case.kind in ("good", "bitflip", "truncated", "random"), case.kind
        for sent, src, _stamp, dest, face, env, due in letters:
            assert 0 <= src < N and 0 <= dest < N and 0 <= face < 6 and due > sent
            assert isinstance(env, tuple)
    assert all(seen[k] > 0 for k in KINDS if k != "empty"), seen


@pytest.mark.parametrize("kind", ["unknown_module", "unknown_kind"])
def test_mail_for_a_module_outside_the_run_or_of_an_unknown_kind_is_dropped(kind: str) -> None:
    rng = random.Random(5)
    drawn = hostile_frames(rng, 2000, n_modules=N, max_frame=SMALL)
    cases = [c for c in drawn if c.batch and c.kind == kind]
    assert cases
    for case in cases:
        with pytest.raises(FrameError):
            unpack_mail(mail_payload(case.frame, rng), N)


def test_sealed_hostile_frames_are_counted_as_malformed_and_nothing_else_is_raised() -> None:
    """Bytes with the right MAC but not a frame: ``open`` raises FrameError only, and counts it."""
    rng = random.Random(3)
    sender = Sealer(KEY, "run-a", "h1")
    receiver = Sealer(KEY, "run-a", "authority")
    dropped = 0
    cases = list(hostile_frames(rng, 2000, n_modules=N, max_frame=SMALL))
    for case in cases:
        body = case.frame
        data = sender._mac(body) + body  # sealed by a peer that knows the key
        try:
            receiver.open(data)
        except FrameError as e:
            assert e.reason in ("malformed", "foreign", "replayed")
            dropped += 1
    assert dropped == sum(receiver.rejected.values()) == len(cases)
    # a good frame still opens after all that
    frame = sender.seal(MAIL, pack_mail([(1, 0, 0, 1, 0, (0, 1, 0, ()), 2)]))
    who, kind, payload = receiver.open(frame)
    assert (who, kind) == ("h1", MAIL)
    assert unpack_mail(payload, N)[0][3] == 1


def test_a_stream_of_hostile_frames_keeps_no_memory() -> None:
    rng = random.Random(9)
    sender = Sealer(KEY, "run-a", "h1")
    receiver = Sealer(KEY, "run-a", "authority")
    cases = list(hostile_frames(rng, 4000, n_modules=N, max_frame=SMALL))
    frames = [sender._mac(c.frame) + c.frame for c in cases]

    def feed() -> None:
        for data in frames:
            try:
                _, _, payload = receiver.open(data)
                unpack_mail(payload, N)
            except FrameError:
                pass

    feed()  # warm up caches
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for _ in range(5):
        feed()
    after = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert after - before < 64 * 1024
