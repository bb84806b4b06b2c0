"""The one error path of the CLI: how a run ends, shared by every command registered on the typer app.

- A UserError (raised by a command body or a validated option) -> `error: <message>`, exit 2.
- A usage error of typer/click (missing option, `--mass abc`, unknown option, bad choice) -> the same one
  line, exit 2, no boxed panel; `advgrasp-xsim` with no arguments prints the help (exit 0).
- Python warnings raised while a command runs are collected: when the run ends in an error they are
  dropped (the error line says what went wrong); after a successful run each distinct one is printed as a
  single `warning: ...` line. Fixing the cause (validating input before numpy sees it) stays the rule;
  this only keeps stderr to one line per message.
"""

from __future__ import annotations

import re
import sys
import warnings
from typing import Any

import typer

from advgrasp_xsim.errors import UserError

try:  # typer >= 0.20 vendors click
    from typer._click.exceptions import ClickException, NoArgsIsHelpError
except ImportError:  # pragma: no cover - older typer on the real click
    from click.exceptions import ClickException  # type: ignore[assignment]  # the same class, older typer
    from click.exceptions import NoArgsIsHelpError  # type: ignore[assignment]

EXIT_USER_ERROR = 2


def one_line(text: str) -> str:
    """Collapse whitespace (newlines included) so a message is exactly one line."""
    return re.sub(r"\s+", " ", str(text)).strip()


def _usage_message(err: ClickException) -> str:
    msg = one_line(err.format_message())
    msg = msg.replace("Value error, ", "")
    ctx = getattr(err, "ctx", None)
    if ctx is not None and getattr(ctx, "command_path", None):
        msg += f" (see '{ctx.command_path} --help')"
    return msg


def error_exit(message: str) -> int:
    """Print the one error line and return the user-error exit code."""
    sys.stderr.write(f"error: {one_line(message)}\n")
    sys.stderr.flush()
    return EXIT_USER_ERROR


def run_app(app: typer.Typer, argv: list[str] | None = None) -> int:
    """Run `app` on argv; return the exit code. Only genuine bugs escape as tracebacks."""
    args = sys.argv[1:] if argv is None else list(argv)
    with warnings.catch_warnings(record=True) as caught:  # the active filters still decide what is recorded
        try:
            rv: Any = app(args=args, prog_name="advgrasp-xsim", standalone_mode=False)
        except NoArgsIsHelpError as err:
            sys.stdout.write(err.format_message() + "\n")
            return 0
        except ClickException as err:
            return error_exit(_usage_message(err))
        except UserError as err:
            return error_exit(str(err))
        except RecursionError:
            return error_exit("input nested too deeply to process (RecursionError)")
        except typer.Abort:
            return error_exit("aborted")
        except KeyboardInterrupt:
            sys.stderr.write("error: interrupted\n")
            return 130
        except BrokenPipeError:
            return 1
    seen: set[str] = set()
    for w in caught:
        text = one_line(f"{w.category.__name__}: {w.message}")
        if text not in seen:
            seen.add(text)
            sys.stderr.write(f"warning: {text}\n")
    return rv if type(rv) is int else 0  # typer returns an Exit's code; commands themselves return None
