"""The `advgrasp-xsim` command line: a thin typer app; command bodies live in advgrasp_xsim.commands.

Every user error ends in a one-line `error: ...` message on stderr and exit code 2, never a traceback:
UserError from a command body, and typer's own usage errors (a missing option, `--mass abc`, an unknown
option) alike; the formatting lives in `advgrasp_xsim.commands.entry` so every command shares it.
"""

from __future__ import annotations

import sys

import typer

from advgrasp_xsim.commands import (attack, bench, check, demo, dnn, doctor, entry, gripper, metrics, profiles, report,
                                    suite,
                                    trial, xsim)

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
app.command("check")(check.command)
app.add_typer(suite.app, name="suite")
app.add_typer(dnn.app, name="dnn")
app.command("report")(report.command)
app.add_typer(bench.app, name="bench")
app.add_typer(gripper.app, name="gripper")
app.command("doctor")(doctor.command)
app.add_typer(profiles.app, name="profiles")


def run(argv: list[str] | None = None) -> int:
    """Run the app on `argv` (default sys.argv[1:]) and return the exit code; errors become one line."""
    return entry.run_app(app, argv)


def main() -> None:
    """Console-script entry point."""
    sys.exit(run())


if __name__ == "__main__":
    main()
