"""The cases the agreement properties run on: an object, a grasp and a contact model (SI units), hashable.

`Case` is a generated built-in solid (box, cylinder, capsule, `strategies.cases`); `MeshCase` is any object the
toolkit can load (a mesh file, `objects:NAME`, `builtin:...`) with one of the user's grasps. Both print as a
short, exact recipe (`describe()`), which is what a shrunk counterexample or a failing `check` shows. No
hypothesis import here: the checks and the `check` command work without it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec
from advgrasp_xsim.objects import RigidObject, load_object

Vec = tuple[float, float, float]


def _vec(x: Any) -> Vec:
    """Three floats (a point or a direction)."""
    return (float(x[0]), float(x[1]), float(x[2]))


def _v(p: tuple[float, ...], scale: float = 1000.0) -> str:
    return "(" + ", ".join(f"{x * scale:.4g}" for x in p) + ")"


class _CaseText:
    """What both kinds of case share: the pydantic views of their fields and the readable recipe."""

    source: str
    mass_kg: float
    com_m: Vec | None
    gripper: str
    contacts_m: tuple[Vec, ...]
    closing: tuple[Vec, ...]
    mu: float
    gamma_m: float
    label: str
    approach: Vec | None

    @property
    def spec(self) -> ObjectSpec:
        return ObjectSpec(source=self.source, mass=self.mass_kg, com=self.com_m)

    @property
    def grasp(self) -> Grasp:
        return Grasp(gripper=self.gripper, contacts=list(self.contacts_m), closing=list(self.closing),
                     approach=self.approach)

    @property
    def contact_model(self) -> ContactModel:
        return ContactModel(mu=self.mu, gamma=self.gamma_m)

    def describe(self) -> str:
        """A readable, exact recipe of the case (what a shrunk counterexample prints)."""
        pts = ", ".join(_v(p) for p in self.contacts_m)
        dirs = ", ".join(_v(d, 1.0) for d in self.closing)
        com = "uniform density" if self.com_m is None else f"CoM {_v(self.com_m)} mm"
        return (f"object {self.source}, mass {self.mass_kg:g} kg, {com}; "
                f"{self.gripper} grasp [{self.label}] through {pts} mm closing {dirs}; "
                f"mu {self.mu:g}, gamma {self.gamma_m * 1000:g} mm; point fingertips")


@dataclass(frozen=True)
class Case(_CaseText):
    """One generated object + grasp + contact model; hashable so that objects and results can be cached."""

    shape: str  # box, cylinder, capsule
    dims_m: tuple[float, ...]  # box (x, y, z) size; cylinder and capsule (radius, height of the straight part)
    mass_kg: float
    com_m: Vec | None  # None: uniform density
    gripper: str
    contacts_m: tuple[Vec, ...]
    closing: tuple[Vec, ...]
    mu: float
    gamma_m: float
    label: str = ""  # how the grasp was made (shown in reports)
    approach: Vec = (0.0, 0.0, -1.0)

    @property
    def source(self) -> str:  # type: ignore[override]
        if self.shape == "box":
            return "builtin:box?size=" + ",".join(f"{v:g}" for v in self.dims_m)
        r, h = self.dims_m
        return f"builtin:{self.shape}?radius={r:g}&height={h:g}"

    def object(self) -> RigidObject:
        return _load(self.source, self.mass_kg, self.com_m)

    def with_grasp(self, other: Case) -> Case:
        """This object and contact model with `other`'s grasp."""
        return Case(self.shape, self.dims_m, self.mass_kg, self.com_m, other.gripper, other.contacts_m,
                    other.closing, self.mu, self.gamma_m, other.label, other.approach)


@dataclass(frozen=True)
class MeshCase(_CaseText):
    """A user's object (any source `load_object` takes) with one grasp and a contact model.

    `com_m` None: the CoM of the solid at uniform density; `objects_dir` resolves `objects:NAME` sources (None:
    $ADVGRASP_OBJECTS). The grasp is stored as tuples so that the case is hashable (cached objects, records)."""

    source: str
    mass_kg: float
    com_m: Vec | None
    gripper: str
    contacts_m: tuple[Vec, ...]
    closing: tuple[Vec, ...]
    mu: float
    gamma_m: float
    label: str = ""
    approach: Vec | None = None
    objects_dir: str | None = None

    @classmethod
    def make(cls, source: str, grasp: Grasp, contact_model: ContactModel, mass_kg: float = 1.0,
             com_m: Vec | None = None, label: str = "", objects_dir: str | None = None) -> MeshCase:
        """A case from pydantic models; the grasp's default closing lines are resolved and stored."""
        closing = [_vec(d) for d in grasp.closing_array()]
        return cls(source, float(mass_kg), None if com_m is None else _vec(com_m),
                   grasp.gripper, tuple(_vec(c) for c in grasp.contacts),
                   tuple(closing), contact_model.mu, contact_model.gamma, label,
                   None if grasp.approach is None else _vec(grasp.approach), objects_dir)

    def object(self) -> RigidObject:
        return _load_from(self.source, self.mass_kg, self.com_m, self.objects_dir)

    def with_grasp(self, other: MeshCase) -> MeshCase:
        """This object and contact model with `other`'s grasp."""
        return MeshCase(self.source, self.mass_kg, self.com_m, other.gripper, other.contacts_m, other.closing,
                        self.mu, self.gamma_m, other.label, other.approach, self.objects_dir)

    def with_contact_model(self, mu: float, gamma_m: float) -> MeshCase:
        return MeshCase(self.source, self.mass_kg, self.com_m, self.gripper, self.contacts_m, self.closing, mu,
                        gamma_m, self.label, self.approach, self.objects_dir)


AnyCase = Case | MeshCase


@lru_cache(maxsize=64)
def _load(source: str, mass: float, com: Vec | None) -> RigidObject:
    return load_object(ObjectSpec(source=source, mass=mass, com=com))


@lru_cache(maxsize=64)
def _load_from(source: str, mass: float, com: Vec | None, objects_dir: str | None) -> RigidObject:
    return load_object(ObjectSpec(source=source, mass=mass, com=com), objects_dir)
