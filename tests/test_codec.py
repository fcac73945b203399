"""The msgpack wire codec: round trips, compactness, and rejection of every malformed frame."""

from __future__ import annotations

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.codec import (
    MAX_BATCH,
    MAX_DEST,
    CodecError,
    decode,
    decode_batch,
    encode,
    encode_batch,
)
from protocols.messages import (
    INT_MAX,
    INT_MIN,
    MAX_BODY,
    MAX_CORR,
    MAX_KIND,
    Kind,
    Tag,
    describe,
    question,
    reply,
    tell,
)

# -- strategies --------------------------------------------------------------------------------

body_ints = st.integers(INT_MIN, INT_MAX)
bodies = st.lists(body_ints, max_size=MAX_BODY).map(tuple)


@st.composite
def envelopes(draw: st.DrawFn) -> tuple:
    tag = draw(st.sampled_from([0, 1, 2]))
    kind = draw(st.integers(0, MAX_KIND))
    corr = 0 if tag == Tag.TELL else draw(st.integers(1, MAX_CORR))
    return (tag, kind, corr, draw(bodies))


addressed = st.tuples(st.integers(0, MAX_DEST), st.integers(0, 5), envelopes())
batches = st.lists(addressed, max_size=20)

# Anything msgpack can carry: the raw material of hostile frames.
msgpack_objects = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats(allow_nan=False)
    | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda children: (
        st.lists(children, max_size=6) | st.dictionaries(st.text(max_size=4), children, max_size=3)
    ),
    max_leaves=20,
)
# Envelope-shaped objects with some fields replaced by junk: these get past the easy checks.
junk_field = msgpack_objects | st.integers(-(2**40), 2**40)
near_envelopes = st.tuples(
    st.sampled_from([0, 1, 2]) | junk_field,
    st.integers(0, MAX_KIND) | junk_field,
    st.integers(0, MAX_CORR) | junk_field,
    bodies | st.lists(junk_field, max_size=MAX_BODY + 2),
)
near_batches = st.lists(
    st.tuples(st.integers(0, MAX_DEST) | junk_field, st.integers(0, 5) | junk_field, near_envelopes)
    | junk_field,
    max_size=4,
)


def assert_valid_envelope(env: object) -> None:
    """Whatever decode accepted must be a well-formed envelope (re-encodable, stable)."""
    assert type(env) is tuple and len(env) == 4
    assert decode(encode(env)) == env  # encode validates independently of how env was parsed


def decodes_or_rejects(data: bytes) -> None:
    """decode and decode_batch either return valid results or raise CodecError, nothing else."""
    try:
        env = decode(data)
    except CodecError:
        pass
    else:
        assert_valid_envelope(env)
    try:
        items = decode_batch(data)
    except CodecError:
        pass
    else:
        assert type(items) is list
        assert decode_batch(encode_batch(items)) == items


# -- round trips -------------------------------------------------------------------------------


@given(envelopes())
def test_every_valid_envelope_survives_a_round_trip(env: tuple) -> None:
    """decode(encode(env)) gives back exactly the envelope, with a tuple body."""
    back = decode(encode(env))
    assert back == env
    assert type(back) is tuple and type(back[3]) is tuple


@settings(max_examples=50)
@given(batches)
def test_every_valid_batch_survives_a_round_trip(items: list) -> None:
    """decode_batch(encode_batch(items)) gives back the same list of (dest, face, envelope)."""
    back = decode_batch(encode_batch(items))
    assert back == items
    assert type(back) is list


def test_enum_members_encode_like_the_plain_ints() -> None:
    """Envelopes built with Tag and Kind members go on the wire as their plain values."""
    env = question(Kind.INIT_LCHILD, 9, (1, -2))
    assert encode(env) == encode((1, 4, 9, (1, -2)))
    assert decode(encode(env)) == (Tag.QUESTION, Kind.INIT_LCHILD, 9, (1, -2))


