"""CLI command bodies, one module per command; `advgrasp_xsim.cli` registers them on the typer app."""
