"""The message protocol: envelopes, their wire codec, and the question-reply layer."""

from .codec import CodecError, decode, decode_batch, encode, encode_batch
from .messages import Envelope, Kind, Tag, describe, question, reply, tell
from .qr import Endpoint, Role, corr_start, dispatch

__all__ = [
    "CodecError",
    "Endpoint",
    "Envelope",
    "Kind",
    "Role",
    "Tag",
    "corr_start",
    "decode",
    "decode_batch",
    "describe",
    "dispatch",
    "encode",
    "encode_batch",
    "question",
    "reply",
    "tell",
]
