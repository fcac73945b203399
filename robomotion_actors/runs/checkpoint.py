"""Checkpoints: a run saved at a step boundary, to be continued to the same trace.

    sim.checkpoints = Checkpoints(path, every=500, scenario=s)   # written by the run
    ck = read_checkpoint(path)                                  # refused if foreign
    sim = resume(ck, trace_path="out/t.jsonl")                  # ... and run it on

A checkpoint keeps the simulation's whole state as one object graph: the runtime
(and through it the world, the authority, every module with its role, mailbox and
protocol endpoint, the transport's envelopes in flight, the schedulers' queues and
every random stream), the invariant monitors and the step loop's counters.  It is
pickled whole (the compiled runtime's extension types by Cython's own pickling),
not copied field by field, so a stream or a queue added to the runtime later is
saved too.  Beside it: the scenario, and how far the trace was written (bytes and
their SHA-256), so that a resumed run continues the very same trace file.

The file: a first line naming the format, one line of JSON (the header: code
version, scenario, step, trace position), then the zlib-compressed pickle.  A
checkpoint from another version of the code, or of another scenario, is refused
before anything is unpickled.  A checkpoint is trusted code (pickle): load only
checkpoints you wrote.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import sys
import zlib
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from ..output.files import atomic_path
from ..output.trace import TraceWriter
from .scenario import Scenario, ScenarioError

MAGIC = b"robomotion-checkpoint\n"
VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be used here; the message says why, in one line."""


@cache
def code_version() -> str:
    """What a checkpoint's state layout depends on: the source of the simulator
    (every ``.py`` and ``.pxd`` of the packages), whether the runtime is the
    compiled build, and the Python version; as a short hash."""
    import protocols

    from ..runtime import base

    package = Path(__file__).resolve().parent.parent  # robomotion_actors/
    digest = hashlib.sha256()
    for root in (package, Path(protocols.__file__).resolve().parent):
        for path in sorted(root.rglob("*")):
            if path.suffix in (".py", ".pxd") and path.is_file():
                digest.update(path.relative_to(root.parent).as_posix().encode())
                digest.update(path.read_bytes())
    compiled = not base.__file__.endswith(".py")
    digest.update(f"compiled={compiled} python={sys.version_info[:2]}".encode())
    return digest.hexdigest()[:16]


class Checkpoints:
    """Writes the checkpoint of a run every ``every`` steps (and where it is
    interrupted), atomically, over the same file."""

    def __init__(self, path: str | os.PathLike[str], every: int, scenario: Scenario) -> None:
        if every < 1:
            raise ValueError(f"checkpoints every {every} steps: must be at least 1")
        self.path = Path(path)
        self.every = every
        self.scenario = scenario
        self.written = 0
        self._hashed = (0, hashlib.sha256())  # how much of the trace is hashed, and the hash

    def save(self, sim: Any) -> None:
        trace = None
        if sim.trace is not None:
            offset, last_t, state = sim.trace.position()
            trace = {
                "path": os.path.abspath(sim.trace.path),
                "offset": offset,
                "sha256": self._trace_digest(sim.trace.part_path, offset),
                "last_t": last_t,
                "state": state,
            }
        st = sim.state
        header = {
            "format": MAGIC.decode().strip(),
            "version": VERSION,
            "code": code_version(),
            "scenario": self.scenario.model_dump(mode="json", by_alias=True),
            "header": sim.scenario,
            "model": sim.model,
            "seed": sim.seed,
            "step": st.t,
            "trace": trace,
            "wall_seconds": st.wall,
        }
        payload = zlib.compress(pickle.dumps(sim.saved(), protocol=pickle.HIGHEST_PROTOCOL), 1)
        with atomic_path(self.path) as tmp, open(tmp, "wb") as f:
            f.write(MAGIC)
            f.write(json.dumps(header, separators=(",", ":")).encode() + b"\n")
            f.write(payload)
        self.written += 1

    def _trace_digest(self, part_path: str, offset: int) -> str:
        """The SHA-256 of the trace's first ``offset`` bytes, hashing only what was
        written since the last checkpoint."""
        done, digest = self._hashed
        if offset < done:  # (never, as a trace only grows; start again to be safe)
            done, digest = 0, hashlib.sha256()
        with open(part_path, "rb") as f:
            f.seek(done)
            digest.update(f.read(offset - done))
        self._hashed = (offset, digest)
        return digest.hexdigest()


