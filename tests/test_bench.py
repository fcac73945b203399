"""The benchmarks at tiny sizes: their checks hold and they report their figures.

No timing is asserted anywhere: the figures depend on the machine.
"""

from __future__ import annotations

import json

from typer.testing import CliRunner

from cli.bench import app
from robomotion_actors.physics.lattice import DELTA, pack, unpack
from robomotion_actors.physics.world import World
from robomotion_actors.roles.bench_roles import Relay
from robomotion_actors.runs import bench
from robomotion_actors.runtime import SerialRuntime


def test_the_flood_on_a_four_cube_ends_with_manhattan_distances() -> None:
    """Every module of a 4-cube ends holding its Manhattan distance from the corner."""
    rt, _ = bench.run_flood(4, seed=3)
    assert rt.events_left == 0
    for m in rt.modules:
        assert m.role.dist == sum(unpack(rt.world.pos[m.id]))


def test_the_flood_sends_a_deterministic_number_of_messages_for_a_seed() -> None:
    """Two floods with one seed deliver the same messages, here one wave with no correction."""
    first = bench.flood_bench(4, seed=7)
    again = bench.flood_bench(4, seed=7)
    assert first["messages_delivered"] == again["messages_delivered"] == 225
    assert first["simulated_seconds"] == again["simulated_seconds"]
    assert first["corrections"] == 0
    assert first["distances_ok"]


def test_a_wide_delay_spread_makes_the_flood_correct_itself() -> None:
    """With delays from 1 to 10 ms, long paths overtake short ones; corrections add messages."""
    result = bench.flood_bench(6, seed=1, latency=(0.001, 0.010))
    assert result["corrections"] > 0
    assert result["messages_delivered"] > result["messages_if_no_correction"]
    assert result["distances_ok"]


def test_the_idle_first_turns_change_nothing_in_the_flood() -> None:
    """Giving every module an idle first turn costs turns but no message."""
    quiet = bench.flood_bench(4, seed=2)
    busy = bench.flood_bench(4, seed=2, first_turns=True)
    assert busy["messages_delivered"] == quiet["messages_delivered"]
    assert busy["turns"] == quiet["turns"] + 64
    assert busy["distances_ok"]


def test_the_ring_closes_and_each_face_points_to_the_next_module() -> None:
    """The ring holds each cell once, and stepping along every module's face goes round it."""
    cells, out = bench.ring(14)
    packed = [pack(*c) for c in cells]
    assert len(set(packed)) == 14
    for i, face in enumerate(out):
        assert packed[i] + DELTA[face] == packed[(i + 1) % 14]


def test_a_relay_forwards_a_token_until_its_hops_run_out() -> None:
    """A token started with 30 hops is delivered exactly 30 times, then the ring is quiet."""
    cells, out = bench.ring(10)
    roles = [Relay(f, hops=30 if i == 0 else 0) for i, f in enumerate(out)]
    rt = SerialRuntime(World(cells), roles, seed=5)
    rt.start()
    for _ in range(40):
        rt.step()
    assert rt.delivered == rt.sent == 30
    assert rt.turns <= 10 + 30  # the first turns, then only the token's holders act


def test_the_runtime_bench_reports_its_documented_figures() -> None:
    """The runtime benchmark gives throughput and memory keys for both models."""
    result = bench.runtime_bench(actors=200, messages=2000, tokens=10)
    for key in (
        "messages_per_second",
        "bytes_per_actor",
        "bytes_per_actor_after_mail",
        "actors",
        "messages_delivered",
        "wall_seconds",
        "peak_rss_bytes",
    ):
        assert key in result
    assert result["actors"] == 200
    assert result["bytes_per_actor"] > 0
    assert result["synchronous"]["messages_delivered"] == 2000 - 10


def test_the_authority_bench_grants_every_shuttle_move_without_violation() -> None:
    """The movers' slides on the top face are all legal and the monitors find nothing."""
    result = bench.authority_bench(sizes=(4, 6), moves=500, moves_per_step=4, monitor_steps=30)
    assert result["moves_denied"] == 0
    assert result["moves_granted"] == result["requests"]
    assert result["moves_per_second"] > 0
    for size in ("4", "6"):
        monitor = result["monitor"][size]
        assert monitor["violations"] == 0
        assert monitor["moves_granted"] == 4 * 30
        assert monitor["monitor_us_per_step_mean"] > 0


def test_the_cube_bench_reports_the_locomotion_figures() -> None:
    """A 4-cube run reaches its goal with no violation and reports rates and memory."""
    result = bench.cube_bench(4, monitor_every=1)
    assert result["reached"]
    assert result["violations"] == 0
    for key in (
        "wall_seconds",
        "steps",
        "steps_per_unit",
        "sam",
        "messages_per_second",
        "moves_per_second",
        "peak_rss_bytes",
    ):
        assert key in result


def test_the_monitors_bench_times_each_check_of_a_run() -> None:
    """``bench monitors``: every check of the run is timed, one entry per invariant."""
    result = bench.monitors_bench(6, monitor_every=2, max_steps=20)
    assert result["steps"] == 20
    assert result["checks"] == 1 + 10  # the initial check, then every second step
    assert result["changed_cells_checked"] > 0
    assert result["violations"] == 0
    assert set(result["check_seconds"]) == {"conservation", "connectivity", "stability"}
    assert 0 < result["check_share"] < 1


def test_the_bench_command_prints_one_json_object_as_its_last_line() -> None:
    """``bench flood --json`` ends with a JSON object carrying the flood's figures."""
    result = CliRunner().invoke(app, ["flood", "--size", "3", "--json"])
    assert result.exit_code == 0, result.output
    figures = json.loads(result.output.strip().splitlines()[-1])
    assert figures["messages_delivered"] == bench.flood_messages_without_correction(3)
    assert figures["distances_ok"] is True


def test_the_bench_command_prints_a_table_by_default() -> None:
    """Without ``--json`` the figures come as a table."""
    result = CliRunner().invoke(app, ["cube", "--size", "4"])
    assert result.exit_code == 0, result.output
    assert "steps_per_unit" in result.output


def test_a_repeated_flood_reports_its_median_run_and_every_run() -> None:
    """With a repeat count, the flood runs that many times; its timings are the median
    run's, and every run's wall time is listed (the messages do not change)."""
    once = bench.flood_bench(4, seed=5)
    result = bench.flood_bench(4, seed=5, repeat=3, reference=True)
    runs = result["wall_seconds_runs"]
    assert len(runs) == 3 and result["repeat"] == 3
    assert result["wall_seconds"] == sorted(runs)[1]
    assert result["messages_delivered"] == once["messages_delivered"]
    assert result["bare_loop_messages"] == once["messages_delivered"]
    assert len(result["bare_loop_seconds_runs"]) == 3


def test_a_repeated_runtime_bench_reports_each_models_median_rate() -> None:
    """Each model runs the repeat count; the figure shown is the median of its rates."""
    once = bench.runtime_bench(actors=200, messages=2000, tokens=10)
    result = bench.runtime_bench(actors=200, messages=2000, tokens=10, repeat=2)
    for figures, alone in ((result, once), (result["synchronous"], once["synchronous"])):
        rates = figures["messages_per_second_runs"]
        assert len(rates) == 2
        assert figures["messages_per_second"] == min(rates)  # the lower middle of two
        assert figures["messages_delivered"] == alone["messages_delivered"]


def test_the_bench_command_refuses_a_repeat_count_below_one() -> None:
    result = CliRunner().invoke(app, ["flood", "--size", "3", "--repeat", "0"])
    assert result.exit_code == 2
    assert "Traceback" not in result.output