def test_a_tell_with_an_empty_body_takes_five_bytes() -> None:
    """The format is compact: one fixarray, three fixints and an empty array."""
    assert encode(tell(Kind.PING)) == b"\x94\x00\x12\x00\x90"


def test_a_full_question_stays_small() -> None:
    """A question with sixteen large ints is under 100 bytes."""
    env = question(Kind.FLOOD, MAX_CORR, [INT_MIN] * MAX_BODY)
    assert len(encode(env)) < 100


def test_an_empty_batch_is_a_valid_frame() -> None:
    """A frame with no messages decodes to an empty list."""
    assert decode_batch(encode_batch([])) == []


def test_constructors_build_plain_tuples() -> None:
    """tell, question and reply give (tag, kind, corr, body) with a tuple body."""
    assert tell(Kind.DEMO, [1, 2]) == (0, 16, 0, (1, 2))
    assert question(Kind.PING, 3) == (1, 18, 3, ())
    assert reply(Kind.PING, 3, iter([7])) == (2, 18, 3, (7,))


def test_describe_names_the_tag_kind_and_corr() -> None:
    """describe renders an envelope for humans, and does not choke on junk."""
    assert describe(question(Kind.INIT_LCHILD, 7, (1, -2))) == "QUESTION INIT_LCHILD #7 (1, -2)"
    assert describe(tell(Kind.PING)) == "TELL PING ()"
    assert describe((2, 999, 5, ())) == "REPLY 999 #5 ()"
    assert describe("nope").startswith("<not an envelope")


# -- rejection of specific malformations -------------------------------------------------------

BAD_ENVELOPES = [
    pytest.param((3, 1, 1, ()), "unknown tag", id="unknown tag"),
    pytest.param((-1, 1, 1, ()), "unknown tag", id="negative tag"),
    pytest.param((True, 1, 1, ()), "unknown tag", id="bool tag"),
    pytest.param((1, True, 1, ()), "kind", id="bool kind"),
    pytest.param((1, MAX_KIND + 1, 1, ()), "kind", id="kind too large"),
    pytest.param((1, -1, 1, ()), "kind", id="negative kind"),
    pytest.param((1, 1.0, 1, ()), "kind", id="float kind"),
    pytest.param((1, "PING", 1, ()), "kind", id="str kind"),
    pytest.param((1, 1, MAX_CORR + 1, ()), "corr", id="corr beyond 31 bits"),
    pytest.param((1, 1, -5, ()), "corr", id="negative corr"),
    pytest.param((1, 1, 0, ()), "corr must be 0 exactly for a TELL", id="question with corr 0"),
    pytest.param((2, 1, 0, ()), "corr must be 0 exactly for a TELL", id="reply with corr 0"),
    pytest.param((0, 1, 4, ()), "corr must be 0 exactly for a TELL", id="tell with a corr"),
    pytest.param((0, 1, 0, (0,) * (MAX_BODY + 1)), "at most", id="body too long"),
    pytest.param((0, 1, 0, (INT_MAX + 1,)), r"body\[0\]", id="body int too large"),
    pytest.param((0, 1, 0, (1, INT_MIN - 1)), r"body\[1\]", id="body int too small"),
    pytest.param((0, 1, 0, (1, False)), r"body\[1\]", id="bool in body"),
    pytest.param((0, 1, 0, ((1, 2),)), r"body\[0\]", id="nested array in body"),
    pytest.param((0, 1, 0, (None,)), r"body\[0\]", id="nil in body"),
    pytest.param((0, 1, 0, 5), "body must be an array", id="body not an array"),
    pytest.param((0, 1, 0, {"a": 1}), "body must be an array", id="body a map"),
    pytest.param((0, 1, 0), "envelope must be an array", id="three items"),
    pytest.param((0, 1, 0, (), 9), "envelope must be an array", id="five items"),
    pytest.param(7, "envelope must be an array", id="a bare int"),
    pytest.param({"tag": 0}, "envelope must be an array", id="a map"),
]


