"""Steps every family shares: the gripper-fit check of the trial's hand, and the optional collision filter."""

from __future__ import annotations

from advgrasp_xsim.backends.grippers import build_gripper
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.suite.collision import CollisionChecker
from advgrasp_xsim.suite.settings import CollisionSettings


def fits_gripper(obj: RigidObject, grasp: Grasp) -> bool:
    """True when the trial's pad hand can be built for the grasp (stroke / opening, parallel jaw lines)."""
    try:
        build_gripper(obj, grasp, "pad")
    except UserError:
        return False
    return True


def make_checker(obj: RigidObject, checker: CollisionChecker | None, check_collision: bool) -> CollisionChecker | None:
    """The collision checker to use: the one passed, a new one, or none when collisions are not checked."""
    if not check_collision:
        return None
    return checker if checker is not None else CollisionChecker(obj, CollisionSettings())


def default_cm(cm: ContactModel | None) -> ContactModel:
    return cm if cm is not None else ContactModel()
