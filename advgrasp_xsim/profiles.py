"""Named physics profiles: everything that decides the contact physics of a trial, under one name and hash.

A result is only comparable with another measured under the same contact geometry, friction, torsion and
slip rule, so the commands take these from one `Profile` (`--profile NAME`) and record its name and content
hash with every result, store key and report heading. The command-line flags `--mu`, `--gamma`,
`--fingertip` and `--gripper-model` still override single fields; the override is kept in the profile
(`overrides`), so its hash changes and the record says what was changed.

Friction is given per body and combined by a rule, as the engines do it: `combine="product"` is PyBullet's
rule (a contact's lateral friction is the product of the two bodies' values), so mu 0.6 on the gripper and on
the object gives 0.36 at the contact; `combine="contact"` gives the contact `gripper_mu` itself. Every backend
realises the resulting effective contact friction (`contact_mu`) exactly (PyBullet through the body values,
MuJoCo through contact pairs, SAPIEN through equal materials), so a profile means the same physics in all
three engines. See docs/PROFILES.md for the profiles and the measurements behind them.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from advgrasp_xsim.backends.records import TrialConfig
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel

_TRIAL = TrialConfig()


class Profile(BaseModel):
    """One physical setting of the grasp trials (SI units); `contact_model()` is what the engines get."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(..., pattern=r"^[a-z][a-z0-9_]*$")
    description: str
    gripper_model: Literal["parametric", "robotiq"] = "parametric"
    fingertip: Literal["pad", "point"] = Field("pad", description="parametric hand's tips; robotiq: its own pads")
    gripper_mu: float = Field(0.6, gt=0.0, le=10.0, description="friction coefficient set on the fingers")
    object_mu: float = Field(1.0, gt=0.0, le=10.0, description="friction coefficient set on the object")
    combine: Literal["product", "contact"] = Field(
        "contact", description="product: PyBullet's rule (gripper_mu * object_mu); contact: gripper_mu at the contact")
    gamma_m: float = Field(0.3, ge=0.0, le=10.0, description="torsional friction length at the contact (m)")
    slip_distance_m: float = Field(_TRIAL.slip_distance_m, description="the slip rule's CoM displacement (m)")
    slip_angle_deg: float = Field(_TRIAL.slip_angle_deg, description="the slip rule's rotation (degrees)")
    overrides: dict[str, Any] = Field(default_factory=dict, description="command-line flags that changed a field")

    @model_validator(mode="after")
    def _consistent(self) -> Profile:
        if self.gripper_model == "robotiq" and self.fingertip != "pad":
            raise ValueError("point fingertips exist only on the parametric hand; the robotiq hand touches with "
                             "its own pads")
        if self.combine == "contact" and self.object_mu != 1.0:
            raise ValueError("combine 'contact' sets gripper_mu at the contact; object_mu must stay 1")
        if (self.slip_distance_m, self.slip_angle_deg) != (_TRIAL.slip_distance_m, _TRIAL.slip_angle_deg):
            raise ValueError("the slip thresholds are the protocol's (0.02 m, 10 degrees); a profile records them")
        return self

    @property
    def contact_mu(self) -> float:
        """The friction coefficient a finger contact has (dimensionless)."""
        mu = self.gripper_mu * self.object_mu if self.combine == "product" else self.gripper_mu
        return round(mu, 12)

    def contact_model(self) -> ContactModel:
        return ContactModel(mu=self.contact_mu, gamma=self.gamma_m)

    @property
    def sha(self) -> str:
        """Content hash (16 hex digits) of the physics fields; the name and description are not physics."""
        data = self.model_dump(mode="json", exclude={"name", "description"})
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def label(self) -> str:
        """'paper' or 'paper+mu=0.5' (with the overrides), for headings and tables."""
        extra = ",".join(f"{k}={v}" for k, v in sorted(self.overrides.items()))
        return self.name + (f"+{extra}" if extra else "")

    def key(self) -> dict[str, str]:
        """What enters a store key and a result: the label and the hash."""
        return {"name": self.label, "sha256_16": self.sha}

    def summary(self) -> str:
        """One line: name, geometry, friction, torsion."""
        geom = "robotiq hand" if self.gripper_model == "robotiq" else f"{self.fingertip} fingertips"
        rule = (f"{self.gripper_mu:g} x {self.object_mu:g} (product)" if self.combine == "product"
                else "set at the contact")
        return (f"{self.label}: {geom}, contact mu {self.contact_mu:g} ({rule}), gamma {self.gamma_m:g} m "
                f"[{self.sha}] - {self.description}")


