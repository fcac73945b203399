"""``robomotion control``: live requests to a wall-clock run (in-process for now)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app

ROOT = Path(__file__).resolve().parent.parent
CUBE4 = str(ROOT / "configs" / "cube4.toml")
CUBE10 = str(ROOT / "configs" / "cube10.toml")
runner = CliRunner()


def test_a_live_reversal_is_sent_acknowledged_and_turns_the_robot_back():
    """A cube of side 4 on the wall clock (2 ms a step), reversed as soon as it starts (a later
    moment would depend on the machine's load): the request was sent and acknowledged by every
    tunnel, every step was clean, and the robot went the other way."""
    result = runner.invoke(
        app,
        [
            "control", "reverse", CUBE4, "--after", "0", "--seconds-per-step", "0.002",
            "--max-steps", "150", "--json",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    m = json.loads(result.output)
    [record] = m["control"]
    assert record["request"] == "reverse" and record["acknowledged"] is not None
    assert m["violations"] == 0 and not m["deadlock"]
    assert m["model"] == "wallclock" and m["steps"] == 150
    assert m["distance"] < 0  # along -x: it never got to its goal of 3 units along +x


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["turn", "up"], "choose left or right"),
        (["reverse", "--times", "0"], "--times must be at least 1"),
        (["reverse", "--every", "0"], "--every > 0"),
        (["reverse", "missing.toml"], "no such scenario file"),
    ],
)
def test_a_bad_control_request_is_one_line_and_exit_2(args, message):
    """Bad input: ``robomotion: ...`` on one line, exit code 2, no traceback."""
    result = runner.invoke(app, ["control", *args])
    assert result.exit_code == 2
    assert message in result.output and "Traceback" not in result.output


@pytest.mark.parametrize("way", ["left", "right"])
def test_a_live_turn_of_more_than_128_tunnels_side_by_side_is_refused_in_one_line(way, tmp_path):
    """A box 4 x 258 x 2 (129 tunnels side by side: the roles count lane ``k``'s prep in eight
    bits): ``robomotion: ...`` on one line, exit code 2, before the run starts."""
    scenario = tmp_path / "wide.toml"
    scenario.write_text('[world]\nshape = "box"\nsides = [4, 258, 2]\n')
    result = runner.invoke(app, ["control", "turn", way, str(scenario)])
    assert result.exit_code == 2, result.output
    assert "128 tunnels side by side" in result.output and "Traceback" not in result.output


def test_a_live_turn_of_two_stacked_tunnels_reaches_the_end_of_its_route(tmp_path):
    """A box 8 x 2 x 4 (two tunnels stacked) on the wall clock, told to turn left as soon as it
    starts: both tunnels acknowledge, every step is clean, and the robot goes 3 units along +x,
    then 4 along +y."""
    scenario = tmp_path / "stacked.toml"
    scenario.write_text(
        '[world]\nshape = "box"\nsides = [8, 2, 4]\n[run]\nseed = 1\n'
        '[[route]]\ndirection = "+x"\nlength = 3\n[[route]]\ndirection = "+y"\nlength = 4\n'
    )
    result = runner.invoke(
        app,
        [
            "control", "turn", "left", str(scenario), "--after", "0", "--seconds-per-step",
            "0.002", "--max-steps", "1500", "--json",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    m = json.loads(result.output)
    [record] = m["control"]
    assert record["request"] == "turn-left" and record["acknowledged"] is not None
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
