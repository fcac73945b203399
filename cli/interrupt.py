"""Ctrl-C and SIGTERM for commands that stop at a boundary (a run's next step, a
soak's next run) and write what they have, marked incomplete.

    with StopOnSignal() as stop:
        outcome = simulation.run(should_stop=stop.requested)
    if stop.signum: ...          # 130 for SIGINT, 143 for SIGTERM (128 + the signal)

The first signal asks; a second one stops at once (``KeyboardInterrupt``), for a
user who will not wait.  The handlers in force before are restored on exit.

While the command starts up, the console script (``cli/entry.py``) *holds* the
signals (``hold``); ``StopOnSignal`` takes over what was held, so that no moment
between the first line of the command and its first step is left to Python's
default ``KeyboardInterrupt``.
"""

from __future__ import annotations

import signal
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)

_held: list[int] = []  # signals received while held
_before_hold: dict[int, object] = {}  # the handlers that holding replaced


def _hold(signum: int, frame: FrameType | None) -> None:
    _held.append(signum)


def hold() -> None:
    """From now on keep SIGINT and SIGTERM for later, until ``release`` or a
    ``StopOnSignal`` takes them over."""
    for s in SIGNALS:
        before = signal.signal(s, _hold)
        _before_hold.setdefault(s, before)


def held() -> int:
    """The first signal held so far (0: none)."""
    return _held[0] if _held else 0


def release() -> int:
    """The handlers from before ``hold`` again; the first signal held meanwhile."""
    for s, handler in _before_hold.items():
        signal.signal(s, handler)  # type: ignore[arg-type]
    _before_hold.clear()
    return held()


class StopOnSignal:
    """Records the first SIGINT or SIGTERM instead of raising."""

    def __init__(self) -> None:
        self.signum = 0
        self._before: dict[int, object] = {}

    def requested(self) -> bool:
        """Has a stop been asked for?"""
        return self.signum != 0

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum else ""

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> StopOnSignal:
        for s in SIGNALS:
            self._before[s] = signal.signal(s, self._handle)
        if _before_hold:  # taking over from the start-up's hold
            self._before.update(_before_hold)
            _before_hold.clear()
            if _held:
                self.signum = _held[0]
                _held.clear()
        return self

    def __exit__(self, *exc: object) -> None:
        for s, handler in self._before.items():
            signal.signal(s, handler)  # type: ignore[arg-type]
        self._before.clear()
