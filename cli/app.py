"""The ``robomotion`` command.

robomotion run [SCENARIO] [options]   one scenario, progress bar and summary table
robomotion sweep [options]            the cube test over sizes x seeds x models: CSV and plots
robomotion soak [options]             many seeded faulty runs: safety, then liveness
robomotion trace verify PATH          replay a trace against SPEC 2 and SPEC 3
robomotion trace render PATH          a picture of a trace at one step; an HTML 3D replay
robomotion bench ...                  benchmarks (``cli/bench.py``, loaded on use)
"""

from __future__ import annotations

import importlib

import typer

from . import render as render_cmd
from . import run as run_cmd
from . import soak as soak_cmd
from . import sweep as sweep_cmd
from . import trace as trace_cmd
from .common import fail

app = typer.Typer(
    name="robomotion",
    help="Simulator of the Robomotion locomotion algorithm for lattice modular robots.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command("run")(run_cmd.run)
app.command("sweep")(sweep_cmd.sweep)
app.command("soak")(soak_cmd.soak)
trace_cmd.app.command("render")(render_cmd.render)
app.add_typer(trace_cmd.app, name="trace")


@app.command(
    "bench",
    context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    add_help_option=False,
)
def bench(ctx: typer.Context) -> None:
    """Benchmarks, from cli/bench.py (see robomotion bench --help)."""
    # cli/bench.py is imported only when asked for, so that `run` and `trace` start
    # fast and keep working if it is missing or broken.
    try:
        module = importlib.import_module("cli.bench")
    except ModuleNotFoundError as e:
        if e.name != "cli.bench":
            fail(f"bench is unavailable: {e}")
        fail("bench is not available in this installation (no cli/bench.py)")
    except Exception as e:  # any failure of that module must not take run and trace down
        fail(f"bench is unavailable: cli/bench.py failed to load: {type(e).__name__}: {e}")
    group = typer.main.get_command(module.app)
    group.main(args=ctx.args, prog_name="robomotion bench", standalone_mode=True)


def main() -> None:
    """The console-script entry point."""
    app()


if __name__ == "__main__":
    main()
