"""Every scenario in configs/ loads and runs to its goal with zero violations."""

from __future__ import annotations

from pathlib import Path

import pytest

from robomotion_actors.runs.scenario import Scenario, load_scenario

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
FILES = sorted(CONFIGS.glob("*.toml"))


def test_the_configs_directory_holds_the_documented_scenarios() -> None:
    """The README's scenarios are all there."""
    names = {p.stem for p in FILES}
    assert names >= {
        "default",
        "cube4",
        "cube8_synchronous",
        "cube10",
        "cube20",
        "box4x6x8",
        "faults",
        "asynchronous",
    }


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_every_config_is_named_after_its_file_and_described(path: Path) -> None:
    """Each file loads, is named like itself, says what it is and writes no output by itself."""
    s = load_scenario(path)
    assert s.name == path.stem
    assert s.description
    assert s.output.trace is None and s.output.json_path is None


def test_the_default_config_is_the_default_scenario() -> None:
    """configs/default.toml and `robomotion run` with no file describe the same run."""
    assert load_scenario(CONFIGS / "default.toml") == Scenario.default()


def test_the_faults_config_turns_on_the_faults_of_spec_5() -> None:
    """faults.toml drops, duplicates and delays messages, skips turns and slows moves."""
    f = load_scenario(CONFIGS / "faults.toml").faults
    assert (f.drop, f.duplicate, f.delay_max, f.skip_turn, f.move_delay_max) == (
        0.3,
        0.1,
        3,
        0.2,
        3,
    )


RUNS = [pytest.param(p, marks=[pytest.mark.slow] if p.stem == "cube20" else []) for p in FILES]


@pytest.mark.parametrize("path", RUNS, ids=[p.stem for p in FILES])
async def test_every_config_runs_to_its_goal_with_no_violation(path: Path) -> None:
    """The whole run, monitors on as the file says: goal reached, no violation, no deadlock."""
    s = load_scenario(path)
    outcome = await s.to_simulation().run()
    m = outcome.metrics
    assert m["reached"] is True, m
    assert m["violations"] == 0, outcome.violations[:5]
    assert outcome.deadlock is None
    assert m["distance"] >= s.goal
    assert m["steps_per_unit"] * m["sam"] >= 1  # SPEC 7's sanity bound
