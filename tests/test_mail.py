"""Mail between hosts: letters survive the trip, hostile payloads are refused with one
error type, and the compiled build decides exactly as the pure-Python sources do."""

from __future__ import annotations

import importlib.util
import random
from pathlib import Path

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.codec import MAX_CORR, CodecError, decode_batch, encode_batch
from protocols.ingress import KNOWN_KINDS
from robomotion_actors.transport.mail import MailError, pack_mail, unpack_mail
from robomotion_actors.transport.zenoh import FrameError
from robomotion_actors.transport.zenoh import unpack_mail as unpack_frame_mail

ROOT = Path(__file__).resolve().parent.parent
N = 1000

ints = st.integers(0, 2**40)
bodies = st.lists(st.integers(-(2**31), 2**31 - 1), max_size=16).map(tuple)


@st.composite
def letters(draw: st.DrawFn) -> tuple:
    tag = draw(st.sampled_from([0, 1, 2]))
    corr = 0 if tag == 0 else draw(st.integers(1, MAX_CORR))
    env = (tag, draw(st.sampled_from(sorted(KNOWN_KINDS))), corr, draw(bodies))  # kinds roles know
    sent = draw(ints)
    return (sent, draw(st.integers(0, N - 1)), draw(ints), draw(st.integers(0, N - 1)),
            draw(st.integers(0, 5)), env, sent + draw(st.integers(1, 50)))  # fmt: skip


def _load_source(path: str, name: str):
    """The module at ``path`` loaded from its .py source, whether or not it is compiled."""
    spec = importlib.util.spec_from_file_location(name, ROOT / path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


pure_codec = _load_source("protocols/codec.py", "protocols._pure_codec")
pure_mail = _load_source("robomotion_actors/transport/mail.py", "robomotion_actors.transport._m")


@settings(max_examples=60)
@given(st.lists(letters(), max_size=40))
def test_every_valid_mail_survives_a_round_trip(mail: list) -> None:
    """unpack_mail(pack_mail(letters)) gives back exactly the letters, in their order."""
    assert unpack_mail(pack_mail(mail), N) == mail
    assert pure_mail.unpack_mail(pure_mail.pack_mail(mail), N) == mail
    assert pack_mail(mail) == pure_mail.pack_mail(mail)  # the same bytes, compiled or not


def _good() -> list:
    return [(3, i, 7, i + 1, i % 6, (0, 17, 0, (i, -2)), 4) for i in range(5)]


def _meta(mail: list) -> list:
    return [x for k in (0, 1, 2, 6) for x in (letter[k] for letter in mail)]


BAD = {
    "not a pair": (b"", b"", b""),
    "a list": [b"", b""],
    "parts not bytes": ("x", b""),
    "batch not msgpack": (b"\xc1", msgpack.packb([])),
    "meta not msgpack": (encode_batch([]), b"\xc1"),
    "meta too short": (encode_batch([(1, 0, (0, 1, 0, ()))]), msgpack.packb([1, 2, 3])),
    "meta a map": (encode_batch([]), msgpack.packb({})),
    "a bool in meta": (
        encode_batch([(1, 0, (0, 1, 0, ()))]), msgpack.packb([True, 0, 0, 2])),
    "a negative stamp": (encode_batch([(1, 0, (0, 1, 0, ()))]), msgpack.packb([0, 0, -1, 2])),
    "a float in meta": (encode_batch([(1, 0, (0, 1, 0, ()))]), msgpack.packb([0, 0, 0, 2.0])),
    "src out of range": (encode_batch([(1, 0, (0, 1, 0, ()))]), msgpack.packb([0, N, 0, 2])),
    "dest out of range": (encode_batch([(N, 0, (0, 1, 0, ()))]), msgpack.packb([0, 0, 0, 2])),
    "due before sent": (encode_batch([(1, 0, (0, 1, 0, ()))]), msgpack.packb([5, 0, 0, 5])),
    "a malformed envelope": (msgpack.packb([[1, 0, [0, 1, 3, []]]]), msgpack.packb([0, 0, 0, 1])),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(BAD))
def test_malformed_mail_is_refused_with_one_error_type(name: str) -> None:
    """Each kind of bad mail payload is a MailError (a FrameError "malformed" at the frame)."""
    with pytest.raises(MailError):
        unpack_mail(BAD[name], N)
    with pytest.raises(pure_mail.MailError):
        pure_mail.unpack_mail(BAD[name], N)
    with pytest.raises(FrameError) as e:
        unpack_frame_mail(BAD[name], N)
    assert e.value.reason == "malformed"


def test_corrupted_mail_is_refused_or_read_never_crashes() -> None:
    """3000 seeded corruptions of a good payload: letters or a MailError, nothing else,
    and the compiled and the pure-Python readers agree on every one."""
    rng = random.Random(6)
    batch, meta = pack_mail(_good())
    for _ in range(3000):
        parts = [bytearray(batch), bytearray(meta)]
        part = parts[rng.randrange(2)]
        for _ in range(rng.randint(1, 3)):
            part[rng.randrange(len(part))] = rng.randrange(256)
        if rng.random() < 0.2:
            del part[rng.randrange(len(part)) :]
        payload = (bytes(parts[0]), bytes(parts[1]))
        outcomes = []
        for reader in (unpack_mail, pure_mail.unpack_mail):
            try:
                outcomes.append(reader(payload, N))
            except (MailError, pure_mail.MailError) as e:
                outcomes.append(str(e))
        assert outcomes[0] == outcomes[1]


def test_a_mail_with_meta_in_its_columns_is_read_back() -> None:
    """The meta holds every sent, then every src, stamp and due (the documented layout)."""
    mail = _good()
    assert msgpack.unpackb(pack_mail(mail)[1]) == _meta(mail)


@settings(max_examples=200)
@given(st.binary(max_size=60))
def test_the_compiled_codec_decides_as_the_pure_one_on_any_bytes(data: bytes) -> None:
    """decode_batch, compiled or not: the same messages, or the same CodecError text."""
    outcomes = []
    for codec_decode, error in ((decode_batch, CodecError), (pure_codec.decode_batch,
                                                             pure_codec.CodecError)):  # fmt: skip
        try:
            outcomes.append(codec_decode(data))
        except error as e:
            outcomes.append(str(e))
    assert outcomes[0] == outcomes[1]