@pytest.mark.parametrize(("obj", "message"), BAD_ENVELOPES)
def test_decode_rejects_a_malformed_envelope_with_a_clear_message(
    obj: object, message: str
) -> None:
    """Each kind of malformed envelope is refused with CodecError saying what is wrong."""
    with pytest.raises(CodecError, match=message):
        decode(msgpack.packb(obj))


@pytest.mark.parametrize(("obj", "message"), BAD_ENVELOPES)
def test_encode_refuses_what_decode_would_reject(obj: object, message: str) -> None:
    """A malformed envelope fails at its sender, with the same message."""
    with pytest.raises(CodecError, match=message):
        encode(obj)  # type: ignore[arg-type]


def test_encode_refuses_a_list_body() -> None:
    """Envelopes carry tuple bodies; a list body is a bug at the sender."""
    with pytest.raises(CodecError, match="body must be an array"):
        encode((0, 1, 0, [1, 2]))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        pytest.param(b"", "empty frame", id="empty"),
        pytest.param(b"\xc1", "malformed msgpack", id="reserved byte"),
        pytest.param(b"\x94\x00\x12", "malformed msgpack", id="truncated"),
        pytest.param(encode(tell(1)) + b"\x00", "malformed msgpack", id="trailing data"),
        pytest.param(b"\x91" * 100_000, "malformed msgpack", id="absurdly deep nesting"),
        pytest.param(b"\xa2\xff\xfe", "malformed msgpack", id="invalid utf-8"),
        pytest.param(b"\xd6\xff\x00\x00\x00\x00", "envelope must be", id="timestamp ext"),
        pytest.param(b"\xd4\x05\x00", "envelope must be", id="unknown ext"),
        pytest.param(b"\x81\x91\x01\x01", "malformed msgpack", id="array as map key"),
        pytest.param(b"\x94\x00\x12\x00\xc4\x00", "body must be", id="bin body"),
    ],
)
def test_decode_rejects_broken_msgpack(data: bytes, message: str) -> None:
    """Bytes that are not one clean msgpack envelope raise CodecError, not msgpack's errors."""
    with pytest.raises(CodecError, match=message):
        decode(data)


@pytest.mark.parametrize("data", ["text", None, 5, [1, 2]])
def test_decode_rejects_input_that_is_not_bytes(data: object) -> None:
    """Only bytes-like input is a frame."""
    with pytest.raises(CodecError, match="frame must be bytes"):
        decode(data)  # type: ignore[arg-type]
    with pytest.raises(CodecError, match="frame must be bytes"):
        decode_batch(data)  # type: ignore[arg-type]


def test_decode_accepts_bytearray_and_memoryview() -> None:
    """Transports may hand over any bytes-like buffer."""
    data = encode(tell(Kind.PING, (1,)))
    assert decode(bytearray(data)) == decode(memoryview(data)) == (0, 18, 0, (1,))


@pytest.mark.parametrize(
    ("obj", "message"),
    [
        pytest.param((0, 1, 0, ()), r"message 0: must be an array \[dest, face", id="bare env"),
        pytest.param({"a": 1}, "batch frame must be an array", id="map"),
        pytest.param(((1, 0),), "message 0: must be an array", id="two items"),
        pytest.param(((-1, 0, (0, 1, 0, ())),), "message 0: dest", id="negative dest"),
        pytest.param(((MAX_DEST + 1, 0, (0, 1, 0, ())),), "dest", id="dest too large"),
        pytest.param(((False, 0, (0, 1, 0, ())),), "dest", id="bool dest"),
        pytest.param(((1, 6, (0, 1, 0, ())),), "message 0: face", id="face 6"),
        pytest.param(((1, 0, (0, 1, 0, ())), (1, -1, (0, 1, 0, ()))), "message 1: face", id="f-1"),
        pytest.param(((1, 0, (5, 1, 0, ())),), "message 0: unknown tag", id="bad envelope"),
    ],
)
def test_decode_batch_rejects_malformed_frames_and_says_which_message(
    obj: object, message: str
) -> None:
    """A bad message anywhere in a batch rejects the frame, naming the message."""
    with pytest.raises(CodecError, match=message):
        decode_batch(msgpack.packb(obj))
    if type(obj) is tuple and all(type(x) is tuple for x in obj):
        with pytest.raises(CodecError, match=message):
            encode_batch(obj)  # type: ignore[arg-type]


