"""The garbage collector's settings while a simulation runs.

A run builds its long-lived objects once (the world, the modules, their roles,
the monitors) and then makes millions of short-lived ones (envelopes, events),
which reference counting frees as soon as they are read.  CPython's cyclic
collector would still scan the young ones every 700 allocations, and, as they
pile up in flight, walk every long-lived actor again and again.
:func:`settled` moves what exists at the start out of the collector's view
(:func:`gc.freeze`: it is still freed by reference counting) and collects the
young generation less often; on exit both settings are restored.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

YOUNG_THRESHOLD = 100_000  # allocations between young collections (CPython's default: 700)


@contextmanager
def settled(young: int = YOUNG_THRESHOLD) -> Iterator[None]:
    """Run the body with the objects alive now frozen and young collections
    every ``young`` allocations."""
    threshold = gc.get_threshold()
    gc.collect()  # freeze what is live, not garbage waiting for a collection
    gc.freeze()
    gc.set_threshold(young, *threshold[1:])
    try:
        yield
    finally:
        gc.set_threshold(*threshold)
        gc.unfreeze()
