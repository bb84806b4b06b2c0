"""The robustness harness: find every command on the typer app, build its generic bad-input cases, run a
case in-process through the CLI's real error path (`advgrasp_xsim.cli.run`, the function `main` calls) and
check the promise: exit code 2, exactly one `error: ...` line on stderr (no traceback, no warning, no
panel), and no file left behind in the case's folder.

Commands are discovered from the app itself (`typer.main.get_command`, walking sub-groups), so a command
registered in `advgrasp_xsim/cli.py` is covered by the generic cases without touching this file. What the
harness needs to know about a new command is only how to fill its *required* options with valid values
(`VALID_VALUES`, by flag; `test_every_required_option_has_a_valid_value` fails and names the flag when one
is missing); see tests/robustness/README.md.
"""

from __future__ import annotations

import io
import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path

import typer.main

from advgrasp_xsim import cli

#: A case that takes longer than this was probably accepted and is doing real work: a failure, not a hang.
CASE_TIMEOUT_S = 30

#: Valid values for required options (and options the cases need set), by flag. `{tmp}` is the case's
#: folder. A new command with a new required option adds its flag here.
VALID_VALUES: dict[str, str] = {
    "--object": "builtin:box",
    "--out": "{tmp}/out",
    "--metric": "mingf",
    "--engine": "pybullet",
    "--method": "advgrasp",
    "--grasp": str(Path(__file__).resolve().parent / "data" / "box_grasp.json"),  # a two-finger grasp on builtin:box
    "--suite": str(Path(__file__).resolve().parents[2] / "suites" / "advgrasp20.json"),  # the shipped suite
    "--store": "{tmp}/run.sqlite",  # bench run creates it; status / export / report refuse it as missing
}

#: Valid values for required positional arguments, by their name (`suite grasp FILE OBJECT FAMILY RANK`), so a
#: case reaches the option it is about. The shipped suite's first object and grasp.
VALID_ARGUMENTS: dict[str, str] = {
    "file": str(Path(__file__).resolve().parents[2] / "suites" / "advgrasp20.json"),
    "object": "cracker_box",
    "family": "dexnet",
    "rank": "1",
    "name": "paper",  # profiles show NAME
}

#: Options whose value is one of a fixed set of names: an unknown name must be refused.
CHOICE_FLAGS = {"--method", "--engine", "--engines", "--metric", "--metrics", "--mode", "--fingertip", "--gripper",
                "--gripper-model",
                "--properties", "--profile"}

#: Plain (not `advgrasp_xsim.commands.options`) path options that name a folder the command writes; the
#: others must exist and be readable. Options made with `out_dir_option` / `out_file_option` are recognised
#: by their parser, whatever their flag.
OUTPUT_PATH_FLAGS = {"--out"}

#: Malformed values by option kind.
BAD_FLOATS = ("abc", "nan", "inf", "-inf", "1e999", "")
#: ... and "10**30": every count must have an upper bound (the cost of a request is checked before it runs).
BAD_INTS = ("abc", "1.5", "nan", "1e3", "", "1" + "0" * 30)
BAD_VECTORS = ("1,2", "nan,0,-9.81", "0,0,0", "1e308,0,0", "a,b,c", "")
BAD_CHOICE = "__no_such_choice__"


@dataclass(frozen=True)
class OptionInfo:
    flag: str
    kind: str  # float, int, vector, path (input), dir / outfile (output), choice, text, flag
    required: bool


@dataclass(frozen=True)
class CommandInfo:
    path: tuple[str, ...]  # e.g. ("attack",) or ("suite", "build")
    options: tuple[OptionInfo, ...]
    arguments: tuple[str, ...] = ()  # required positional arguments, by name, in order

    @property
    def name(self) -> str:
        return " ".join(self.path)

    def option(self, flag: str) -> OptionInfo | None:
        return next((o for o in self.options if o.flag == flag), None)

    def has(self, flag: str) -> bool:
        return self.option(flag) is not None


def _kind(param) -> str:
    """Classify an option by its parser name (advgrasp_xsim.commands.options), else its annotation."""
    if getattr(param, "is_flag", False) or getattr(param, "count", False):
        return "flag"
    flag = param.opts[0]
    td = getattr(param, "type_descriptor", None)
    info = getattr(td, "parameter_info", None)
    parser = getattr(info, "parser", None)
    pname = getattr(parser, "__name__", "") if parser is not None else ""
    ann = getattr(td, "annotation", None)
    if ann is None and hasattr(param, "type"):  # plain click
        pname = getattr(param.type, "name", "").upper()
    if pname == "OUTDIR":
        return "dir"
    if pname == "OUTFILE":
        return "outfile"
    if flag in OUTPUT_PATH_FLAGS:
        return "dir"
    if pname == "FLOAT" or ann is float:
        return "float"
    if pname == "INTEGER" or ann is int:
        return "int"
    if pname == "X,Y,Z":
        return "vector"
    if pname in ("DIR", "PATH", "FILE") or ann is Path:
        return "path"
    if flag in CHOICE_FLAGS or getattr(parser, "choices", None):
        return "choice"
    return "text"