PROFILES: dict[str, Profile] = {p.name: p for p in (
    Profile(name="paper", description="the method's PyBullet setting as its tables imply: mu 0.6 on the fingers "
            "and on the object, multiplied by PyBullet into 0.36 at the contact (the same 0.36 in every engine)",
            fingertip="point", gripper_mu=0.6, object_mu=0.6, combine="product"),
    Profile(name="exact", description="mu 0.6 at the contact as the method states it, flat pads (the "
            "behaviour before profiles existed)", fingertip="pad", gripper_mu=0.6, combine="contact"),
    Profile(name="analytic", description="the analytic model's own assumptions (point contacts, mu 0.6 at the "
            "contact, gamma 0.3 m): the setting the property tests compare against", fingertip="point",
            gripper_mu=0.6, combine="contact"),
)}

#: The profile `bench run` and `report` use when none is named (see docs/PROFILES.md for why).
DEFAULT_PROFILE = "exact"


def get_profile(name: str, flag: str = "--profile") -> Profile:
    """The named profile, or a one-line UserError listing the known names."""
    if name not in PROFILES:
        raise UserError(f"{flag}: unknown profile {name!r}; known profiles: {', '.join(PROFILES)}")
    return PROFILES[name]


def with_overrides(profile: Profile, mu: float | None = None, gamma: float | None = None,
                   fingertip: str | None = None, gripper_model: str | None = None) -> Profile:
    """The profile with the command-line flags applied and recorded; `mu` is the contact's friction.

    A combination the profile model refuses (point tips on the robotiq hand) is a one-line UserError."""
    given = {k: v for k, v in {"mu": mu, "gamma": gamma, "fingertip": fingertip,
                               "gripper_model": gripper_model}.items() if v is not None}
    changes: dict[str, Any] = {}
    recorded: dict[str, Any] = {}
    if mu is not None and mu != profile.contact_mu:
        changes.update(gripper_mu=mu, object_mu=1.0, combine="contact")
    if gamma is not None and gamma != profile.gamma_m:
        changes["gamma_m"] = gamma
    for field in ("fingertip", "gripper_model"):
        if field in given and given[field] != getattr(profile, field):
            changes[field] = given[field]
    for k, v in given.items():
        target = {"mu": profile.contact_mu, "gamma": profile.gamma_m}.get(k, getattr(profile, k, None))
        if v != target:
            recorded[k] = v
    if not changes:
        return profile
    data = {**profile.model_dump(), **changes, "overrides": {**profile.overrides, **recorded}}
    if data["gripper_model"] == "robotiq" and "gripper_model" in changes and "fingertip" not in given:
        data["fingertip"] = "pad"  # the hand's own pads; a profile's point tips do not carry over
    try:
        return Profile(**data)
    except ValidationError as err:
        reason = "; ".join(str(e["msg"]).removeprefix("Value error, ") for e in err.errors())
        raise UserError(f"--profile {profile.name} with {', '.join(f'{k}={v}' for k, v in given.items())}: "
                        f"{reason}") from None


def resolve(name: str | None, mu: float | None = None, gamma: float | None = None, fingertip: str | None = None,
            gripper_model: str | None = None, default: str = DEFAULT_PROFILE) -> Profile:
    """`--profile` (default `default`) with the override flags applied: what a command runs with."""
    return with_overrides(get_profile(name or default), mu, gamma, fingertip, gripper_model)


def record_label(profile: dict[str, str] | None, contact_model: dict[str, Any], fingertip: str,
                 gripper_model: str) -> str:
    """The profile label of a stored measurement: its recorded profile, else (a measurement of the `exact`
    profile, or from before profiles existed) `exact` with whatever its contact settings changed."""
    if profile is not None:
        return profile["name"]
    return with_overrides(PROFILES["exact"], contact_model.get("mu"), contact_model.get("gamma"), fingertip,
                          gripper_model).label
