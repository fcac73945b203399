"""Seeded random streams, one per purpose, all derived from the scenario seed.

A stream is a ``random.Random`` seeded from ``sha256(seed, purpose)``, so adding a
new consumer of randomness never shifts the draws of another, and the same seed
always gives the same run.
"""

from __future__ import annotations

import hashlib
import random


def stream(seed: int, purpose: str) -> random.Random:
    """An independent random stream for ``purpose`` derived from ``seed``."""
    digest = hashlib.sha256(f"robomotion:{seed}:{purpose}".encode()).digest()
    return random.Random(int.from_bytes(digest[:16], "big"))
