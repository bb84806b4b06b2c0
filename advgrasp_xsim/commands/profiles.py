"""`advgrasp-xsim profiles`: the named physics profiles, one line each; `profiles show NAME`: one in full."""

from __future__ import annotations

import typer

from advgrasp_xsim.commands import common
from advgrasp_xsim.profiles import DEFAULT_PROFILE, PROFILES, get_profile

app = typer.Typer(no_args_is_help=False, invoke_without_command=True,
                  help="List the named physics profiles (`profiles show NAME` prints one in full).")


@app.callback()
def listing(ctx: typer.Context) -> None:
    """List the named physics profiles, one line each (name, contact geometry, friction, torsion, hash)."""
    if ctx.invoked_subcommand is not None:
        return
    for p in PROFILES.values():
        typer.echo(p.summary() + ("  (bench run's default)" if p.name == DEFAULT_PROFILE else ""))


@app.command("show")
def show(name: str = typer.Argument(..., help="profile name (see `advgrasp-xsim profiles`)"),
         json: bool = common.JsonOpt) -> None:
    """Print one profile in full: every field, the contact friction it gives and its hash."""
    p = get_profile(name, "profiles show")
    data = {**p.model_dump(mode="json"), "contact_mu": p.contact_mu, "sha256_16": p.sha}
    if json:
        common.print_json(data)
        return
    width = max(len(k) for k in data)
    for k, v in data.items():
        typer.echo(f"{k.ljust(width)}  {v}")

