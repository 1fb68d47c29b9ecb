"""Command-line interface: thin faces over the library; every error becomes one line.

Exit codes: 0 measured; 1 some files of a batch failed; 2 usage error; 3 no marker (or no
usable plane); 4 unreadable input; 5 no object found; 6 an output could not be written;
130 interrupted.
"""

from __future__ import annotations

import importlib
import os
import sys
import traceback
from typing import Any

import click

from ..errors import PhotorulerError


def one_line(text: str) -> str:
    """Collapse a message to one line."""
    return " ".join(str(text).split())


# each command's module, imported only when that command runs or help lists them (click's
# "lazily loading subcommands"): ``measure`` then skips the printables' PDF, SVG and font
# imports, a twentieth of a single photo's run
_COMMANDS = {
    "measure": "measure",
    "demo": "demo",
    "marker": "printables",
    "mat": "printables",
    "board": "printables",
    "calibrate": "calibrate",
}


class PhotorulerGroup(click.Group):
    """A click group whose every failure is reported as one ``Error: ...`` line, and whose
    commands are imported when first asked for."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *_COMMANDS})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in _COMMANDS:
            module = importlib.import_module(f"{__name__}.{_COMMANDS[cmd_name]}")
            self.add_command(getattr(module, cmd_name))
        return super().get_command(ctx, cmd_name)

    def main(
        self,
        args: Any = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        debug = "--debug" in argv or os.environ.get("PHOTORULER_DEBUG") == "1"
        try:
            rv = super().main(
                args=argv, prog_name=prog_name or "photoruler", standalone_mode=False, **extra
            )
        except click.exceptions.Exit as e:
            sys.exit(e.exit_code)
        except click.Abort:
            click.echo("Error: interrupted", err=True)
            sys.exit(130)
        except KeyboardInterrupt:
            click.echo("Error: interrupted", err=True)
            sys.exit(130)
        except click.UsageError as e:
            cmd = e.ctx.command_path if e.ctx is not None else "photoruler"
            click.echo(f"Error: {one_line(e.format_message())} (see '{cmd} --help')", err=True)
            sys.exit(2)
        except click.ClickException as e:
            click.echo(f"Error: {one_line(e.format_message())}", err=True)
            sys.exit(e.exit_code)
        except PhotorulerError as e:
            if debug:
                traceback.print_exc()
            click.echo(f"Error: {one_line(str(e))}", err=True)
            sys.exit(e.exit_code)
        except OSError as e:
            if debug:
                traceback.print_exc()
            click.echo(f"Error: {one_line(str(e))}", err=True)
            sys.exit(4)
        except Exception as e:  # last resort: never a traceback unless asked for
            if debug:
                traceback.print_exc()
            click.echo(
                f"Error: internal error ({type(e).__name__}): {one_line(str(e))} "
                "(run with --debug for the traceback)",
                err=True,
            )
            sys.exit(1)
        if isinstance(rv, int) and standalone_mode:
            sys.exit(rv)
        if standalone_mode:
            sys.exit(0)
        return rv


def _show_version(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    """``--version``: the installed version, looked up only when asked (see
    ``photoruler.__getattr__``), as click's own version option prints it."""
    if not value or ctx.resilient_parsing:
        return
    import photoruler

    click.echo(f"photoruler, version {photoruler.__version__}")
    ctx.exit()


@click.group(cls=PhotorulerGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option(
    "--version",
    is_flag=True,
    is_eager=True,
    expose_value=False,
    callback=_show_version,
    help="Show the version and exit.",
)
@click.option("--debug", is_flag=True, help="Show the traceback of an error.")
def cli(debug: bool) -> None:
    """Measure real objects in ordinary photos with a printed ArUco marker.

    Print a marker (photoruler marker), lay it beside the objects, take a photo from any
    angle, and run: photoruler measure photo.jpg --marker-size 50
    """


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``photoruler`` command."""
    cli.main(args=argv)
