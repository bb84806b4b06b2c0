"""Option parsing shared by the CLI commands: object, grasp, contact model and gravity from the command line."""

from __future__ import annotations

from pathlib import Path

import typer

from advgrasp_xsim import jsonout
from advgrasp_xsim.backends.collision import COLLISION_METHODS, DEFAULT_COLLISION
from advgrasp_xsim.commands import options
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import check_grasp_geometry, default_grasp
from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec, load_json_model, parse_model
from advgrasp_xsim.objects import RigidObject, load_object
from advgrasp_xsim.profiles import Profile, resolve
from advgrasp_xsim.progress import console as console  # the CLI's stderr console, re-exported

ObjectOpt = typer.Option(..., "--object", help="mesh file, builtin:NAME, pybullet_data:NAME or objects:NAME")
GraspOpt = options.input_file_option(None, "--grasp", help="grasp JSON file; default: a top-down grasp through the CoM")
GripperOpt = options.choice_option("two_finger", "--gripper", choices=("two_finger", "three_finger"), noun="gripper",
                                   help="gripper for the default grasp: two_finger or three_finger")


def _objects_dir(text: str | Path) -> Path:
    """--objects-dir must name a folder with a valid MANIFEST.json, checked even when no objects:NAME uses it."""
    from advgrasp_xsim.catalog import scanned_manifest

    p = Path(text)
    if str(text).strip() == "":
        raise UserError("--objects-dir needs a folder name (got an empty string)")
    if not p.is_dir():
        raise UserError(f"--objects-dir {p}: {'not a directory' if p.exists() else 'no such directory'}")
    scanned_manifest(p)
    return p


_objects_dir.__name__ = "DIR"
GripperModelOpt = options.choice_option(None, "--gripper-model", choices=("parametric", "robotiq"),
                                       noun="gripper model",
                                       help="parametric (fingertips on prismatic joints, no palm) or robotiq "
                                            "(the articulated Robotiq 2F-85 / 3-Finger from shared/grippers, pads "
                                            "at calibrated pad force); default: the profile's")
CollisionOpt = options.choice_option(DEFAULT_COLLISION, "--collision", choices=COLLISION_METHODS,
                                    noun="collision geometry",
                                    help="adversarial meshes' collision geometry: contact-exact (the exact surface "
                                         "where the fingers touch, the original's pieces carried through the "
                                         "deformation elsewhere) or coacd (a fresh decomposition)")
ObjectsDirOpt = typer.Option(None, "--objects-dir", parser=_objects_dir,
                             help="scanned-objects directory with a MANIFEST.json (default $ADVGRASP_OBJECTS)")
#: Object masses the tools accept (kg), as ObjectSpec.
MASS_GT_KG, MASS_MAX_KG = 0.0, 1000.0
#: Gravity magnitudes accepted (m/s^2): zero gravity makes LC and the grip force meaningless, and beyond
#: 100 g the balance SOCP is badly scaled (Clarabel's NumericalError at 1e308).
GRAVITY_MIN_M_S2, GRAVITY_MAX_M_S2 = 0.01, 1000.0
MassOpt = options.float_option(None, "--mass", help="object mass in kg (default 1)", gt=MASS_GT_KG, le=MASS_MAX_KG)
MuOpt = options.float_option(None, "--mu", help="friction coefficient (default 0.6)", gt=0.0, le=10.0)
GammaOpt = options.float_option(None, "--gamma", help="torsional friction length in metres (default 0.3)",
                                ge=0.0, le=10.0)
#: --mu and --gamma of the commands that take a --profile: they override the profile's contact values.
ProfileMuOpt = options.float_option(None, "--mu", help="friction coefficient at the contact (default: the "
                                    "profile's)", gt=0.0, le=10.0)
ProfileGammaOpt = options.float_option(None, "--gamma", help="torsional friction length in metres (default: the "
                                       "profile's)", ge=0.0, le=10.0)
GravityOpt = options.vector3_option(None, "--gravity", help="gravity x,y,z in m/s^2, object frame (default 0,0,-9.81)",
                                    min_norm=GRAVITY_MIN_M_S2, max_norm=GRAVITY_MAX_M_S2)
JsonOpt = typer.Option(False, "--json", help="print one JSON object instead of a table")


def parse_gravity(text: str | None) -> tuple[float, float, float]:
    """'x,y,z' in m/s^2 -> a finite 3-tuple with a magnitude in the accepted range."""
    if text is None:
        return (0.0, 0.0, -9.81)
    return options.parse_vector3(text, "--gravity", GRAVITY_MIN_M_S2, GRAVITY_MAX_M_S2)


def contact_model(mu: float | None, gamma: float | None) -> ContactModel:
    """The contact model with command-line overrides, validated."""
    data = {k: v for k, v in {"mu": mu, "gamma": gamma}.items() if v is not None}
    return parse_model(ContactModel, data, "contact model")


def profile_from_options(name: str | None, default: str, mu: float | None = None, gamma: float | None = None,
                         fingertip: str | None = None, gripper_model: str | None = None) -> Profile:
    """The command's physics profile: `--profile` (else the command's `default`) with the flags applied and
    recorded in it."""
    return resolve(name, mu, gamma, fingertip, gripper_model, default=default)


def object_from_options(source: str, mass: float | None, objects_dir: Path | None) -> RigidObject:
    """Load the object named on the command line with an optional mass."""
    spec = parse_model(ObjectSpec, {"source": source, **({"mass": mass} if mass is not None else {})}, "object")
    return load_object(spec, objects_dir)


def grasp_from_options(obj: RigidObject, grasp: Path | None, gripper: str, same_way: bool = True) -> Grasp:
    """The grasp file (checked: every finger closes toward the object, no two the same way), or the object's
    default grasp for the gripper."""
    if grasp is None:
        return default_grasp(obj, gripper)
    g = load_json_model(Grasp, grasp)
    check_grasp_geometry(obj, g, same_way)
    return g


def print_json(data: object) -> None:
    """Machine-readable output on stdout: strict JSON (non-finite numbers become null + a status field)."""
    typer.echo(jsonout.dumps(data))