@dataclass
class Checkpoint:
    """A checkpoint file read and checked; ``state()`` unpickles it."""

    path: Path
    header: dict[str, Any]
    _payload_at: int

    @property
    def step(self) -> int:
        return int(self.header["step"])

    def trace_info(self) -> dict[str, Any] | None:
        """Where the checkpointed run's trace stood (``None``: it wrote none)."""
        return self.header.get("trace")

    def scenario(self) -> Scenario:
        try:
            return Scenario.from_dict(self.header["scenario"], source=f"{self.path}")
        except ScenarioError as e:
            raise CheckpointError(f"{self.path}: its scenario is not valid here: {e}") from None

    def state(self) -> dict[str, Any]:
        try:
            with open(self.path, "rb") as f:
                f.seek(self._payload_at)
                return pickle.loads(zlib.decompress(f.read()))
        except (OSError, zlib.error, pickle.UnpicklingError, EOFError) as e:
            raise CheckpointError(f"{self.path}: the saved state is damaged: {e}") from None

    def check_scenario(self, scenario: Scenario) -> None:
        """Refuse to resume ``scenario`` from a checkpoint of another one."""
        mine, theirs = scenario.header(), self.header["header"]
        if mine == theirs:
            return
        diffs = _differences(theirs, mine)
        shown = "; ".join(f"{k}: {a!r} in the checkpoint, {b!r} here" for k, a, b in diffs[:3])
        raise CheckpointError(f"{self.path}: a checkpoint of another scenario ({shown})")


def _differences(a: Any, b: Any, key: str = "") -> list[tuple[str, Any, Any]]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _differences(a.get(k), b.get(k), f"{key}.{k}" if key else k)
        return out
    return [] if a == b else [(key, a, b)]


def read_checkpoint(path: str | os.PathLike[str]) -> Checkpoint:
    """Read a checkpoint's header; ``CheckpointError`` if it is not a checkpoint or
    was written by another version of the code."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            magic = f.read(len(MAGIC))
            line = f.readline(1 << 24) if magic == MAGIC else b""
            at = f.tell()
    except FileNotFoundError:
        raise CheckpointError(f"{p}: no such checkpoint") from None
    except IsADirectoryError:
        raise CheckpointError(f"{p}: is a directory, not a checkpoint") from None
    except OSError as e:
        raise CheckpointError(f"{p}: cannot read: {e.strerror or e}") from None
    if magic != MAGIC:
        raise CheckpointError(f"{p}: not a robomotion checkpoint")
    try:
        header = json.loads(line)
        version, code = header["version"], header["code"]
        header["scenario"], header["header"], header["step"]
    except (ValueError, KeyError, TypeError):
        raise CheckpointError(f"{p}: not a robomotion checkpoint (bad header)") from None
    if version != VERSION or code != code_version():
        raise CheckpointError(
            f"{p}: written by another version of robomotion (code {code}, this one is "
            f"{code_version()}); resume it with that version, or run again"
        )
    return Checkpoint(p, header, at)


def resume(
    ck: Checkpoint,
    scenario: Scenario,
    *,
    trace_path: str | os.PathLike[str] | None = None,
    progress: Any = None,
) -> Any:
    """The simulation of ``ck``, ready to ``run`` on from its step.  Its trace goes
    to ``trace_path`` (default: where the checkpointed run wrote it), beginning
    with the bytes the checkpointed run had written, checked against their hash."""
    ck.check_scenario(scenario)
    saved = ck.trace_info()
    if trace_path is not None and saved is None:
        raise CheckpointError(
            f"{ck.path}: the checkpointed run wrote no trace, so a resumed run cannot write one"
        )
    target = trace_path if trace_path is not None else (saved["path"] if saved else None)
    prefix = _trace_prefix(ck, saved) if saved is not None else None
    restore = ck.state()
    sim = scenario.to_simulation(trace_path=target, progress=progress, restore=restore)
    if saved is not None and target is not None and prefix is not None:
        position = (saved["offset"], saved["last_t"], saved["state"])
        sim.trace = TraceWriter.continued(
            target, prefix, position, encoder=restore.get("trace_encoder")
        )
    sim.state.wall = float(ck.header.get("wall_seconds", 0.0))
    return sim


def _trace_prefix(ck: Checkpoint, saved: dict[str, Any]) -> str:
    """The file holding the trace the checkpointed run had written (the trace, or
    its ``.part`` file if the run never finished), its first bytes checked."""
    path = saved["path"]
    for candidate in (path, path + ".part"):
        if os.path.isfile(candidate) and _digest(candidate, saved["offset"]) == saved["sha256"]:
            return candidate
    raise CheckpointError(
        f"{ck.path}: the trace it continues, {path}, is missing or no longer the one "
        f"written up to step {ck.step}"
    )


def _digest(path: str, size: int) -> str | None:
    digest = hashlib.sha256()
    left = size
    with open(path, "rb") as f:
        while left > 0:
            chunk = f.read(min(left, 1 << 20))
            if not chunk:
                return None
            digest.update(chunk)
            left -= len(chunk)
    return digest.hexdigest()


__all__ = [
    "Checkpoint",
    "CheckpointError",
    "Checkpoints",
    "code_version",
    "read_checkpoint",
    "resume",
]
