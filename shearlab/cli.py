"""The `shearlab` command line (typer).

Each command is a thin wrapper: it parses options, calls the package's Python API and turns
the package's input errors (``shearlab.errors.InputError``) into one line on stderr and exit
status 2.
"""

from __future__ import annotations

import typer

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="shearlab: a virtual Schulze ring shear laboratory for cohesive bulk solids.",
)


@app.callback()
def _main() -> None:
    """shearlab: a virtual Schulze ring shear laboratory for cohesive bulk solids."""


from shearlab.calibrate_cli import calibrate_command  # noqa: E402
from shearlab.chute_cli import chute_command  # noqa: E402
from shearlab.material_cli import validate_command  # noqa: E402
from shearlab.report.cli_evaluate import evaluate_command  # noqa: E402
from shearlab.run_cli import run_command  # noqa: E402
from shearlab.status_cli import status_command  # noqa: E402
from shearlab.study_cli import study_command  # noqa: E402

app.command("run")(run_command)
app.command("validate")(validate_command)
app.command("evaluate")(evaluate_command)
app.command("study")(study_command)
app.command("calibrate")(calibrate_command)
app.command("chute")(chute_command)
app.command("status")(status_command)
