"""robomotion sweep: the cube test over sizes, seeds and models; CSV files, plots, exit codes."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest
from matplotlib import image
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.runs.sweep import (
    PLOTS,
    RESULT_COLUMNS,
    SUMMARY_COLUMNS,
    Plan,
    SweepError,
    summarise,
    write_csv,
)

runner = CliRunner()
MODELS = ("serial", "synchronous", "asynchronous")


def sweep(*args: str) -> Any:
    return runner.invoke(app, ["sweep", *args])


def read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


@pytest.fixture(scope="module")
def cube4(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    """One sweep of the cube of side 4, seed 1, under the three models."""
    out = tmp_path_factory.mktemp("sweep")
    result = sweep("--sizes", "4", "--seeds", "1", "--models", ",".join(MODELS), "--out", str(out))
    return result, out


def test_a_sweep_in_which_every_run_reaches_its_goal_exits_0(cube4: tuple[Any, Path]) -> None:
    """Three runs of cube 4, all at the goal with no violation: exit 0 and a summary table."""
    result, _ = cube4
    assert result.exit_code == 0, result.output
    assert "every run reached its goal, no violation, no deadlock" in result.stdout
    for model in MODELS:
        assert model in result.stdout


def test_results_csv_has_the_result_columns_and_one_row_per_run(cube4: tuple[Any, Path]) -> None:
    """results.csv: the columns in order, one row per size x seed x model, goal reached."""
    _, out = cube4
    columns, rows = read_csv(out / "results.csv")
    assert tuple(columns) == RESULT_COLUMNS
    assert [(r["size"], r["modules"], r["model"], r["seed"]) for r in rows] == [
        ("4", "64", model, "1") for model in MODELS
    ]
    for r in rows:
        assert (r["reached"], r["violations"], r["deadlock"]) == ("True", "0", "False")
        # SPEC 7's sanity bound: the robot's mass moved D units
        assert float(r["steps_per_unit"]) * float(r["sam"]) >= 1
        assert int(r["peak_rss_bytes"]) > 0


def test_summary_csv_has_mean_min_and_max_per_size_and_model(cube4: tuple[Any, Path]) -> None:
    """summary.csv: the summary columns, one row per size x model; one seed: min = mean = max."""
    _, out = cube4
    columns, rows = read_csv(out / "summary.csv")
    assert tuple(columns) == SUMMARY_COLUMNS
    assert [(r["size"], r["model"], r["runs"], r["reached"]) for r in rows] == [
        ("4", model, "1", "1") for model in MODELS
    ]
    for r in rows:
        assert float(r["steps_min"]) == float(r["steps_mean"]) == float(r["steps_max"])


def test_the_sweep_draws_its_three_plots_as_png(cube4: tuple[Any, Path]) -> None:
    """steps_per_unit.png, sam.png and figure6.png are PNG pictures; figure 6 is two panels wide."""
    _, out = cube4
    shapes = {name: image.imread(out / name).shape for name in PLOTS}
    for height, width, channels in shapes.values():
        assert height > 300 and width > 300 and channels in (3, 4)
    assert shapes["figure6.png"][1] > 1.5 * shapes["sam.png"][1]
    assert not list(out.glob(".*.tmp"))  # every file was renamed into place


def test_two_sizes_give_a_row_each_and_json_prints_one_object(tmp_path: Path) -> None:
    """Sizes 4 and 6 with --json: one line on stdout, with the rows, the summary and the files."""
    result = sweep(
        "--sizes", "6,4", "--seeds", "1", "--models", "serial", "--out", str(tmp_path), "--json"
    )
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    report = json.loads(lines[0])
    assert report["ok"] is True
    assert [(r["size"], r["modules"]) for r in report["runs"]] == [(4, 64), (6, 216)]
    assert [s["size"] for s in report["summary"]] == [4, 6]
    assert len(read_csv(tmp_path / "results.csv")[1]) == 2
    assert {Path(f).name for f in report["files"]} == {"results.csv", "summary.csv", *PLOTS}


def test_a_run_that_misses_its_goal_makes_the_sweep_exit_1(tmp_path: Path) -> None:
    """--max-steps 5 stops the run short of the goal: the rows are written, the exit is 1."""
    result = sweep(
        "--sizes", "4", "--seeds", "1", "--models", "serial", "--max-steps", "5",
        "--out", str(tmp_path),
    )  # fmt: skip
    assert result.exit_code == 1, result.output
    assert "FAILED" in result.stdout
    (row,) = read_csv(tmp_path / "results.csv")[1]
    assert (row["reached"], row["steps"]) == ("False", "5")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--sizes", "5"], "--sizes: a cube side must be an even number >= 4, got 5"),
        (["--sizes", "4,six"], "--sizes: expected comma-separated integers"),
        (["--seeds", "-2"], "--seeds: a seed must be an integer >= 0, got -2"),
        (["--models", "serial,fast"], "--models: must be among serial, synchronous"),
        (["--drop-rate", "1.5"], "faults.drop (--drop-rate): must be between 0 and 1, got 1.5"),
        (["--scenario", "no/such.toml"], "no/such.toml: no such scenario file"),
    ],
)
def test_bad_input_exits_2_with_a_one_line_message(
    tmp_path: Path, args: list[str], message: str
) -> None:
    """A bad option value stops the sweep before any run, with one line naming the option."""
    result = sweep(*args, "--out", str(tmp_path / "out"))
    assert result.exit_code == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_an_out_that_is_a_file_exits_2(tmp_path: Path) -> None:
    """--out must be a directory (or a path where one can be made)."""
    target = tmp_path / "taken"
    target.write_text("")
    result = sweep("--sizes", "4", "--seeds", "1", "--models", "serial", "--out", str(target))
    assert result.exit_code == 2
    assert "is not a directory" in result.stderr


def test_the_plan_runs_sizes_ascending_then_models_then_seeds() -> None:
    """Plan.build orders the runs by size, then model, then seed, and drops repeats."""
    plan = Plan.build(sizes=[6, 4, 6], seeds=[2, 1], models=["synchronous", "serial"])
    assert [(r.size, r.model, r.seed) for r in plan.runs] == [
        (size, model, seed)
        for size in (4, 6)
        for model in ("synchronous", "serial")
        for seed in (2, 1)
    ]
    run = plan.runs[0]
    assert (run.scenario.goal, run.scenario.run.model, run.scenario.output.trace) == (
        3,
        "synchronous",
        None,
    )


def test_the_plan_refuses_an_empty_list() -> None:
    """A sweep of no sizes is an error that names the option."""
    with pytest.raises(SweepError, match="--sizes: give at least one value"):
        Plan.build(sizes=[])


def test_summarise_gives_mean_min_and_max_over_seeds() -> None:
    """Two seeds of one size and model become one summary row; counts add up."""
    rows = [
        {c: 0 for c in RESULT_COLUMNS}
        | {"size": 4, "modules": 64, "model": "serial", "seed": seed, "steps": steps,
           "steps_per_unit": steps / 3, "reached": reached, "deadlock": False, "violations": 0}
        for seed, steps, reached in ((1, 36, True), (2, 42, False))
    ]  # fmt: skip
    (s,) = summarise(rows)
    assert (s["runs"], s["reached"], s["deadlocks"]) == (2, 1, 0)
    assert (s["steps_mean"], s["steps_min"], s["steps_max"]) == (39, 36, 42)
    assert s["steps_per_unit_mean"] == pytest.approx(13)


def test_write_csv_replaces_the_file_in_one_step(tmp_path: Path) -> None:
    """write_csv goes through a temporary file: the old contents are replaced, no temp is left."""
    path = tmp_path / "t.csv"
    path.write_text("old\n")
    write_csv(path, ("a", "b"), [{"a": 1, "b": 2}])
    assert path.read_text() == "a,b\n1,2\n"
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]
