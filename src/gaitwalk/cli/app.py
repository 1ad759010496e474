"""The ``gaitwalk`` command: a thin typer shell over :mod:`gaitwalk.gaitlib` and :mod:`gaitwalk.io`."""

from __future__ import annotations

import typer

from gaitwalk import __version__
from gaitwalk.cli.check import check_command
from gaitwalk.cli.crowd import crowd_command
from gaitwalk.cli.curves import curves_command, diff_command
from gaitwalk.cli.plot import plot_command
from gaitwalk.cli.prepare import prepare_command
from gaitwalk.cli.preview import preview_command
from gaitwalk.cli.synth import synth_command

app = typer.Typer(
    name="gaitwalk",
    help="Turn one example walk into walking along any path, at any speed, with no foot skate.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="rich",
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"gaitwalk {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    """Turn one example walk into walking along any path, at any speed, with no foot skate.

    [bold]gaitwalk prepare[/] canonicalises a clip, [bold]gaitwalk synth[/] walks it along a trajectory.
    """


app.command("prepare")(prepare_command)
app.command("synth")(synth_command)
app.command("crowd")(crowd_command)
app.command("check")(check_command)
app.command("preview")(preview_command)
app.command("plot")(plot_command)
app.command("curves")(curves_command)
app.command("diff")(diff_command)


def main() -> None:
    app()
