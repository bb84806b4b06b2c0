"""The harness itself: it finds commands in sub-apps and recognises the shared option types, so commands
merged later (e.g. `suite build`, `bench run`) are covered by the generic cases without edits here."""

from __future__ import annotations

import io
from contextlib import redirect_stderr
from pathlib import Path

import typer

from advgrasp_xsim.commands import entry, options

from .harness import discover


def _toy_app() -> typer.Typer:
    app = typer.Typer()
    sub = typer.Typer()

    @app.callback()
    def _root() -> None:
        """toy"""

    @sub.command("build")
    def build(
        size: float = options.float_option(1.0, "--size", help="m", gt=0.0, le=2.0),
        count: int = options.int_option(3, "--count", help="n", ge=1, le=10),
        seed: int = options.seed_option(),
        to: Path = options.out_file_option(..., "--to", help="written"),
        into: Path = options.out_dir_option(..., "--into", help="written"),
        spec: Path = options.input_file_option(..., "--spec", help="read"),
        how: str = options.choice_option("a", "--how", choices=("a", "b"), help="a or b"),
        g: str = options.vector3_option("0,0,-9.81", "--g", help="m/s^2", min_norm=0.01),
        loud: bool = typer.Option(False, "--loud", help="flag"),
    ) -> None:
        """toy build"""

    app.add_typer(sub, name="suite")
    return app


def test_commands_in_sub_apps_are_found_and_their_options_classified():
    (cmd,) = discover(_toy_app())
    assert cmd.path == ("suite", "build")
    kinds = {o.flag: o.kind for o in cmd.options}
    assert kinds == {"--size": "float", "--count": "int", "--seed": "int", "--to": "outfile", "--into": "dir",
                     "--spec": "path", "--how": "choice", "--g": "vector", "--loud": "flag"}
    assert {o.flag for o in cmd.options if o.required} == {"--to", "--into", "--spec"}


def test_the_shared_error_path_turns_each_kind_into_one_line(tmp_path):
    app = _toy_app()
    spec = tmp_path / "s.json"
    spec.write_text("{}")
    base = ["suite", "build", "--to", str(tmp_path / "r.md"), "--into", str(tmp_path / "o"), "--spec", str(spec)]
    for extra, fragment in ((["--size", "inf"], "--size must be a finite number"),
                            (["--size", "3"], "<= 2"), (["--count", "0"], ">= 1"), (["--how", "c"], "--how"),
                            (["--g", "0,0,0"], "--g"), (["--spec", str(tmp_path / "none")], "file not found"),
                            (["--to", str(tmp_path)], "is a directory"), (["--into", ""], "empty")):
        err = io.StringIO()
        with redirect_stderr(err):
            code = entry.run_app(app, [*base, *extra])
        lines = err.getvalue().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], (extra, lines)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_required_positional_arguments_are_found_and_filled_first():
    """`suite grasp FILE OBJECT FAMILY RANK --out`: a case about --out must reach --out, so the arguments are
    filled from VALID_ARGUMENTS before the options."""
    from .harness import COMMANDS, VALID_ARGUMENTS, base_args, missing_valid_values

    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """toy"""

    @app.command("pick")
    def pick(file: Path = typer.Argument(..., help="read"), rank: int = typer.Argument(..., help="n"),
             out: Path = options.out_file_option(..., "--out", help="written")) -> None:
        """toy pick"""

    (cmd,) = discover(app)
    assert cmd.arguments == ("file", "rank") and [o.flag for o in cmd.options] == ["--out"]
    assert base_args(cmd, Path("/t"), drop="--out") == ["pick", VALID_ARGUMENTS["file"], VALID_ARGUMENTS["rank"]]
    grasp = next(c for c in COMMANDS if c.path == ("suite", "grasp"))
    assert grasp.arguments == ("file", "object", "family", "rank") and not missing_valid_values([grasp])
