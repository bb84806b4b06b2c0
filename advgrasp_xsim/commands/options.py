"""Validated command-line option types, shared by every command: numbers are checked where they enter.

Each factory returns a `typer.Option` whose parser rejects what the command could not use with a UserError
naming the flag and the limit (one `error:` line, exit 2), before the command body runs, so before any mesh
is built or engine started:

- `float_option(default, "--flag", help=..., gt=0, le=1000)`: a finite float in a range (nan, inf, 1e999
  and "abc" are refused);
- `int_option(default, "--flag", help=..., ge=1, le=1000)`: an integer in a range;
- `seed_option(help=...)`: a seed in 0 .. 2**32 - 1 (numpy's generators take no negative seeds);
- `field_option(Model, "field", "--flag", help=...)`: a float or int option whose bounds and "(default ...)"
  come from a pydantic model's field, so the command cannot drift from the model;
- `vector3_option(default, "--flag", help=..., min_norm=..., max_norm=...)`: "x,y,z", finite, norm in range;
- `input_file_option(default, "--grasp", help=...)`: an input file that exists and can be read;
- `out_dir_option(default, "--out", help=...)`: an output folder that can be written
  (`advgrasp_xsim.outputs.check_out_dir`: not empty, not a file, a writable place); write into it with
  `advgrasp_xsim.outputs.atomic_dir` so a failed run leaves nothing behind;
- `out_file_option(default, "--out", help=...)`: an output file, the same for one file
  (`check_out_file`, write with `advgrasp_xsim.outputs.atomic_file`);
- `choice_option(default, "--flag", choices=..., help=...)`: one of a fixed set of names;
- `names_option(default, "--flag", choices=..., help=...)`: a comma-separated list of such names (at least one);
- `check_store_file(path, "--store", must_exist=...)`: a results store (SQLite) to read, or to create/resume.

The ranges are appended to the help text, so `--help` and docs/CLI.md state them. New commands should take
their numeric and output options from here; the robustness harness (tests/robustness) then covers them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from types import EllipsisType
from typing import Any

import typer
from pydantic import BaseModel

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.outputs import check_out_dir, check_out_file

SEED_MAX = 2**32 - 1


def _fmt(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _range_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    parts = []
    if gt is not None:
        parts.append(f"> {_fmt(gt)}")
    if ge is not None:
        parts.append(f">= {_fmt(ge)}")
    if lt is not None:
        parts.append(f"< {_fmt(lt)}")
    if le is not None:
        parts.append(f"<= {_fmt(le)}")
    return ", ".join(parts)


def check_range(value: float, what: str, gt: float | None = None, ge: float | None = None,
                lt: float | None = None, le: float | None = None) -> float:
    """`value` if finite and within the bounds, else a UserError naming `what` and the limit."""
    if not math.isfinite(value):
        raise UserError(f"{what} must be a finite number, got {value}")
    rng = _range_text(gt, ge, lt, le)
    if ((gt is not None and not value > gt) or (ge is not None and not value >= ge)
            or (lt is not None and not value < lt) or (le is not None and not value <= le)):
        raise UserError(f"{what} must be {rng}, got {_fmt(value)}")
    return value


def finite_float(flag: str, gt: float | None = None, ge: float | None = None, lt: float | None = None,
                 le: float | None = None) -> Callable[[Any], float]:
    """A typer parser for `flag`: text -> finite float within the bounds, else a UserError naming the flag."""

    def parse(text: Any) -> float:
        if isinstance(text, float | int) and not isinstance(text, bool):
            value = float(text)
        else:
            try:
                value = float(str(text).strip())
            except ValueError:
                raise UserError(f"{flag} needs a number, got {text!r}") from None
        return check_range(value, flag, gt, ge, lt, le)

    parse.__name__ = "FLOAT"
    return parse


def bounded_int(flag: str, ge: int | None = None, le: int | None = None) -> Callable[[Any], int]:
    """A typer parser for `flag`: text -> integer within the bounds, else a UserError naming the flag."""

    def parse(text: Any) -> int:
        if isinstance(text, int) and not isinstance(text, bool):
            value = text
        else:
            try:
                value = int(str(text).strip())
            except ValueError:
                raise UserError(f"{flag} needs an integer, got {text!r}") from None
        if (ge is not None and value < ge) or (le is not None and value > le):
            raise UserError(f"{flag} must be {_range_text(None, ge, None, le)}, got {value}")
        return value

    parse.__name__ = "INTEGER"
    return parse


def parse_vector3(text: str, flag: str, min_norm: float | None = None, max_norm: float | None = None
                  ) -> tuple[float, float, float]:
    """'x,y,z' -> a finite 3-tuple whose norm lies in [min_norm, max_norm]; UserError otherwise."""
    parts = str(text).split(",")
    try:
        vals = tuple(float(x) for x in parts)
    except ValueError:
        raise UserError(f"{flag} needs three numbers x,y,z, got {text!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise UserError(f"{flag} needs three finite numbers x,y,z, got {text!r}")
    norm = math.hypot(*vals)
    if min_norm is not None and norm < min_norm:
        raise UserError(f"{flag} {text!r} has magnitude {_fmt(norm)}, below the minimum {_fmt(min_norm)}")
    if max_norm is not None and norm > max_norm:
        raise UserError(f"{flag} {text!r} has magnitude {_fmt(norm)}, above the limit {_fmt(max_norm)}")
    return vals[0], vals[1], vals[2]


def _with_range(help: str, text: str) -> str:
    return f"{help} [{text}]" if text else help


def float_option(default: float | None, *flags: str, help: str, gt: float | None = None,
                 ge: float | None = None, lt: float | None = None, le: float | None = None) -> Any:
    """A typer option holding a finite float in a range."""
    rng = _range_text(gt, ge, lt, le)
    return typer.Option(default, *flags, parser=finite_float(flags[0], gt, ge, lt, le),
                        help=_with_range(help, "finite" + (", " + rng if rng else "")))


def int_option(default: int | None, *flags: str, help: str, ge: int | None = None, le: int | None = None) -> Any:
    """A typer option holding an integer in a range."""
    return typer.Option(default, *flags, parser=bounded_int(flags[0], ge, le),
                        help=_with_range(help, _range_text(None, ge, None, le)))


def field_option(model: type[BaseModel], field: str, *flags: str, help: str, note: str | None = None,
                 **tighter: float) -> Any:
    """An option for `model.field` (a float or an int): its bounds are the field's, narrowed by `tighter`
    (command-line limits such as le=10), and its help ends in "(default X)" (then "; note") from the field.
    The option's own default is None: an option not given leaves the model's default in force."""
    info = model.model_fields[field]
    bounds: dict[str, float | None] = {"gt": None, "ge": None, "lt": None, "le": None}
    for m in info.metadata:
        for k in bounds:
            if getattr(m, k, None) is not None:
                bounds[k] = getattr(m, k)
    bounds.update(tighter)
    d = info.default
    text = f"default {_fmt(d)}" + (f"; {note}" if note else "")
    if info.annotation is int:
        return int_option(None, *flags, help=f"{help} ({text})", ge=bounds["ge"], le=bounds["le"])  # type: ignore[arg-type]
    return float_option(None, *flags, help=f"{help} ({text})", **bounds)


def seed_option(help: str = "random seed; the same seed gives the same result") -> Any:
    """The `--seed` option: 0 .. 2**32 - 1."""
    return int_option(0, "--seed", help=help, ge=0, le=SEED_MAX)


def vector3_option(default: str | None, *flags: str, help: str, min_norm: float | None = None,
                   max_norm: float | None = None) -> Any:
    """A typer option 'x,y,z' (kept as text; convert with `parse_vector3`), checked at parse time."""
    flag = flags[0]

    def parse(text: str) -> str:
        parse_vector3(text, flag, min_norm, max_norm)
        return text

    parse.__name__ = "X,Y,Z"
    rng = ", ".join(x for x in (f"|v| >= {_fmt(min_norm)}" if min_norm is not None else "",
                                f"|v| <= {_fmt(max_norm)}" if max_norm is not None else "") if x)
    return typer.Option(default, *flags, parser=parse, help=_with_range(help, rng))


def out_dir_option(default: Path | None | EllipsisType, *flags: str, help: str) -> Any:
    """An output-folder option, checked for writability before the command runs."""
    flag = flags[0]

    def parse(text: Any) -> Path:
        return check_out_dir(str(text), flag)

    parse.__name__ = "OUTDIR"
    return typer.Option(default, *flags, parser=parse, help=help)


def out_file_option(default: Path | None | EllipsisType, *flags: str, help: str) -> Any:
    """An output-file option (a report, a CSV), checked before the command runs; write it with
    `advgrasp_xsim.outputs.atomic_file` so a failed run leaves no half-written file."""
    flag = flags[0]

    def parse(text: Any) -> Path:
        return check_out_file(str(text), flag)

    parse.__name__ = "OUTFILE"
    return typer.Option(default, *flags, parser=parse, help=help)


def check_input_file(text: str | Path, flag: str) -> Path:
    """An input file that exists, is a regular file and can be read; UserError naming the flag otherwise."""
    if str(text).strip() == "":
        raise UserError(f"{flag} needs a file name (got an empty string)")
    p = Path(text)
    if not p.exists():
        raise UserError(f"{flag} {p}: file not found")
    if not p.is_file():
        raise UserError(f"{flag} {p}: not a regular file")
    if not os.access(p, os.R_OK):
        raise UserError(f"{flag} {p}: the file is not readable")
    try:  # a real read as well: os.access says yes to root, and a file can fail to open for other reasons
        with open(p, "rb") as fh:
            fh.read(1)
    except OSError as err:
        raise UserError(f"{flag} {p}: the file cannot be read ({err.strerror or type(err).__name__})") from None
    return p


SQLITE_HEADER = b"SQLite format 3\x00"


def check_store_file(text: str | Path, flag: str, must_exist: bool) -> Path:
    """A results store (SQLite) named by `flag`: an existing readable SQLite file when `must_exist` (a
    report or an export reads it), else a writable file path whose existing content, if any, is SQLite (a
    run creates the store, or resumes the one there); UserError naming the flag otherwise."""
    p = check_input_file(text, flag) if must_exist else check_out_file(str(text), flag)
    if p.is_file() and (must_exist or p.stat().st_size > 0):
        with open(p, "rb") as f:
            head = f.read(len(SQLITE_HEADER))
        if head != SQLITE_HEADER:
            raise UserError(f"{flag} {p} is not a benchmark store (not an SQLite database)")
    return p


def input_file_option(default: Path | None | EllipsisType, *flags: str, help: str) -> Any:
    """An input-file option, checked (exists, a file, readable) before the command runs."""
    flag = flags[0]

    def parse(text: Any) -> Path:
        return check_input_file(str(text), flag)

    parse.__name__ = "FILE"
    return typer.Option(default, *flags, parser=parse, help=help)


def check_choice(value: str, flag: str, choices: tuple[str, ...] | list[str], noun: str | None = None) -> str:
    """`value` if it is one of `choices`, else a UserError naming the flag and the choices."""
    if value not in choices:
        what = f"unknown {noun} {value!r}" if noun else f"got {value!r}"
        raise UserError(f"{flag} must be one of {', '.join(choices)}; {what}")
    return value


def choice_option(default: str | None | EllipsisType, *flags: str, choices: tuple[str, ...] | list[str], help: str,
                  noun: str | None = None) -> Any:
    """An option holding one of a fixed set of names, checked before the command runs."""
    flag = flags[0]
    names = tuple(choices)

    def parse(text: Any) -> str:
        return check_choice(str(text), flag, names, noun)

    parse.__name__ = "|".join(names) if len("|".join(names)) <= 40 else "NAME"
    parse.choices = names  # type: ignore[attr-defined]  # read by tests/robustness and docs
    return typer.Option(default, *flags, parser=parse, help=help)


def check_names(text: str, flag: str, choices: tuple[str, ...] | list[str], noun: str | None = None) -> list[str]:
    """'a,b' -> the names (duplicates dropped, order kept), each one of `choices`; an empty list is refused."""
    items = list(dict.fromkeys(x.strip() for x in str(text).split(",") if x.strip()))
    if not items:
        raise UserError(f"{flag} needs at least one of {', '.join(choices)} (got {str(text)!r})")
    for x in items:
        check_choice(x, flag, choices, noun)
    return items


def names_option(default: str | None, *flags: str, choices: tuple[str, ...] | list[str], help: str,
                 noun: str | None = None) -> Any:
    """A comma-separated list of names from a fixed set, checked before the command runs (kept as text;
    split it with `check_names`)."""
    flag = flags[0]
    names = tuple(choices)

    def parse(text: Any) -> str:
        check_names(str(text), flag, names, noun)
        return str(text)

    parse.__name__ = "NAMES"
    parse.choices = names  # type: ignore[attr-defined]  # read by tests/robustness and docs
    return typer.Option(default, *flags, parser=parse, help=help)


def profile_option(default: str, help: str | None = None) -> Any:
    """`--profile NAME`: a named physics profile (advgrasp_xsim.profiles); an unknown name lists the known ones.
    The option's value is None when not given, so the command applies its own `default`."""
    from advgrasp_xsim.profiles import PROFILES

    return choice_option(None, "--profile", choices=tuple(PROFILES), noun="profile",
                         help=help or f"named physics profile (default {default}; `advgrasp-xsim profiles` lists "
                                      "them); --mu, --gamma, --fingertip and --gripper-model override its fields")
