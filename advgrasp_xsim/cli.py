"""The `advgrasp-xsim` command line: a thin typer app; command bodies live in advgrasp_xsim.commands.

Every user error (UserError) ends in a one-line message on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import sys

import typer

from advgrasp_xsim.commands import attack, bench, demo, metrics, report, trial, xsim
from advgrasp_xsim.errors import UserError

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="Physical adversarial attacks on robotic grasps, verified across physics engines.")


@app.callback()
def _root() -> None:
    """Physical adversarial attacks on robotic grasps, verified across physics engines."""


app.command("metrics")(metrics.command)
app.command("attack")(attack.command)
app.command("trial")(trial.command)
app.command("xsim")(xsim.command)
app.command("demo")(demo.command)
app.command("report")(report.command)
app.add_typer(bench.app, name="bench")


def main() -> None:
    """Console-script entry point."""
    try:
        app(standalone_mode=True)
    except UserError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
