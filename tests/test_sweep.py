"""robomotion sweep: the cube test over sizes, seeds and models; CSV files, plots, exit codes."""

from __future__ import annotations

import csv
import json
import multiprocessing
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from matplotlib import image
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.runs.sweep import (
    MEASURED,
    PLOTS,
    RESULT_COLUMNS,
    SUMMARY_COLUMNS,
    Plan,
    SweepError,
    parse_param,
    run_sweep,
    summarise,
    write_csv,
    write_plots,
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
    assert {Path(f).name for f in report["files"]} == {
        "results.csv",
        "summary.csv",
        "sweep.json",
        *PLOTS,
        "param-size.png",
    }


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
        | {"size": 4, "modules": 64, "algorithm": "robomotion", "model": "serial", "seed": seed,
           "steps": steps,
           "steps_per_unit": steps / 3, "reached": reached, "deadlock": False, "violations": 0}
        for seed, steps, reached in ((1, 36, True), (2, 42, False))
    ]  # fmt: skip
    (s,) = summarise(Plan(()), rows)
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


# -- sweeps as experiments: algorithms, parameters, parallel workers, resume -------------------

GRID = ("--sizes", "4", "--seeds", "1", "--models", "serial",
        "--algorithms", "robomotion,waterflow", "--param", "faults.drop=0,0.1")  # fmt: skip


def deterministic(path: Path) -> list[dict[str, str]]:
    """The rows of a results.csv without the measured columns (wall time, memory)."""
    return [{k: v for k, v in r.items() if k not in MEASURED} for r in read_csv(path)[1]]


def test_a_2x2_grid_gives_the_same_csv_with_jobs_2_as_with_jobs_1(tmp_path: Path) -> None:
    """2 algorithms x 2 drop rates: the same rows in the same order whatever --jobs, and a
    plot against the parameter."""
    one, two = tmp_path / "one", tmp_path / "two"
    for jobs, out in (("1", one), ("2", two)):
        result = sweep(*GRID, "--jobs", jobs, "--out", str(out), "--json")
        assert result.exit_code == 0, result.output
    columns, rows = read_csv(two / "results.csv")
    assert (
        tuple(columns)
        == Plan.build(
            sizes=[4], seeds=[1], models=["serial"], params=[("faults.drop", [0.0])]
        ).columns
    )
    assert [(r["algorithm"], r["faults.drop"]) for r in rows] == [
        ("robomotion", "0.0"), ("robomotion", "0.1"), ("waterflow", "0.0"), ("waterflow", "0.1"),
    ]  # fmt: skip
    assert deterministic(one / "results.csv") == deterministic(two / "results.csv")
    assert (one / "summary.csv").read_text() != ""  # (its wall times differ, so not compared)
    assert image.imread(two / "param-faults.drop.png").shape[1] > 1000
    report = json.loads(result.stdout)
    assert [(s["algorithm"], s["faults.drop"], s["runs"]) for s in report["summary"]] == [
        ("robomotion", 0.0, 1), ("robomotion", 0.1, 1), ("waterflow", 0.0, 1),
        ("waterflow", 0.1, 1),
    ]  # fmt: skip


