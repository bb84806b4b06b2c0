"""Pydantic v2 data model: contact model, grasp and object specification, loadable from and savable to JSON.

All lengths are metres, masses kilograms, forces newtons. Vectors are in the object frame.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from advgrasp_xsim.errors import UserError

Vec3 = tuple[float, float, float]

FINGERS_PER_GRIPPER = {"two_finger": 2, "three_finger": 3}
#: Positions (contacts, CoM, mesh vertices) lie within this distance of the object frame's origin, in metres:
#: five times the largest object accepted (objects.MAX_EXTENT_M). Farther is a unit or typing mistake, and
#: 1e308 would overflow every distance computed from it.
MAX_COORD_M = 10.0


def _finite_vec(v: Vec3, what: str) -> Vec3:
    arr = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {list(v)}")
    return tuple(float(x) for x in arr)  # type: ignore[return-value]


def _position(v: Vec3, what: str) -> Vec3:
    """A finite point within MAX_COORD_M of the origin along every axis."""
    out = _finite_vec(v, what)
    if max(abs(x) for x in out) > MAX_COORD_M:
        raise ValueError(f"{what} {list(v)} lies outside the physical range: every coordinate must be within "
                         f"+-{MAX_COORD_M:g} m of the object frame's origin")
    return out


def _unit_vec(v: Vec3, what: str) -> Vec3:
    arr = np.asarray(_finite_vec(v, what), dtype=float)
    norm = float(np.linalg.norm(arr))
    if norm < 1e-9:
        raise ValueError(f"{what} must be a non-zero direction, got {list(v)}")
    return tuple(float(x) for x in arr / norm)  # type: ignore[return-value]


class ContactModel(BaseModel):
    """Soft-finger contact: ||f_t|| <= mu f_n and |tau| <= gamma f_n, decoupled (the method's model).

    `gamma` is a length in metres: the maximal twisting torque about the contact normal is gamma times the
    normal force. The method's default 0.3 m is large (a 30 cm patch) and makes torsion almost never bind;
    reports always state the value used. `cone_edges` is the number of edges of the linearised friction cone
    used for GS; `torque_scale` multiplies the torque components of the GS wrench primitives only (LC uses
    the exact cones and physical torques).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    mu: float = Field(0.6, gt=0.0, le=10.0, description="Coulomb friction coefficient (dimensionless)")
    gamma: float = Field(0.3, ge=0.0, le=10.0, description="torsional friction length in metres")
    cone_edges: int = Field(8, ge=3, le=64, description="edges of the linearised friction cone (GS)")
    torque_scale: float = Field(1.0, gt=0.0, le=1e6, description="factor on GS wrench torques (1/m)")


class Grasp(BaseModel):
    """A grasp: finger contact points on the object, the lines along which the fingers close, and the approach.

    The contacts given here are points on each finger's closing line; the actual contact is where that line
    first meets the surface coming from outside (see `advgrasp_xsim.contacts`), which is what lets the same
    grasp be executed on a deformed object.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    gripper: Literal["two_finger", "three_finger"] = "two_finger"
    contacts: list[Vec3] = Field(..., description="one point per finger, object frame, metres")
    closing: list[Vec3] | None = Field(
        None, description="unit closing direction per finger; default toward the contacts' centroid"
    )
    approach: Vec3 | None = Field(
        None, description="unit vector from hand toward object; default the top-down direction normal to the grasp"
    )

    @field_validator("contacts")
    @classmethod
    def _contacts_finite(cls, v: list[Vec3]) -> list[Vec3]:
        return [_position(c, f"contact {i}") for i, c in enumerate(v)]

    @field_validator("closing")
    @classmethod
    def _closing_unit(cls, v: list[Vec3] | None) -> list[Vec3] | None:
        return None if v is None else [_unit_vec(d, f"closing direction {i}") for i, d in enumerate(v)]

    @field_validator("approach")
    @classmethod
    def _approach_unit(cls, v: Vec3 | None) -> Vec3 | None:
        return None if v is None else _unit_vec(v, "approach")

    @model_validator(mode="after")
    def _check_counts(self) -> Grasp:
        n = FINGERS_PER_GRIPPER[self.gripper]
        if len(self.contacts) != n:
            raise ValueError(f"a {self.gripper} grasp needs {n} contacts, got {len(self.contacts)}")
        if self.closing is not None and len(self.closing) != n:
            raise ValueError(f"closing needs one direction per finger ({n}), got {len(self.closing)}")
        pts = np.asarray(self.contacts)
        gaps = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)[np.triu_indices(n, 1)]
        if np.any(gaps < 1e-6):
            raise ValueError("two contacts coincide; each finger needs its own contact point")
        if self.closing is None and np.any(np.linalg.norm(pts - pts.mean(0), axis=1) < 1e-9):
            raise ValueError("a contact lies at the contacts' centroid: give explicit closing directions")
        return self

    @property
    def n_fingers(self) -> int:
        return len(self.contacts)

    def contact_array(self) -> np.ndarray:
        """Contact points as an (n, 3) array in metres."""
        return np.asarray(self.contacts, dtype=float)

    def closing_array(self) -> np.ndarray:
        """Unit closing directions (n, 3); by default each finger closes toward the contacts' centroid."""
        if self.closing is not None:
            return np.asarray(self.closing, dtype=float)
        pts = self.contact_array()
        d = pts.mean(axis=0) - pts
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def approach_array(self) -> np.ndarray:
        """Unit approach direction; by default the component of (0, 0, -1) normal to the closing directions."""
        if self.approach is not None:
            return np.asarray(self.approach, dtype=float)
        closing = self.closing_array()
        # Directions spanned by the closing lines; the approach is chosen normal to them when possible.
        _, s, vt = np.linalg.svd(closing, full_matrices=False)
        basis = vt[s > 1e-6 * max(s[0], 1e-12)]
        down = np.array([0.0, 0.0, -1.0])
        a = down - basis.T @ (basis @ down)
        if np.linalg.norm(a) < 1e-6:  # closing lines are vertical: approach along x
            a = np.array([1.0, 0.0, 0.0]) - basis.T @ (basis @ np.array([1.0, 0.0, 0.0]))
        if np.linalg.norm(a) < 1e-6:  # closing lines span 3D: fall back to the normal of the contact plane
            pts = self.contact_array()
            a = np.cross(pts[1] - pts[0], pts[2] - pts[0])
            a = a if a @ down >= 0 else -a
        return a / np.linalg.norm(a)


class ObjectSpec(BaseModel):
    """An object: a mesh file (obj, stl, ply, off, glb) or a built-in name, its mass and an optional CoM override.

    Built-in names: `builtin:box`, `builtin:cylinder`, ... (procedural, optional `?key=value&...` parameters),
    `pybullet_data:duck` (meshes shipped in pybullet_data), `objects:NAME` (a scanned object from the
    objects directory). Without `com` the centre of mass is that of the solid at uniform density.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    source: str = Field(..., min_length=1, description="mesh path or built-in name")
    mass: float = Field(1.0, gt=0.0, le=1000.0, description="kilograms")
    com: Vec3 | None = Field(None, description="centre of mass override, object frame, metres")

    @field_validator("com")
    @classmethod
    def _com_finite(cls, v: Vec3 | None) -> Vec3 | None:
        return None if v is None else _position(v, "com")


M = TypeVar("M", bound=BaseModel)


def _first_error(err: ValidationError) -> str:
    e = err.errors()[0]
    where = ".".join(str(p) for p in e["loc"])
    msg = e["msg"].removeprefix("Value error, ")
    more = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"{where}: {msg}{more}" if where else f"{msg}{more}"


def parse_model(cls: type[M], data: object, what: str) -> M:
    """Validate `data` as `cls`; a malformed field becomes a one-line UserError naming the field."""
    try:
        return cls.model_validate(data)
    except ValidationError as err:
        raise UserError(f"invalid {what}: {_first_error(err)}") from None


def load_json_model(cls: type[M], path: str | Path) -> M:
    """Read a model from a JSON file with a clear message for a missing file, bad JSON or a bad field."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{cls.__name__.lower()} file not found: {p}")
    try:
        data = json.loads(p.read_text())
    except json.JSONDecodeError as err:
        raise UserError(f"{p} is not valid JSON: {err.msg} at line {err.lineno} column {err.colno}") from None
    except UnicodeDecodeError:
        raise UserError(f"{p} is not a text JSON file") from None
    except RecursionError:
        raise UserError(f"{p} is nested too deeply to be a {cls.__name__.lower()} file") from None
    except OSError as err:
        raise UserError(f"cannot read {p}: {err.strerror}") from None
    try:
        return parse_model(cls, data, f"{cls.__name__.lower()} in {p}")
    except RecursionError:
        raise UserError(f"{p} is nested too deeply to be a {cls.__name__.lower()} file") from None


def save_json_model(model: BaseModel, path: str | Path) -> None:
    """Write a model as indented JSON."""
    Path(path).write_text(model.model_dump_json(indent=2) + "\n")
