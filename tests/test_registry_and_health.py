"""Registry errors and the engine-neutral health checks."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.backends import health, registry
from advgrasp_xsim.backends.base import FingerContact, Pose, TrialConfig, pose_change
from advgrasp_xsim.backends.grippers import build_gripper
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.objects import load_object


def test_unknown_and_missing_engines_give_one_line_errors(monkeypatch):
    with pytest.raises(UserError, match="unknown engine"):
        registry.get_backend("havok")
    monkeypatch.setitem(registry.ENGINES, "ghost",
                        registry.BackendEntry("x.y", "Z", "ghost-physics", "ghost_physics_not_installed"))
    with pytest.raises(UserError, match="pip install ghost-physics"):
        registry.get_backend("ghost")
    assert "pybullet" in registry.available_engines()


def test_importing_backends_does_not_import_an_engine():
    import subprocess
    import sys

    code = "import sys, advgrasp_xsim.backends, advgrasp_xsim.protocols; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _inputs(**kw):
    obj = load_object("builtin:box")
    g = build_gripper(obj, default_grasp(obj), "point")
    base = dict(pose_world=Pose.identity(), hand=Pose.identity(), velocity=(np.zeros(3), np.zeros(3)),
                fingertips=np.array([[0.03, 0, 0], [-0.03, 0, 0]]),
                contacts=[FingerContact(normal_force_n=50, penetration_m=0.0001)] * 2, gripper=g, com=obj.com,
                moved_m=0.0, allowed_speed_m_s=2.0, config=TrialConfig())
    base.update(kw)
    return base


def test_health_reasons():
    assert health.assess(**_inputs()) == []
    nan = Pose(np.array([np.nan, 0, 0]), np.array([0, 0, 0, 1.0]))
    assert "non-finite" in health.assess(**_inputs(pose_world=nan))[0]
    far = Pose(np.array([0, 0, -0.6]), np.array([0, 0, 0, 1.0]))
    assert any("ejected" in r for r in health.assess(**_inputs(pose_world=far, moved_m=0.6)))
    assert any("speed" in r for r in health.assess(**_inputs(velocity=(np.array([0, 0, 9.0]), np.zeros(3)))))
    deep = [FingerContact(normal_force_n=50, penetration_m=0.008)] * 2
    assert any("penetrates" in r for r in health.assess(**_inputs(contacts=deep)))
    through = np.array([[-0.005, 0, 0], [-0.03, 0, 0]])  # finger 0 (closing -x) is past the centre plane
    assert any("finger 0 passed" in r for r in health.assess(**_inputs(fingertips=through)))
    # once the object has slipped away the fingers may close past its old centre: not an error
    assert health.assess(**_inputs(fingertips=through, moved_m=0.05)) == []


def test_pose_change_measures_com_displacement_and_rotation():
    com = np.array([0.01, 0.0, 0.0])
    q = np.array([0, 0, np.sin(np.radians(15) / 2), np.cos(np.radians(15) / 2)])
    ref = Pose.identity()
    turned = Pose(com - Pose(np.zeros(3), q).apply(com), q)  # 15 degrees about the CoM
    d, a = pose_change(ref, turned, com)
    assert d == pytest.approx(0.0, abs=1e-12) and a == pytest.approx(15.0)
    d, a = pose_change(ref, Pose(np.array([0, 0.03, 0.04]), ref.quaternion), com)
    assert d == pytest.approx(0.05) and a == pytest.approx(0.0)
