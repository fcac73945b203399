"""The invariant monitors in a process of their own, beside the simulation.

A run's checks do not steer it: their violations are counted and reported when
it ends.  So the checks of step ``t`` can run on the machine's other core while
the simulation goes on to step ``t + 1``.  :class:`MonitorProcess` has the
interface of :class:`InvariantMonitor` (``initial_check``, ``check``) and runs
one inside a child process, fed what it needs to keep its own copy of the
occupancy:

* at the start, every ``(cell, module)`` pair of the live mapping;
* at each check, the step, and for every cell reported as changed the module
  now in it (or -1), read from the live mapping at that moment.

The child applies those to its copy, then runs the very same ``check`` on it,
so it sees, check by check, the mapping the in-process monitor would have read:
its violations, in their order, are the in-process ones (``tests`` compare
them).  ``check`` returns nothing; :meth:`MonitorProcess.finish` returns every
violation found, in order, and stops the child.  :meth:`MonitorProcess.close`
stops it on any other path (an error, Ctrl-C): the child ignores SIGINT, so a
Ctrl-C in a terminal reaches only the simulation, which then closes it; it
also exits on its own when the pipe from the simulation closes.
"""

from __future__ import annotations

import multiprocessing
import pickle
import signal
import struct
import time
from array import array
from collections.abc import Iterable, Mapping

from . import InvariantMonitor, Violation

_CHECK = 1
_END = 2
_HEADER = struct.Struct("<bqq")  # what, step, number of cells
_STOP_WAIT = 5.0  # seconds the child has to exit before it is terminated


class MonitorError(RuntimeError):
    """The monitor process failed (its reason is the message)."""


class MonitorProcess:
    """An :class:`InvariantMonitor` in a child process, fed the changes of ``occ``."""

    def __init__(self, occ: Mapping[int, int], n: int) -> None:
        self.occ = occ
        self.n = n
        self.checks = 0
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(target=_serve, args=(child, n), daemon=True, name="monitors")
        self._closed = False
        self._proc.start()
        self.pid: int = self._proc.pid  # (kept after it is stopped)
        child.close()
        self._finished: list[Violation] | None = None
        self.cpu_seconds: float | None = None  # the child's CPU time (known after finish)
        try:
            cells = array("q", occ.keys())
            ids = array("q", occ.values())
            self._conn.send_bytes(_HEADER.pack(0, 0, len(cells)) + cells.tobytes() + ids.tobytes())
        except OSError:
            self._fail()
        except BaseException:
            self.close()
            raise

    def initial_check(self, step: int = 0) -> list[Violation]:
        """Asked of the child at once; its violations come with :meth:`finish`."""
        self.checks += 1
        return []

    def check(self, step: int, changed: Iterable[int]) -> list[Violation]:
        """Send the changed cells (and who is in them now); the verdict comes later."""
        self.checks += 1
        occ = self.occ
        cells = array("q", changed)
        ids = array("q", [occ.get(c, -1) for c in cells])
        try:
            self._conn.send_bytes(
                _HEADER.pack(_CHECK, step, len(cells)) + cells.tobytes() + ids.tobytes()
            )
        except OSError:
            self._fail()
        return []

    def finish(self) -> list[Violation]:
        """Every violation found (the initial check's first), once all checks have run;
        the child is stopped."""
        if self._finished is not None:
            return self._finished
        try:
            self._conn.send_bytes(_HEADER.pack(_END, 0, 0))
            status, payload, cpu = pickle.loads(self._conn.recv_bytes())
        except (OSError, EOFError):
            self._fail()
        self.close()
        if status != "ok":
            raise MonitorError(f"the monitor process failed: {payload}")
        self.cpu_seconds = cpu
        self._finished = payload
        return payload

    def close(self) -> None:
        """Stop the child (at once if it has not finished), on every path."""
        if self._closed:
            return
        self._closed = True
        self._conn.close()
        proc = self._proc
        proc.join(_STOP_WAIT)
        if proc.is_alive():
            proc.terminate()
            proc.join(_STOP_WAIT)
        if proc.is_alive():
            proc.kill()
            proc.join()
        proc.close()

    @property
    def running(self) -> bool:
        """Whether the child has been started and not stopped yet."""
        return not self._closed

    def _fail(self) -> None:
        code = self._proc.exitcode
        self.close()
        raise MonitorError(f"the monitor process stopped (exit code {code})")

    def __getstate__(self):
        raise TypeError("a monitor process cannot be pickled (checkpoints use the in-process one)")


def _serve(conn, n: int) -> None:
    """The child: keep a copy of the occupancy and check it, until told to end."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the simulation's to handle
    found: list[Violation] = []
    error = None
    occ: dict[int, int] = {}
    monitor = None
    try:
        while True:
            try:
                data = conn.recv_bytes()
            except EOFError:
                return  # the simulation went away: nothing to report to
            what, step, k = _HEADER.unpack_from(data)
            if what == _END:
                break
            if error is not None:
                continue
            body = memoryview(data)[_HEADER.size :]
            cells = array("q")
            cells.frombytes(body[: 8 * k])
            ids = array("q")
            ids.frombytes(body[8 * k :])
            try:
                if monitor is None:
                    occ.update(zip(cells, ids, strict=True))
                    monitor = InvariantMonitor(occ, n)
                    found.extend(monitor.initial_check())
                    continue
                for c, mid in zip(cells, ids, strict=True):
                    if mid < 0:
                        occ.pop(c, None)
                    else:
                        occ[c] = mid
                found.extend(monitor.check(step, set(cells)))
            except Exception as exc:  # reported at the end, with what the run did
                error = f"{type(exc).__name__}: {exc}"
        cpu = time.process_time()  # (all of the child's CPU: it started afresh)
        reply = ("ok", found, cpu) if error is None else ("error", error, cpu)
        conn.send_bytes(pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL))
    finally:
        conn.close()
