"""The ``robomotion`` command.

robomotion run [SCENARIO] [options]   one scenario, progress bar and summary table
robomotion sweep [options]            the cube test over sizes x seeds x models: CSV and plots
robomotion soak [options]             many seeded faulty runs: safety, then liveness
robomotion trace verify PATH          replay a trace against SPEC 2 and SPEC 3
robomotion trace render PATH          a picture of a trace at one step; an HTML 3D replay
robomotion serve authority|host|router  the processes of a multi-host run over Zenoh
robomotion control reverse [SCENARIO] REVERSE-DIRECTION sent live to a wall-clock run
robomotion bench ...                  benchmarks (``cli/bench.py``, loaded on use)
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

import typer
from typer.core import TyperGroup

try:  # recent typer vendors click (no public alias of these); older releases use click
    from typer._click.exceptions import ClickException, NoArgsIsHelpError
except ImportError:  # pragma: no cover - depends on the installed typer
    from click.exceptions import ClickException, NoArgsIsHelpError  # type: ignore

from . import control as control_cmd
from . import render as render_cmd
from . import run as run_cmd
from . import serve as serve_cmd
from . import soak as soak_cmd
from . import sweep as sweep_cmd
from . import trace as trace_cmd
from .common import fail


def one_line_errors(call: Callable[[], Any], standalone_mode: bool = True) -> Any:
    """Run a click command's ``main`` (given as ``call``, in non-standalone mode) so that
    its usage errors come out as one line ``robomotion: ...`` with their exit code."""
    try:
        result = call()
    except NoArgsIsHelpError as e:  # a bare group: its help, as asked
        e.show()
        result = e.exit_code
    except ClickException as e:
        message = " ".join(e.format_message().split())
        context = getattr(e, "ctx", None)
        where = f" ({context.command_path})" if context is not None else ""
        sys.stderr.write(f"robomotion: {message}{where}\n")
        result = e.exit_code
    except typer.Abort:  # Ctrl-C or end of input at a prompt
        sys.stderr.write("robomotion: interrupted\n")
        result = 130
    if not standalone_mode:
        return result
    sys.exit(result if isinstance(result, int) else 0)


class OneLineErrors(TyperGroup):
    """The command line's own usage errors (``--size abc``, an unknown option or
    command) as one line ``robomotion: ...`` on stderr with exit 2, like every
    other bad input, instead of click's boxed usage text."""

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        parent = super()
        return one_line_errors(
            lambda: parent.main(*args, standalone_mode=False, **kwargs), standalone_mode
        )


app = typer.Typer(
    cls=OneLineErrors,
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
app.add_typer(serve_cmd.app, name="serve")
app.add_typer(control_cmd.app, name="control")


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
    one_line_errors(
        lambda: group.main(args=ctx.args, prog_name="robomotion bench", standalone_mode=False)
    )


def main() -> None:
    """The console-script entry point."""
    app()


if __name__ == "__main__":
    main()
