"""PyBullet specifics: friction mapping, force control, finger coupling, resets, composite objects."""

from __future__ import annotations

import numpy as np
import pytest

pb = pytest.importorskip("pybullet", reason="pybullet not installed (pip install pybullet)")

from advgrasp_xsim.backends.base import Disturbance  # noqa: E402
from advgrasp_xsim.backends.pybullet import PyBulletBackend, PyBulletSettings  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.models import ContactModel  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols import run_disturbance, run_trial, settled_hold  # noqa: E402

pytestmark = pytest.mark.engine


def _box_backend(settings=None, tip="point", cm=ContactModel()):
    obj = load_object("builtin:box")
    b = PyBulletBackend(settings=settings)
    b.setup(obj, default_grasp(obj), cm, tip)
    return b


def test_friction_mapping_and_mass_properties_are_set():
    cm = ContactModel(mu=0.45, gamma=0.02)
    with _box_backend(cm=cm) as b:
        info = pb.getDynamicsInfo(b._body, -1, physicsClientId=b._cid)
        assert info[1] == 1.0 and info[7] == 0.0  # object: lateral 1, spinning 0
        for j in b._fingers:
            f = pb.getDynamicsInfo(b._hand, j, physicsClientId=b._cid)
            assert f[1] == pytest.approx(0.45) and f[7] == pytest.approx(0.02)
        assert info[0] == pytest.approx(1.0)
        assert sorted(info[2]) == pytest.approx(sorted(np.linalg.eigvalsh(b.obj.inertia)))
        b.set_mass(3.0)  # inertia scales with the mass
        info = pb.getDynamicsInfo(b._body, -1, physicsClientId=b._cid)
        assert info[0] == pytest.approx(3.0)
        assert sorted(info[2]) == pytest.approx(sorted(3.0 * np.linalg.eigvalsh(b.obj.inertia)))


def test_object_frame_pose_and_grip_force_is_exactly_f():
    with _box_backend() as b:
        p = b.object_pose()
        assert np.allclose(p.position, 0.0) and abs(p.quaternion[3]) == pytest.approx(1.0)  # q and -q: same turn
        b.close_fingers(20.0)
        forces = [c.normal_force_n for c in b.finger_contacts()]
        assert forces == pytest.approx([20.0, 20.0], rel=1e-3)
        assert max(c.penetration_m for c in b.finger_contacts()) < 0.001


def test_fingers_move_together_after_closing():
    """An 8 ms axial push carries both coupled fingers; the object ends back between them."""
    with _box_backend() as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        r = run_disturbance(b, snap, Disturbance(force_n=(300.0, 0.0, 0.0)))
        q = [pb.getJointState(b._hand, j, physicsClientId=b._cid)[0] for j in b._fingers]
        assert r.valid
        assert abs((q[0] - q[1]) - b._offsets[0]) < 5e-4  # relative travel stayed locked


def test_reset_by_rebuild_equals_reset_by_restore():
    d = Disturbance(force_n=(0.0, 40.0, -90.0))
    out = []
    for rebuild in (True, False):
        with _box_backend(PyBulletSettings(rebuild_per_trial=rebuild)) as b:
            run_trial(b, 30.0, 2.0)  # history before the trial must not matter
            out.append(run_trial(b, 50.0, 1.0, d))
    assert out[0].displacement_m == out[1].displacement_m and out[0].rotation_deg == out[1].rotation_deg


def test_composite_object_pads_hold_and_restore_exactly():
    obj = load_object("builtin:banana")
    with PyBulletBackend() as b:
        b.setup(obj, default_grasp(obj), ContactModel(), "pad")
        assert b.pieces.method == "coacd" and len(b.pieces.hulls) > 1
        hold, snap = settled_hold(b, 50.0, 1.0)
        assert hold.held
        d = Disturbance(force_n=(0.0, 0.0, -60.0))
        a = run_disturbance(b, snap, d)
        fresh = run_trial(b, 50.0, 1.0, d)
    assert a.displacement_m == fresh.displacement_m


def test_every_convex_piece_of_a_many_piece_object_collides():
    """PyBullet's createCollisionShapeArray keeps 16 shapes and drops the rest silently: the object is built
    from one OBJ file with a convex hull per piece, and a finger on the 17th piece and later still meets it."""
    import pybullet as pb
    import trimesh

    obj = load_object("builtin:box")
    same = obj.with_mesh(trimesh.Trimesh(obj.mesh.vertices.copy(), obj.mesh.faces.copy(), process=False),
                         deformed=True)  # contact-exact pieces: many, the second finger's last
    grasp = default_grasp(obj, "two_finger")
    with PyBulletBackend() as b:
        b.setup(same, grasp, ContactModel(mu=0.6, gamma=0.3), "point")
        assert len(b.pieces.hulls) > 16
        assert len(pb.getCollisionShapeData(b._body, -1, physicsClientId=b._cid)) == len(b.pieces.hulls)
        b.reset()
        b.set_mass(1.0)
        b.set_gravity(False)
        b.close_fingers(9.0)
        # both point tips rest on the box's faces (+-30 mm), so the box stays where it was
        assert np.linalg.norm(b.object_pose().position) < 1e-3
