"""The collector settings of a run are set for the run only."""

from __future__ import annotations

import gc
import weakref

import pytest

from robomotion_actors.heap import settled


def test_settled_freezes_what_is_alive_and_restores_the_collector_after() -> None:
    before = gc.get_threshold()
    keep = [object() for _ in range(10)]
    with settled(young=12_345):
        assert gc.get_freeze_count() > 0
        assert gc.get_threshold() == (12_345, *before[1:])
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == 0
    assert keep


def test_settled_restores_the_collector_when_the_run_fails() -> None:
    before = gc.get_threshold()
    with pytest.raises(RuntimeError), settled():
        raise RuntimeError("the run broke")
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == 0


def test_frozen_objects_are_still_freed_by_reference_counting() -> None:
    """Freezing only hides objects from the cyclic collector: dropping the last
    reference to one still frees it."""
    class Thing:
        pass

    thing = Thing()
    ref = weakref.ref(thing)
    with settled():
        del thing
        assert ref() is None
