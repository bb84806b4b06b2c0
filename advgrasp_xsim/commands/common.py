"""Option parsing shared by the CLI commands: object, grasp, contact model and gravity from the command line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer
from rich.console import Console

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec, load_json_model, parse_model
from advgrasp_xsim.objects import RigidObject, load_object

console = Console(stderr=True)

ObjectOpt = typer.Option(..., "--object", help="mesh file, builtin:NAME, pybullet_data:NAME or objects:NAME")
GraspOpt = typer.Option(None, "--grasp", help="grasp JSON file; default: a top-down grasp through the CoM")
GripperOpt = typer.Option("two_finger", "--gripper", help="gripper for the default grasp: two_finger or three_finger")
ObjectsDirOpt = typer.Option(None, "--objects-dir", help="scanned-objects directory (default $ADVGRASP_OBJECTS)")
MassOpt = typer.Option(None, "--mass", help="object mass in kg (default 1)")
MuOpt = typer.Option(None, "--mu", help="friction coefficient (default 0.6)")
GammaOpt = typer.Option(None, "--gamma", help="torsional friction length in metres (default 0.3)")
GravityOpt = typer.Option(None, "--gravity", help="gravity x,y,z in m/s^2, object frame (default 0,0,-9.81)")
JsonOpt = typer.Option(False, "--json", help="print one JSON object instead of a table")


def parse_gravity(text: str | None) -> tuple[float, float, float]:
    """'x,y,z' in m/s^2 -> a finite 3-tuple."""
    if text is None:
        return (0.0, 0.0, -9.81)
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"--gravity needs three numbers x,y,z, got {text!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise UserError(f"--gravity needs three finite numbers x,y,z, got {text!r}")
    return vals  # type: ignore[return-value]


def contact_model(mu: float | None, gamma: float | None) -> ContactModel:
    """The contact model with command-line overrides, validated."""
    data = {k: v for k, v in {"mu": mu, "gamma": gamma}.items() if v is not None}
    return parse_model(ContactModel, data, "contact model")


def object_from_options(source: str, mass: float | None, objects_dir: Path | None) -> RigidObject:
    """Load the object named on the command line with an optional mass."""
    spec = parse_model(ObjectSpec, {"source": source, **({"mass": mass} if mass is not None else {})}, "object")
    return load_object(spec, objects_dir)


def grasp_from_options(obj: RigidObject, grasp: Path | None, gripper: str) -> Grasp:
    """The grasp file, or the object's default grasp for the gripper."""
    return load_json_model(Grasp, grasp) if grasp is not None else default_grasp(obj, gripper)


def print_json(data: object) -> None:
    """Machine-readable output on stdout."""
    typer.echo(json.dumps(data, indent=2))
