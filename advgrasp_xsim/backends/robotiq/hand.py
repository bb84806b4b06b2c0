"""What every engine's articulated Robotiq backend shares: placement at setup, force meaning pad force.

`RobotiqHand` is a mixin placed before the engine's backend (`class PyBulletRobotiqBackend(RobotiqHand,
PyBulletBackend)`): the trial, protocols and health checks stay the engine-neutral ones of `Backend`. The grip
force asked for is the normal force at each pad (N), as with the parametric fingertips; an engine's actuator
takes a command in its own units, and the shipped calibration (`calibration.py`) turns one into the other at
the grasp's width. `set_command` bypasses the calibration: it is how the calibration is measured.

What every engine would otherwise write its own way lives here once: the pads' closing speed per driver
radian (the closing-speed limit means the same drive speed in every engine), which model finger executes
which grasp finger, how contacts sum into pad forces, finger depths and the palm, and the palm's health check.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from advgrasp_xsim.backends.records import FingerContact
from advgrasp_xsim.backends.robotiq.calibration import TransmissionCurve, check_measured_with, load_transmission
from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
from advgrasp_xsim.backends.robotiq.models import robotiq_model
from advgrasp_xsim.backends.robotiq.placement import HandPlacement, place_hand
from advgrasp_xsim.errors import HandUnreachable, UserError
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject

#: driver angles at which the pads' closing speed per radian is sampled, over the driver joint's whole range
PAD_SPEED_SAMPLES = 161


def closing_speed_per_rad(angles: np.ndarray, centres: np.ndarray, normals: np.ndarray) -> float:
    """The largest speed (m/rad) at which the pads' front faces move along their own inward normals per radian
    of one driver: `angles` (s,) the driver's samples, `centres` and `normals` (s, n, 3) the faces of the n pads
    it moves. Projected on the (moving) normal, because only that component closes the grip."""
    q = np.asarray(angles, dtype=float)
    c, n = np.asarray(centres, dtype=float), np.asarray(normals, dtype=float)
    along = np.einsum("snk,snk->sn", np.diff(c, axis=0), 0.5 * (n[1:] + n[:-1])) / np.diff(q)[:, None]
    return float(np.max(np.abs(along)))


@lru_cache(maxsize=16)
def _urdf_pad_speed(urdf: Path, key: str, driver: str, pads: tuple[int, ...],
                    held: tuple[tuple[str, float], ...]) -> float:
    from advgrasp_xsim.backends.robotiq.models import robotiq_model

    model = robotiq_model("two_finger" if key == "robotiq_2f85" else "three_finger", urdf.parents[1])
    kin = UrdfKinematics(model)
    qs = np.linspace(*kin.joint_limits[driver], PAD_SPEED_SAMPLES)
    faces = [kin.pad_faces(kin.configure({**dict(held), driver: float(q)})) for q in qs]
    centres = np.array([f.centres_m[list(pads)] for f in faces])
    normals = np.array([f.normals[list(pads)] for f in faces])
    return closing_speed_per_rad(qs, centres, normals)


def pad_speeds_per_rad(placement: HandPlacement) -> np.ndarray:
    """Per actuated joint (model order), `closing_speed_per_rad` from the URDF kinematics: the driver over its
    whole range, the joints it does not drive at the contact pre-shape (mimics follow it). The 2F-85's one
    driver moves both pads; each 3-Finger joint_1 moves its own finger's pad."""
    model = placement.model
    one = len(model.actuated) == 1
    out = []
    for k, driver in enumerate(model.actuated):
        held = tuple(sorted((j, float(v)) for j, v in placement.joints_contact.items()
                            if j != driver and j not in model.mimic))
        pads = tuple(range(model.n_fingers)) if one else (k,)
        out.append(_urdf_pad_speed(model.urdf, model.key, driver, pads, held))
    return np.array(out)


def grasp_order(placement: HandPlacement) -> np.ndarray:
    """Index j: the model finger that executes grasp finger j (per-model-finger values [grasp_order] are in the
    grasp's finger order, which fingertips, contacts and results use)."""
    return np.argsort(np.asarray(placement.grasp_finger))


@dataclass(frozen=True)
class HandContacts:
    """The object's contacts on the hand now, per grasp finger and on the palm (N, m)."""

    pad_force_n: np.ndarray  # normal force on each finger's pad
    finger_depth_m: np.ndarray  # deepest penetration of any link of each finger
    palm: FingerContact

    def fingers(self) -> list[FingerContact]:
        return [FingerContact(normal_force_n=float(f), penetration_m=float(d))
                for f, d in zip(self.pad_force_n, self.finger_depth_m)]