def test_a_resumed_sweep_runs_only_the_rows_it_lacks(tmp_path: Path) -> None:
    """A results.csv cut short (as an interrupted sweep leaves it): --resume keeps its
    row as it is and runs the other; the rows then equal those of the full sweep."""
    args = ("--sizes", "4", "--seeds", "1,2", "--models", "serial", "--out", str(tmp_path))
    assert sweep(*args, "--jobs", "2").exit_code == 0
    full = (tmp_path / "results.csv").read_text().splitlines()
    (tmp_path / "results.csv").write_text("\n".join(full[:2]) + "\n")  # header + seed 1
    result = sweep(*args, "--resume", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["resumed"] == 1
    again = (tmp_path / "results.csv").read_text().splitlines()
    assert again[1] == full[1]  # the kept row, byte for byte (its own wall time)
    assert deterministic(tmp_path / "results.csv")[1] == {
        k: v for k, v in zip(full[0].split(","), full[2].split(","), strict=True)
        if k not in MEASURED
    }  # fmt: skip


def test_resume_refuses_the_results_of_other_settings(tmp_path: Path) -> None:
    """--resume under other faults than the rows were made with: exit 2, nothing run."""
    args = ("--sizes", "4", "--seeds", "1", "--models", "serial", "--out", str(tmp_path))
    assert sweep(*args).exit_code == 0
    before = (tmp_path / "results.csv").read_text()
    result = sweep(*args, "--resume", "--drop-rate", "0.1")
    assert result.exit_code == 2
    assert "was made with other settings" in result.stderr
    assert (tmp_path / "results.csv").read_text() == before


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--param", "faults.drop=0,2"], "faults.drop: must be between 0 and 1, got 2"),
        (["--param", "faults.nope=1"], "faults.nope: unknown key"),
        (["--param", "run.seed=1,2"], "--param run.seed: use --seeds for it"),
        (["--param", "faults.drop"], "--param: expected KEY=V1,V2,..."),
        (["--algorithms", "mmm"], "--algorithms: must be among robomotion, waterflow"),
        (["--jobs", "0"], "--jobs: must be at least 1, got 0"),
    ],
)
def test_bad_grid_options_exit_2_with_one_line(tmp_path: Path, args: list[str], message: str):
    """A bad --param, --algorithms or --jobs stops the sweep before any run."""
    result = sweep(*args, "--out", str(tmp_path / "out"))
    assert result.exit_code == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_the_plan_runs_sizes_then_algorithms_models_parameters_and_seeds() -> None:
    """The grid's order; Waterflow runs get convex transitions, Robomotion runs never."""
    plan = Plan.build(
        sizes=[4], seeds=[1, 2], models=["serial"], algorithms=["waterflow", "robomotion"],
        params=[("faults.drop", [0.0, 0.1])],
    )  # fmt: skip
    assert [(r.algorithm, r.params, r.seed) for r in plan.runs] == [
        (a, (("faults.drop", d),), seed)
        for a in ("waterflow", "robomotion") for d in (0.0, 0.1) for seed in (1, 2)
    ]  # fmt: skip
    for r in plan.runs:
        assert r.scenario.convex_transitions is (r.algorithm == "waterflow")
        assert r.scenario.faults.drop == dict(r.params)["faults.drop"]
    assert parse_param("runtime.latency=[0.05,0.5],[0,1]") == (
        "runtime.latency",
        [(0.05, 0.5), (0.0, 1.0)],
    )


def test_an_interrupt_stops_every_worker_and_is_raised_again() -> None:
    """run_sweep with two workers, interrupted after the first row: no process is left."""
    plan = Plan.build(sizes=[4], seeds=[1, 2, 3], models=["serial"])
    seen: list[int] = []

    def stop(rows: list[dict[str, Any]]) -> None:
        seen.append(len(rows))
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(plan, jobs=2, on_row=stop)
    assert seen == [1]
    assert multiprocessing.active_children() == []