def test_decode_batch_rejects_more_messages_than_allowed() -> None:
    """A frame cannot carry more than MAX_BATCH messages."""
    data = msgpack.packb([None] * (MAX_BATCH + 1))
    with pytest.raises(CodecError, match="at most"):
        decode_batch(data)


# -- hostile input, generated ------------------------------------------------------------------


@given(st.binary(max_size=64))
def test_random_bytes_either_decode_to_a_valid_envelope_or_raise_codec_error(data: bytes) -> None:
    """Garbage never escapes as any other exception."""
    decodes_or_rejects(data)


@given(msgpack_objects)
def test_random_msgpack_objects_are_rejected_cleanly(obj: object) -> None:
    """Well-formed msgpack of the wrong shape is refused with CodecError."""
    decodes_or_rejects(msgpack.packb(obj))


@given(near_envelopes)
def test_envelope_shaped_junk_is_valid_or_rejected(obj: tuple) -> None:
    """Arrays of four with junk fields decode only if every field is in range."""
    tag, kind, corr, body = obj
    if type(body) is list:  # msgpack arrays come back as tuples
        body = tuple(body)
        obj = (tag, kind, corr, body)
    data = msgpack.packb(obj)
    decodes_or_rejects(data)
    plain = all(type(x) is int for x in (tag, kind, corr)) and type(body) is tuple
    well_formed = (
        plain
        and 0 <= tag <= 2
        and 0 <= kind <= MAX_KIND
        and 0 <= corr <= MAX_CORR
        and (corr == 0) == (tag == 0)
        and len(body) <= MAX_BODY
        and all(type(x) is int and INT_MIN <= x <= INT_MAX for x in body)
    )
    if well_formed:
        assert decode(data) == obj
    else:
        with pytest.raises(CodecError):
            decode(data)


@settings(max_examples=50)
@given(near_batches)
def test_batch_shaped_junk_is_valid_or_rejected(obj: list) -> None:
    """Batches with junk messages are refused cleanly."""
    decodes_or_rejects(msgpack.packb(obj))


@st.composite
def mutated_frames(draw: st.DrawFn) -> bytes:
    if draw(st.booleans()):
        data = bytearray(encode(draw(envelopes())))
    else:
        data = bytearray(encode_batch(draw(batches)))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["flip", "truncate", "insert", "delete", "append"]))
        i = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[i] ^= draw(st.integers(1, 255))
        elif op == "truncate":
            del data[i:]
        elif op == "insert":
            data.insert(i, draw(st.integers(0, 255)))
        elif op == "delete" and data:
            del data[i]
        else:
            data += draw(st.binary(min_size=1, max_size=4))
    return bytes(data)


@given(mutated_frames())
def test_mutated_valid_frames_are_valid_or_rejected(data: bytes) -> None:
    """Flipped, truncated, inserted or deleted bytes never crash the decoder."""
    decodes_or_rejects(data)


@given(envelopes(), st.integers(1, 10))
def test_every_truncation_of_a_valid_frame_is_rejected(env: tuple, cut: int) -> None:
    """Losing the tail of a frame is always detected."""
    data = encode(env)
    with pytest.raises(CodecError):
        decode(data[: max(len(data) - cut, 0)])