class HandParts:
    """Which engine contact keys (link indices, geom ids, link names: whatever the engine's contacts carry)
    are each model finger's links, its pad's, and the palm's; sums an engine's contacts into `HandContacts` in
    the grasp's finger order."""

    def __init__(self, placement: HandPlacement, fingers: Sequence[Iterable[Hashable]],
                 pads: Sequence[Iterable[Hashable]], palm: Iterable[Hashable]):
        to_grasp = placement.grasp_finger
        self.n = len(to_grasp)
        self._finger = {key: int(to_grasp[k]) for k, keys in enumerate(fingers) for key in keys}
        self._pad = {key for keys in pads for key in keys}
        self._palm = set(palm)

    def keys(self) -> set[Hashable]:
        """Every key of the hand (fingers and palm)."""
        return {*self._finger, *self._palm}

    def sum(self, hits: Iterable[tuple[Hashable, float, float]]) -> HandContacts:
        """`hits`: (key, normal force N, penetration m) of each contact of the object with the hand; a key of
        neither a finger nor the palm is ignored. Forces sum per pad and on the palm, depths take the deepest."""
        force, depth = np.zeros(self.n), np.zeros(self.n)
        palm_f, palm_d = 0.0, 0.0
        for key, f, d in hits:
            i = self._finger.get(key)
            if i is not None:
                depth[i] = max(depth[i], d)
                if key in self._pad:
                    force[i] += f
            elif key in self._palm:
                palm_f += f
                palm_d = max(palm_d, d)
        return HandContacts(force, np.maximum(depth, 0.0),
                            FingerContact(normal_force_n=float(palm_f), penetration_m=float(max(palm_d, 0.0))))


class RobotiqHand:
    """Mixin: an engine backend whose hand is the articulated Robotiq model for the grasp's gripper."""

    gripper_model: ClassVar[str] = "robotiq"
    #: the engine's actuator command unit (what `set_command` takes), and the levels the calibration measures
    command_unit: ClassVar[str] = ""
    calibration_commands: ClassVar[tuple[float, ...]] = ()

    placement: HandPlacement | None = None
    _raw_command: float | None = None
    _transmission: TransmissionCurve | None = None

    # ---- engine side (the engine's robotiq module implements these) --------------------------------------
    def _engine_set_command(self, command: float, closing_speed_m_s: float) -> None:
        raise NotImplementedError

    def _engine_contacts(self) -> HandContacts:
        """The object's contacts on the hand now (the engine lists them, `HandParts.sum` adds them up)."""
        raise NotImplementedError

    # ---- contacts and the palm check, the same in every engine --------------------------------------------
    def _engine_pad_forces(self) -> np.ndarray:
        return self._engine_contacts().pad_force_n

    def _engine_finger_contacts(self) -> list[FingerContact]:
        return self._engine_contacts().fingers()

    def palm_contact(self) -> FingerContact:
        """The palm against the object now: summed normal force (N) and deepest penetration (m)."""
        return self._engine_contacts().palm

    def _monitor(self) -> None:
        """The engine-neutral checks, plus the palm: pushed deeper than `max_penetration_m` into the object is as
        invalid as a finger that is (the parametric hand has no palm)."""
        super()._monitor()  # type: ignore[misc]
        palm = self.palm_contact()
        if palm.penetration_m > self.config.max_penetration_m:  # type: ignore[attr-defined]
            self._invalid(f"the palm penetrates the object by {palm.penetration_m * 1000:.1f} mm")  # type: ignore[attr-defined]

    # ---- shared ------------------------------------------------------------------------------------------
    def setup(self, obj: RigidObject, grasp: Grasp, contact_model: ContactModel, fingertip: str = "pad") -> None:
        if fingertip != "pad":
            raise UserError("the robotiq gripper model touches with its own pads: use --fingertip pad "
                            "(point fingertips exist only on the parametric hand)")
        self._transmission = None
        super().setup(obj, grasp, contact_model, fingertip)  # type: ignore[misc]

    def _place_hand(self, obj: RigidObject, grasp: Grasp) -> None:
        """Called by Backend.setup between the parametric geometry and the engine build."""
        self.placement = place_hand(obj, grasp, self.gripper, robotiq_model(grasp.gripper))  # type: ignore[attr-defined]

    def transmission(self) -> TransmissionCurve:
        """The shipped command -> pad force curve for this engine and model (UserError when none is shipped)."""
        if self._transmission is None:
            assert self.placement is not None
            curve = load_transmission(self.name, self.placement.model.key)  # type: ignore[attr-defined]
            check_measured_with(curve, self.version)  # type: ignore[attr-defined]
            self._transmission = curve
        return self._transmission

    def command_for_force(self, force_n: float) -> float:
        """The actuator command that gives `force_n` (N) at each pad at this grasp's width (0 for no force)."""
        assert self.placement is not None
        return 0.0 if force_n <= 0 else self.transmission().command_for(force_n, self.placement.width_m)

    def _engine_set_grip(self, force_n: float, closing_speed_m_s: float) -> None:
        command = self._raw_command if self._raw_command is not None else self.command_for_force(force_n)
        self._engine_set_command(command, closing_speed_m_s)

    def set_command(self, command: float | None) -> None:
        """Drive the actuator with a raw command (engine units, `command_unit`); None returns to force control."""
        self._raw_command = None if command is None else float(command)
        self._engine_set_grip(self.grip_force_n, self.config.closing_speed_m_s)  # type: ignore[attr-defined]

    def pad_forces(self) -> np.ndarray:
        """Normal force (N) of the object on each finger's pad."""
        return np.asarray(self._engine_pad_forces(), dtype=float)

    def hand_description(self) -> dict[str, Any]:
        """What results record about the hand (model, widths, the calibration used)."""
        assert self.placement is not None
        d: dict[str, Any] = {"gripper_model": "robotiq", "model": self.placement.model.key,
                             "width_m": self.placement.width_m, "clearance_m": self.placement.clearance_m,
                             "command_unit": self.command_unit,
                             "links_at_contact": list(self.placement.links_at_contact),
                             "notes": list(self.placement.notes)}
        if self._transmission is not None:
            d["calibration"] = self._transmission.label()
        return d