@pytest.mark.parametrize("moment", ["as the signals are held", "during the worker's start"])
def test_a_ctrl_c_while_a_worker_starts_is_acted_on_and_stops_that_worker(
    monkeypatch: pytest.MonkeyPatch, moment: str
) -> None:
    """A SIGINT that comes while a worker is being started (signals held) is not lost: it
    reaches the sweep once the worker is listed, the sweep stops, and so does that worker.
    (It was lost when it came just after the signals were blocked: the sweep then set SIGINT
    to "ignore" for the start, which discards a pending signal, and ran on to its end.)"""
    real_mask, real_start = signal.pthread_sigmask, multiprocessing.context.SpawnProcess.start
    interrupted: list[str] = []

    def interrupt() -> None:
        if not interrupted:
            interrupted.append(moment)
            signal.raise_signal(signal.SIGINT)  # (blocked now: it waits)

    def mask(how: int, signals: Any) -> Any:
        old = real_mask(how, signals)
        if how == signal.SIG_BLOCK and moment == "as the signals are held":
            interrupt()
        return old

    def start(self: Any) -> None:
        real_start(self)
        if moment == "during the worker's start":
            interrupt()

    monkeypatch.setattr(signal, "pthread_sigmask", mask)
    monkeypatch.setattr(multiprocessing.context.SpawnProcess, "start", start)
    plan = Plan.build(sizes=[4], seeds=[1, 2], models=["serial"])
    rows: list[int] = []
    with pytest.raises(KeyboardInterrupt):
        run_sweep(plan, jobs=1, on_row=lambda done: rows.append(len(done)))
    assert interrupted == [moment]
    assert rows == []  # stopped at the first start, not after a run
    assert multiprocessing.active_children() == []
    assert not real_mask(signal.SIG_BLOCK, set()) & {signal.SIGINT, signal.SIGTERM}


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_keeps_the_finished_rows_and_no_stale_summary_or_plots(
    tmp_path: Path, signum: int
) -> None:
    """A real Ctrl-C (SIGINT), or SIGTERM, during a sweep whose --out holds an earlier
    sweep's files: exit 130 with one line, results.csv with this sweep's finished rows, none
    of the earlier summary or plots left beside them, and no worker process left running."""
    out = tmp_path / "out"
    out.mkdir()
    for name in ("summary.csv", "figure6.png", "sam.png", "param-faults.drop.png"):
        (out / name).write_text("from an earlier sweep")
    (out / "results.csv").write_text("size,model\n99,earlier\n")
    exe = Path(sys.executable).with_name("robomotion")
    proc = subprocess.Popen(
        [str(exe), "sweep", "--sizes", "4,6,8,10,12", "--seeds", "1,2", "--models", "serial",
         "--jobs", "1", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        # Wait for the first finished row, and for the worker of a later run (each run has
        # a fresh worker process: between two runs there may be none for a moment).
        deadline = time.monotonic() + 120
        workers: list[int] = []
        while time.monotonic() < deadline:
            rows = read_csv(out / "results.csv")[1] if (out / "results.csv").exists() else []
            if rows and rows[0].get("size") == "4":
                workers = [pid for pid in _children(proc.pid) if "spawn_main" in _cmdline(pid)]
                if workers:
                    break
            time.sleep(0.05)
        assert workers, "the sweep runs its run in a worker process"
        proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()  # reaps it and closes its pipes on every path
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines() == [
        f"robomotion: interrupted; {out / 'results.csv'} holds the runs that finished "
        "(--resume goes on)"
    ]
    columns, rows = read_csv(out / "results.csv")
    assert tuple(columns) == RESULT_COLUMNS and rows and rows[0]["size"] == "4"
    left = sorted(p.name for p in out.iterdir())
    assert left == ["results.csv", "sweep.json"]
    for pid in workers:
        assert not Path(f"/proc/{pid}").exists() or _zombie(pid), f"worker {pid} left running"


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return found


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] == "Z"
    except OSError:
        return True


def test_plots_take_a_mean_that_rounds_past_its_seeds(tmp_path: Path) -> None:
    """Three seeds of 0.1 have a mean a hair above 0.1: the bars are drawn, not refused."""
    plan = Plan.build(sizes=[4], seeds=[1, 2, 3], models=["serial"])
    rows = [
        {c: 0 for c in plan.columns}
        | {"size": 4, "modules": 64, "algorithm": "robomotion", "model": "serial", "seed": seed,
           "steps_per_unit": 0.1, "sam": 0.1, "messages_per_unit": 0.1, "reached": True,
           "deadlock": False}
        for seed in (1, 2, 3)
    ]  # fmt: skip
    summary = summarise(plan, rows)
    assert summary[0]["steps_per_unit_mean"] > summary[0]["steps_per_unit_max"]
    written = write_plots(plan, summary, tmp_path)
    assert {p.name for p in written} == set(PLOTS)


def test_resume_extends_a_sweep_and_keeps_the_rows_of_the_earlier_grid(tmp_path: Path) -> None:
    """A sweep extended by a size (as figure 6 is by side 80, one seed, one algorithm): the
    earlier grid's rows stay in results.csv byte for byte, the new size is run, and the
    summary, the growth line and the plots cover all of them; another --resume of the
    same extension runs nothing."""
    base = ("--seeds", "1", "--models", "serial", "--out", str(tmp_path), "--jobs", "2")
    assert sweep("--sizes", "4,6", *base).exit_code == 0
    before = (tmp_path / "results.csv").read_text().splitlines()
    result = sweep("--sizes", "8", "--seeds", "1", "--models", "serial", "--out",
                   str(tmp_path), "--resume", "--json")  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert (report["resumed"], report["kept"]) == (0, 2)
    after = (tmp_path / "results.csv").read_text().splitlines()
    assert after[: len(before)] == before  # the kept rows, byte for byte, first
    assert [r["size"] for r in report["runs"]] == [4, 6, 8]
    assert [(s["size"], s["runs"]) for s in report["summary"]] == [(4, 1), (6, 1), (8, 1)]
    assert [f["sizes"] for f in report["growth"]] == [3]
    summary = (tmp_path / "summary.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in summary[1:]] == ["4", "6", "8"]
    assert image.imread(tmp_path / "figure6.png").shape[1] > 1000
    again = sweep("--sizes", "8", "--seeds", "1", "--models", "serial", "--out",
                  str(tmp_path), "--resume", "--json")  # fmt: skip
    assert again.exit_code == 0, again.output
    assert (json.loads(again.stdout)["resumed"], json.loads(again.stdout)["kept"]) == (1, 2)
    assert (tmp_path / "results.csv").read_text().splitlines() == after


def test_resume_keeps_swept_values_of_the_earlier_grid_as_numbers(tmp_path: Path) -> None:
    """Rows of another value of a swept key are kept with the value as a number (the
    parameter plot draws them along one axis), and their group is its own line."""
    base = ("--sizes", "4", "--seeds", "1", "--models", "serial", "--out", str(tmp_path))
    assert sweep(*base, "--param", "faults.drop=0,0.1", "--jobs", "2").exit_code == 0
    result = sweep(*base, "--param", "faults.drop=0.2", "--resume", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["kept"] == 2
    assert [s["faults.drop"] for s in report["summary"]] == [0.0, 0.1, 0.2]
    assert image.imread(tmp_path / "param-faults.drop.png").shape[1] > 1000


def test_a_stopped_worker_ends_its_run_and_its_monitor_process_cleanly() -> None:
    """A sweep's worker is not daemonic (a large run starts a monitor process of its own), and
    stopping it (an interrupted sweep) ends its run through the run's own clean-up: it exits
    with 128 + SIGTERM, not killed, and leaves no process of its own behind."""
    from robomotion_actors.runs import sweep as sweep_module
    from robomotion_actors.runs.scenario import Scenario

    scenario = Scenario.from_dict(
        {"world": {"size": 30}, "run": {"monitor_every": 10, "max_steps": 400}}
    )
    spawn = multiprocessing.get_context("spawn")
    conn, worker = sweep_module._start(spawn, scenario)
    try:
        assert worker.daemon is False
        deadline = time.monotonic() + 120
        monitors: list[int] = []
        while time.monotonic() < deadline and not monitors:  # its run has started its checks
            monitors = [c for c in _children(worker.pid) if "spawn_main" in _cmdline(c)]
            time.sleep(0.05)
        assert monitors, "a run of 27,000 modules checks in a process of its own"
    finally:
        sweep_module._stop(conn, worker)
    assert worker.exitcode == 128 + signal.SIGTERM
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and Path(f"/proc/{monitors[0]}").exists():
        time.sleep(0.05)
    assert not Path(f"/proc/{monitors[0]}").exists() or "spawn_main" not in _cmdline(monitors[0])
