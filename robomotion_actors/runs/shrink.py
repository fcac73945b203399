"""Shrinking a failing soak case: a smaller robot, fewer faults, an earlier stop.

    smallest, tries = shrink(case, "deadlock")

Greedy, as Hypothesis shrinks: the candidates smaller than the current case are
tried in order (the robot first, then each fault off, then each fault halved,
then an earlier stop); the first that still fails in the same way becomes the
current case, and the search starts again from it, until no candidate fails or
the budget of runs is spent.  Every candidate is a full run of its own.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import tomli_w

from ..output.files import atomic_path
from .soak import VIOLATION, Case, CaseResult, run_case

ATTEMPTS = 80  # runs a shrink may spend


def candidates(case: Case, result: CaseResult) -> Iterator[Case]:
    """Cases smaller than ``case``, most promising first; a case whose bound is the
    drawn one keeps a drawn bound (``Case.drawn_bound``: the goal, the reversals)."""
    drawn = case.bound == case.drawn_bound
    for cand in _smaller(case, result):
        yield replace(cand, bound=cand.drawn_bound) if drawn else cand


def _smaller(case: Case, result: CaseResult) -> Iterator[Case]:
    a, b, c = case.sides
    for sides in ((a - 2, b, c), (a, b - 2, c), (a, b, c - 2)):
        if sides[0] >= 4 and sides[1] >= 2 and sides[2] >= 2:
            try:
                yield replace(case, sides=sides)
            except ValueError:  # a turning robot that would not turn (too short, say)
                continue
    if case.reversals:  # no reversal, then one fewer (the last)
        yield replace(case, reversals=(), reach=1.0, controller_drop=0.0)
        if len(case.reversals) > 1:
            yield replace(case, reversals=case.reversals[:-1])
    off: list[dict[str, Any]] = [
        {"controller_drop": 0.0},
        {"reach": 1.0},
        {"drop": 0.0},
        {"duplicate": 0.0},
        {"delay_max": 0},
        {"mailbox_capacity": 0},
        {"skip_turn": 0.0},
        {"pause": 0.0, "pause_max": 0},
        {"move_delay_max": 1},
    ]
    for change in off:
        if any(getattr(case, k) != v for k, v in change.items()):
            yield replace(case, **change)
    for key in ("drop", "controller_drop", "duplicate", "skip_turn", "pause"):
        v = getattr(case, key)
        if v > 0.001:
            yield replace(case, **{key: round(v / 2, 3)})
    for key, low in (("delay_max", 0), ("pause_max", 1), ("move_delay_max", 1)):
        v = getattr(case, key)
        if v > low and (key != "pause_max" or case.pause):
            yield replace(case, **{key: max(low, v // 2)})
    if case.mailbox_capacity:
        yield replace(case, mailbox_capacity=case.mailbox_capacity * 2)  # fewer overflows
    if result.outcome == VIOLATION and result.first_violation is not None:
        step = result.first_violation["step"]
        if step < case.max_steps:
            yield replace(case, stop_at=step)
    elif case.heal_at > 1:  # an earlier heal, and only the reversals before it
        heal_at = max(1, case.heal_at // 2)
        kept = tuple(r for r in case.reversals if r <= heal_at)
        yield replace(case, heal_at=heal_at, reversals=kept)


def shrink(
    case: Case,
    result: CaseResult,
    *,
    attempts: int = ATTEMPTS,
    run: Callable[[Case], CaseResult] = run_case,
    on_try: Callable[[Case, CaseResult], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> tuple[Case, CaseResult, int]:
    """The smallest case found that fails as ``case`` failed (``result``), its
    result, and the number of runs it took (fewer if ``should_stop()`` says so)."""
    kind = result.outcome
    best, best_result, tries = case, result, 0
    improved = True
    while improved and tries < attempts:
        improved = False
        for cand in candidates(best, best_result):
            if cand == best:
                continue
            tries += 1
            got = run(cand)
            if on_try is not None:
                on_try(cand, got)
            if got.outcome == kind:
                best, best_result, improved = cand, got, True
                break
            if tries >= attempts or (should_stop is not None and should_stop()):
                improved = False
                break
    return best, best_result, tries


def write_scenario(case: Case, path: Path) -> Path:
    """The case as a scenario file (TOML), written atomically: ``robomotion run PATH``
    replays it."""
    data = case.scenario().model_dump(mode="json", by_alias=True, exclude_none=True)
    data.pop("output", None)
    with atomic_path(path) as tmp:
        tmp.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


__all__ = ["ATTEMPTS", "candidates", "shrink", "write_scenario"]