def pad_force_shares(placement: HandPlacement) -> np.ndarray:
    """Per model finger, the fraction of the grip force its pad must push so that the pads' forces balance in
    the plane normal to the approach (no net push on the object), largest 1.

    The 2F-85: (1, 1), by symmetry (one actuator drives both). The 3-Finger: the shares nearest to all-ones
    with sum_k w_k c_k = 0 (in-plane closing directions c_k); two fingers side by side against the middle
    one get (0.5, 0.5, 1), which is where the parametric hand's force-limited fingers settle too. Equal pushes
    instead shove the object into the middle finger and back-drive it (measured in PyBullet, MuJoCo and SAPIEN).
    A grasp whose pads cannot balance with pushing forces only is refused.
    """
    n = placement.model.n_fingers
    if len(placement.model.actuated) == 1:
        return np.ones(n)
    a = placement.approach / np.linalg.norm(placement.approach)
    C = np.asarray(placement.closing, dtype=float)
    C = C - np.outer(C @ a, a)
    ones = np.ones(n)
    w = ones - C @ (np.linalg.pinv(C, rcond=1e-6) @ ones)
    if np.min(w) <= 1e-6 * np.max(np.abs(w)):
        raise HandUnreachable("the Robotiq 3-Finger's pads cannot balance on this grasp with pushing forces only")
    return w / np.max(w)


def driver_torque_shares(placement: HandPlacement) -> np.ndarray:
    """Per actuated joint (model order), the factor on the command so that each pad pushes its
    `pad_force_shares` fraction: the share divided by that finger's lever (pad travel along its normal per
    radian of its driver at the contact pre-shape, from the URDF kinematics), normalised to mean 1."""
    w = pad_force_shares(placement)
    if len(placement.model.actuated) == 1:
        return np.ones(1)
    kin = UrdfKinematics(placement.model)
    travel = []
    for k, driver in enumerate(placement.model.actuated):
        q = placement.joints_contact[driver]
        f0 = kin.pad_faces({**placement.joints_contact, driver: q - 1e-4})
        f1 = kin.pad_faces({**placement.joints_contact, driver: q + 1e-4})
        travel.append(abs(float((f1.centres_m[k] - f0.centres_m[k]) @ f1.normals[k])) / 2e-4)
    # pad force per torque is 1 / travel per radian (virtual work): torque_k = w_k F travel_k
    t = w * np.asarray(travel)
    return t / t.mean()
