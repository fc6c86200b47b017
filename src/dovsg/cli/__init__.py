"""The ``dovsg`` command.

Each command lives in its own module under ``dovsg.cli`` and registers itself on :data:`app`
(or on a sub-app such as :data:`bench_app`). Heavy imports happen inside the commands so that
``dovsg --help`` stays fast. With ``--json`` a command writes exactly one JSON document to
stdout; logs, progress and warnings go to stderr.
"""

from __future__ import annotations

import sys

import click
import typer

from dovsg.cli.common import err_console, setup_logging
from dovsg.errors import DovsgError

app = typer.Typer(
    name="dovsg",
    help="Dynamic open-vocabulary 3-D scene graphs for long-term mobile manipulation.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
bench_app = typer.Typer(help="Benchmarks: each writes JSON (--json OUT) and a Markdown table.")
app.add_typer(bench_app, name="bench")


@app.callback()
def _root(
    ctx: typer.Context,
    config: str = typer.Option(None, "--config", "-c", help="YAML/TOML/JSON config file."),
    overrides: list[str] = typer.Option(
        [], "--set", "-s", help="Override a parameter: section.key=value (repeatable)."
    ),
    verbose: int = typer.Option(0, "--verbose", "-v", count=True, help="More logging."),
) -> None:
    setup_logging(verbose)
    ctx.obj = {"config_path": config, "overrides": list(overrides)}


# Command modules register themselves on import.
from dovsg.cli import (  # noqa: E402,F401
    config_cmd,
    demo_cmd,
    geometry_cmd,
    info_cmd,
    longterm_cmd,
    map_cmd,
    memory_cmd,
    models_cmd,
    nav_cmd,
    plan_cmd,
    reloc_cmd,
    robot_cmd,
    run_cmd,
    sim_cmd,
    update_cmd,
)


def main(argv: list[str] | None = None) -> int:
    """Entry point: DovsgError becomes a one-line message and exit status 2."""
    try:
        rc = app(args=argv, prog_name="dovsg", standalone_mode=False)
    except DovsgError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        return 2
    except click.exceptions.Abort:
        err_console.print("aborted")
        return 130
    except click.exceptions.ClickException as exc:
        exc.show(file=sys.stderr)
        return exc.exit_code
    return rc if isinstance(rc, int) else 0


def entry() -> None:
    sys.exit(main())
