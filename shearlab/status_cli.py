"""``shearlab status [FOLDER ...]``: where the runs below the folders stand."""

from __future__ import annotations

from pathlib import Path

import typer

from shearlab.errors import InputError
from shearlab.run_cli import _fail


def status_command(
    folders: list[Path] = typer.Argument(None, help="folders of runs: a run's, a study's, a calibration's "
                                                     "(default: runs)"),
    csv: Path = typer.Option(None, help="also write the table to this CSV file"),
) -> None:
    """List the runs below the folders: finished, or how far an unfinished one got."""
    from shearlab.status import run_status, status_lines

    try:
        table = run_status(*(folders or [Path("runs")]))
    except InputError as error:
        _fail(str(error))
    for line in status_lines(table):
        typer.echo(line)
    if csv is not None:
        table.to_csv(csv, index=False)
