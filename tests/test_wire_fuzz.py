"""Wire input fuzzing (seeded, bounded): random, truncated, oversized and corrupted
frames, unknown kinds and frames for unknown modules are dropped and counted at the
codec, the ingress and the in-process transport: no crash, no memory growth, and a
run under a stream of them makes exactly the moves of a run without."""

from __future__ import annotations

import asyncio
import random
import tracemalloc
from collections import Counter

import pytest

from protocols.codec import CodecError, decode, decode_batch
from protocols.fuzz import KINDS, hostile_frames
from protocols.ingress import COUNTS, Ingress
from robomotion_actors.physics.world import World
from robomotion_actors.runs.builders import cube
from robomotion_actors.runtime import MODELS
from robomotion_actors.transport import InProcessTransport

N_MODULES = 64
SMALL_FRAME = 4096  # a small frame limit, so oversized cases cost little memory
CODEC_CASES = 3000
INGRESS_CASES = 3000
MEMORY_CASES = (2000, 20000)
RUN_STEPS, FRAMES_PER_STEP = 40, 40


def cases(seed: int, count: int):
    return list(
        hostile_frames(random.Random(seed), count, n_modules=N_MODULES, max_frame=SMALL_FRAME)
    )


def test_the_codec_raises_only_codec_errors_on_hostile_frames() -> None:
    """3000 seeded cases at decode and decode_batch: a value or a CodecError, nothing else."""
    seen = Counter()
    for case in cases(1, CODEC_CASES):
        for reader in (decode, decode_batch):
            try:
                reader(case.frame)
            except CodecError:
                seen["refused"] += 1
            else:
                seen["read"] += 1
    assert seen["refused"] > CODEC_CASES  # most are refused by one reader or both
    assert seen["read"] > 0  # the good ones are read


def test_every_hostile_frame_lands_in_its_count_at_the_ingress() -> None:
    """Each case is dropped under the reason it was built for (or delivered if good)."""
    gate = Ingress(N_MODULES, max_frame=SMALL_FRAME)
    landed = Counter()
    for case in cases(2, INGRESS_CASES):
        before = dict(gate.counts)
        if case.batch:
            out = gate.batch(case.frame)
            assert all(0 <= dest < N_MODULES for dest, _, _ in out)
        else:
            env = gate.envelope(case.frame, src=0, dest=case.dest)
            out = [] if env is None else [env]
        changed = {k for k in COUNTS if gate.counts[k] != before[k]} - {"frames"}
        assert gate.counts["frames"] == before["frames"] + 1
        if case.expect is not None:
            assert case.expect in changed, (case.kind, case.frame[:40], changed)
            assert bool(out) == (case.expect == "messages")
        landed[case.kind] += 1
    assert set(landed) == set(KINDS)  # every kind of hostility was tried
    assert gate.counts["frames"] == INGRESS_CASES
    assert gate.dropped + gate.counts["messages"] >= INGRESS_CASES


def test_a_stream_of_hostile_frames_costs_no_memory() -> None:
    """After a warm-up, 20000 more hostile frames leave the ingress's memory as it was."""
    gate = Ingress(N_MODULES, max_frame=SMALL_FRAME)
    warm, more = MEMORY_CASES
    stream = cases(3, warm + more)
    tracemalloc.start()
    try:
        for case in stream[:warm]:
            gate.batch(case.frame) if case.batch else gate.envelope(case.frame, dest=case.dest)
        before, _ = tracemalloc.get_traced_memory()
        for case in stream[warm:]:
            gate.batch(case.frame) if case.batch else gate.envelope(case.frame, dest=case.dest)
        after, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert gate.counts["frames"] == warm + more
    assert after - before < 64 * 1024


def test_the_in_process_transport_keeps_no_memory_of_hostile_frames() -> None:
    """20000 hostile frames into the transport, due now and later, all released: memory
    as after the warm-up, nothing in flight, every frame counted."""
    transport = InProcessTransport(encode=True, max_frame=SMALL_FRAME)
    delivered = []
    transport.bind(lambda src, stamp, dest, face, env: delivered.append(env[1]))
    transport.attach(N_MODULES)
    warm, more = MEMORY_CASES
    stream = cases(4, warm + more)

    def feed(part: list) -> None:
        for i, case in enumerate(part):
            transport.receive(0, 0, case.dest, i % 6, case.frame, transport.now + i % 3)
            if i % 50 == 49:
                transport.release(transport.now + 1)
        transport.release(transport.now + 3)

    tracemalloc.start()
    try:
        feed(stream[:warm])
        delivered.clear()
        before, _ = tracemalloc.get_traced_memory()
        feed(stream[warm:])
        delivered.clear()
        after, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert transport.in_flight == 0
    assert transport.wire_counts["frames"] == warm + more
    assert after - before < 64 * 1024


async def drive(model: str, fuzz: bool, seed: int = 5) -> tuple[list, InProcessTransport]:
    """A cube of side 4 with the encoding in-process transport, for RUN_STEPS steps;
    with ``fuzz``, FRAMES_PER_STEP hostile frames arrive at every step."""
    layout = cube(4)
    world = World(layout.cells)
    transport = InProcessTransport(encode=True, max_frame=SMALL_FRAME)
    rt = MODELS[model](world, layout.roles, seed=1, transport=transport)
    rng = random.Random(seed)
    stream = iter(cases(seed, RUN_STEPS * FRAMES_PER_STEP))
    rt.start()
    moves = []
    for _ in range(RUN_STEPS):
        if fuzz:
            for _ in range(FRAMES_PER_STEP):
                case = next(stream)
                src = rng.choice([rng.randrange(N_MODULES), -1, N_MODULES])
                face = rng.choice([0, 3, 5, 6, -1])
                due = rt.t + rng.randrange(3)
                # A good frame still carries a stale move stamp: the runtime drops it
                # as sent over a broken link, so the algorithm never sees it.
                transport.receive(src, -1, case.dest, face, case.frame, due)
        step = await rt.advance()
        moves.append([(m.mid, m.src, m.dst, m.kind, m.partner) for m in step])
    return moves, transport


@pytest.mark.parametrize("model", ["serial", "synchronous"])
def test_a_run_under_hostile_frames_makes_the_moves_of_a_clean_run(model: str) -> None:
    """1600 hostile frames over 40 steps, through the in-process transport: every one
    dropped and counted, and the robot moves exactly as without them.  (The stepped
    models carry messages through the transport; the asynchronous one times its
    messages in its own event queue, with no transport in between.)"""
    clean, _ = asyncio.run(drive(model, fuzz=False))
    fuzzed, transport = asyncio.run(drive(model, fuzz=True))
    assert fuzzed == clean
    assert sum(len(step) for step in clean) > 0
    counts = transport.wire_counts
    assert counts["dropped_malformed"] > 0 and counts["dropped_unknown_module"] > 0
    assert counts["dropped_unknown_kind"] > 0 and counts["dropped_oversized"] > 0
    assert counts["frames"] >= RUN_STEPS * FRAMES_PER_STEP