def discover(app: typer.Typer = cli.app) -> list[CommandInfo]:
    """Every leaf command of the app (sub-groups walked), with its options classified."""
    root = typer.main.get_command(app)
    found: list[CommandInfo] = []

    def walk(group, path: tuple[str, ...]) -> None:
        for name in sorted(group.commands):
            cmd = group.commands[name]
            if hasattr(cmd, "commands"):
                walk(cmd, (*path, name))
                continue
            opts = tuple(OptionInfo(p.opts[0], _kind(p), bool(p.required))
                         for p in cmd.params if getattr(p, "opts", None) and p.opts[0].startswith("--")
                         and p.opts[0] != "--help")
            args = tuple(p.name for p in cmd.params if not getattr(p, "opts", [""])[0].startswith("-")
                         and p.required)
            found.append(CommandInfo((*path, name), opts, args))

    walk(root, ())
    return found


def missing_valid_values(commands: list[CommandInfo]) -> list[str]:
    """'command --flag' for every required option that VALID_VALUES cannot fill (and 'command NAME' for every
    required argument that VALID_ARGUMENTS cannot)."""
    return ([f"{c.name} {o.flag}" for c in commands for o in c.options if o.required and o.flag not in VALID_VALUES]
            + [f"{c.name} {a}" for c in commands for a in c.arguments if a not in VALID_ARGUMENTS])


def commands_with(flag: str) -> list[CommandInfo]:
    """The discovered commands that take `flag`."""
    return [c for c in COMMANDS if c.has(flag)]


def base_args(cmd: CommandInfo, tmp: Path, drop: str | None = None) -> list[str]:
    """The command's path, valid required arguments and valid values for its required options (except `drop`)."""
    args = [*cmd.path, *(VALID_ARGUMENTS[a] for a in cmd.arguments if a in VALID_ARGUMENTS)]
    for o in cmd.options:
        if o.required and o.flag != drop and o.flag in VALID_VALUES:
            args += [o.flag, VALID_VALUES[o.flag].format(tmp=tmp)]
    return args


def with_option(args: list[str], flag: str, value: str) -> list[str]:
    """`args` with `flag` set to `value` (replacing a value given already)."""
    out = list(args)
    if flag in out:
        i = out.index(flag)
        del out[i:i + 2]
    return [*out, flag, value]


@dataclass
class Outcome:
    code: int
    stdout: str
    stderr: str
    left_behind: list[str] = field(default_factory=list)


class CaseTimeout(Exception):
    pass


@contextmanager
def _alarm(seconds: int) -> Iterator[None]:
    def fire(signum, frame):
        raise CaseTimeout(f"the case ran for more than {seconds} s: the bad input was probably accepted")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def invoke(args: list[str], tmp: Path) -> Outcome:
    """Run the CLI in-process on `args` with `tmp` as the working folder; report what it left there."""
    before = _tree(tmp)
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(tmp)
    try:
        with redirect_stdout(out), redirect_stderr(err), _alarm(CASE_TIMEOUT_S):
            code = cli.run(args)
    finally:
        os.chdir(cwd)
    left = sorted(_tree(tmp) - before)
    return Outcome(code, out.getvalue(), err.getvalue(), left)


def assert_one_line_error(o: Outcome, args: list[str], mentions: str | tuple[str, ...] | None = None) -> str:
    """The promise for bad input; returns the error line."""
    lines = [ln for ln in o.stderr.splitlines() if ln.strip()]
    where = f"advgrasp-xsim {' '.join(args)}"
    assert o.code == 2, f"{where}: exit {o.code}, expected 2; stderr: {o.stderr!r}; stdout: {o.stdout[:300]!r}"
    assert len(lines) == 1 and lines[0].startswith("error: "), f"{where}: stderr is not one error line: {o.stderr!r}"
    assert "Traceback" not in o.stderr and "Warning" not in o.stderr, f"{where}: {o.stderr!r}"
    assert not o.left_behind, f"{where}: left files behind: {o.left_behind}"
    if mentions is not None:
        alts = (mentions,) if isinstance(mentions, str) else tuple(m for m in mentions if m)
        assert any(m in lines[0] for m in alts), f"{where}: the error mentions none of {alts!r}: {lines[0]!r}"
    return lines[0]


COMMANDS = discover()
