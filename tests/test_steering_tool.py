"""``python -m robomotion_actors.runs.steering``, the sweeps' tool: bad boxes, unknown route
families and requests the controller refuses are one line and exit 2, before or instead of a
traceback."""

from __future__ import annotations

import sys

import pytest

from robomotion_actors.runs import steering


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--routes", "l", "--boxes", "5x10x2"], "'5x10x2': a box is LENGTHxWIDTHxHEIGHT"),
        (["--routes", "l", "--boxes", "8x4"], "'8x4': a box is LENGTHxWIDTHxHEIGHT"),
        (["--routes", "l", "--boxes", "8xtwox2"], "'8xtwox2': a box is"),
        (["--routes", "l", "--boxes", "2x4x4"], "'2x4x4': a box is"),
        (["--routes", "l,zz"], "'zz': choose from l, reverse-after-turn"),
        (["--routes", "u", "--boxes", "8x16x16", "--seeds", "1"], "u on box 8x16x16: "),
        (["--routes", "l", "--max-steps", "0"], "'0': a number of steps, at least 1"),
        (["--routes", "l", "--max-steps", "many"], "'many': a number of steps, at least 1"),
    ],
    ids=[
        "odd-side",
        "two-sides",
        "not-a-number",
        "too-short",
        "unknown-family",
        "refused",
        "no-steps",
        "steps-not-a-number",
    ],
)
def test_a_bad_sweep_is_one_line_and_exit_2(argv, message, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["steering.py", *argv])
    with pytest.raises(SystemExit) as e:
        steering.main()
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and "Traceback" not in "\n".join(err)
