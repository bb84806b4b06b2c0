"""SAPIEN-specific behaviour: how the contact model maps onto PhysX, mass properties, restore, failure flags.

The engine-neutral conformance suite (tests/conformance) covers the trial; these tests pin down the PhysX
rules the backend relies on (docs/ENGINES.md, SAPIEN section), each in well under a second of simulation.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from advgrasp_xsim.backends import base as base_mod
from advgrasp_xsim.backends.base import Disturbance, pose_change
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.registry import get_backend, is_installed
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import ContactModel, ObjectSpec
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols import run_disturbance, run_trial, settled_hold

pytestmark = [
    pytest.mark.engine,
    pytest.mark.skipif(not is_installed("sapien"), reason="engine 'sapien' not installed (pip install sapien)"),
]

BOX = load_object("builtin:box")
GRASP = default_grasp(BOX)


def _backend(cm: ContactModel = ContactModel(), fingertip: str = "point", obj=BOX, **settings):
    from advgrasp_xsim.backends.sapien import SapienSettings

    b = get_backend("sapien", settings=SapienSettings(**settings))
    b.setup(obj, GRASP, cm, fingertip)
    return b


def _closed(b, force_n: float) -> None:
    """Squeeze with gravity off until the fingers rest on the box."""
    b.reset()
    b.set_gravity(False)
    b.close_fingers(force_n)
    assert not b.stopped


def _turn_under_torque(b, torque_nm: float, seconds: float = 0.3) -> float:
    """Degrees the box turns about the grasp axis (x) under a constant torque, gravity off."""
    ref = b.object_pose_in_hand()
    tau = np.array([torque_nm, 0.0, 0.0], dtype=np.float32)
    for _ in range(round(seconds / b.dt)):
        b._body.add_force_torque(np.zeros(3, dtype=np.float32), tau, "force")
        b._scene.step()
    return pose_change(ref, b.object_pose_in_hand(), BOX.com)[1]


def test_missing_sapien_is_one_clear_line_and_other_engines_still_run():
    code = (
        "import sys; sys.modules['sapien'] = None\n"
        "from advgrasp_xsim.errors import UserError\n"
        "from advgrasp_xsim.backends import registry\n"
        "assert 'sapien' in registry.available_engines() and not registry.is_installed('sapien')\n"
        "try:\n    registry.get_backend('sapien')\nexcept UserError as e:\n    print('registry:', e)\n"
        "try:\n    import advgrasp_xsim.backends.sapien\nexcept UserError as e:\n    print('module:', e)\n"
        "if registry.is_installed('pybullet'):\n    registry.get_backend('pybullet').close(); print('pybullet ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "registry: engine 'sapien' is not installed: pip install sapien" in out
    assert "module: engine 'sapien' is not installed: pip install sapien" in out  # the one message, both ways
    if is_installed("pybullet"):
        assert "pybullet ok" in out


def test_backend_module_imports_the_real_engine_lazily():
    code = ("import sys, advgrasp_xsim.backends, advgrasp_xsim.protocols; print('sapien' in sys.modules)\n"
            "import advgrasp_xsim.backends.sapien as m; print(m.sapien.__name__, hasattr(m.sapien, 'Scene'), "
            "'advgrasp_xsim' in m.sapien.__file__)")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "sapien", "True", "False"]


def test_mass_properties_come_from_the_mesh_not_the_hulls(monkeypatch):
    obj = load_object(ObjectSpec(source="builtin:box", com=(0.01, 0.02, -0.005), mass=0.7))
    lo, hi = obj.mesh.bounds
    mid = (lo[0] + hi[0]) / 2
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    halves = []
    for a, b in ((lo[0], mid), (mid, hi[0])):  # two convex pieces whose own mass properties would differ
        ext = np.array([b - a, hi[1] - lo[1], hi[2] - lo[2]])
        halves.append((np.array([a, lo[1], lo[2]]) + corners * ext, np.zeros((0, 3), dtype=np.int64)))
    pieces = ConvexPieces(hulls=tuple(halves), method="test", cache_file=None)
    monkeypatch.setattr(base_mod, "collision_pieces", lambda *args: pieces)
    with _backend(obj=obj) as b:
        body = b._body
        assert len(body.get_collision_shapes()) == 2
        assert body.get_mass() == pytest.approx(0.7)
        cm = body.get_cmass_local_pose()
        assert np.allclose(cm.p, obj.com, atol=1e-7)
        w, x, y, z = cm.q
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_quat([x, y, z, w]).as_matrix()
        inertia = rot @ np.diag(body.get_inertia()) @ rot.T
        assert np.allclose(inertia, obj.inertia, rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("fingertip", ["point", "pad"])
def test_squeeze_is_the_grip_force_on_average(fingertip):
    with _backend(fingertip=fingertip) as b:
        _closed(b, 30.0)
        forces = []
        for _ in range(50):  # every step: the per-step impulses alternate around the mean
            b.advance(b.dt)
            forces.append([c.normal_force_n for c in b.finger_contacts()])
        assert np.allclose(np.mean(forces, axis=0), 30.0, rtol=0.01)


def test_friction_is_exactly_mu_whatever_physx_combines():
    """Both materials carry mu, so PhysX's (average) combine gives mu: 2 mu F tangential is the limit."""
    f, mu = 20.0, 0.6
    moved = {}
    for frac in (0.95, 1.05):
        with _backend(ContactModel(mu=mu)) as b:
            _closed(b, f)
            ref = b.object_pose_in_hand()
            b.advance(0.3, force_n=np.array([0.0, frac * 2 * mu * f, 0.0]))
            moved[frac] = pose_change(ref, b.object_pose_in_hand(), BOX.com)[0]
    assert moved[0.95] < 1e-3 and moved[1.05] > 0.05, moved


def test_point_tips_hold_two_gamma_f_of_twist_and_no_more():
    """min_patch_radius = gamma / mu makes PhysX's single-anchor torsion limit gamma f_n per contact."""
    f, gamma = 20.0, 0.01
    limit = 2 * gamma * f
    with _backend(ContactModel(gamma=gamma)) as b:
        _closed(b, f)
        below = _turn_under_torque(b, 0.97 * limit)
        _closed(b, f)
        above = _turn_under_torque(b, 1.05 * limit)
    assert below < 2.0 and above > 10.0, (below, above)
    with _backend(ContactModel(gamma=gamma), torsion="off") as b:
        _closed(b, f)
        assert _turn_under_torque(b, 0.3 * limit) > 10.0  # PhysX has no torsion of its own for one point


def test_pads_twist_resistance_comes_from_the_patch_not_gamma():
    """PhysX applies the torsional setting only to single-anchor patches; a pad's patch has two."""
    turned = []
    for gamma in (0.001, 0.3):
        with _backend(ContactModel(gamma=gamma), fingertip="pad") as b:
            _closed(b, 20.0)
            turned.append(_turn_under_torque(b, 0.1))
    assert turned[0] == turned[1] and turned[0] < 1.0


def test_replay_restore_is_verified_and_state_restore_is_close():
    d = Disturbance(force_n=(0.0, 80.0, 0.0))
    with _backend() as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        exact = run_disturbance(b, snap, d)
        bad = dataclasses.replace(snap, engine_state=dataclasses.replace(snap.engine_state, packed=b"tampered"))
        with pytest.raises(RuntimeError, match="did not reproduce"):
            b.restore(bad)
    with _backend(restore="state") as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        approx = run_disturbance(b, snap, d)
    assert exact.held and approx.held
    assert approx.displacement_m == pytest.approx(exact.displacement_m, abs=1e-4)


def test_detached_disturbances_equal_the_replayed_ones_without_a_replay():
    """MaxED's disturbances run forked from the live scene: bit-identical to restoring by replay, and the scene
    stays at the snapshot (nothing rebuilt); with fork_runs off the same results come by replay."""
    ds = [Disturbance(force_n=(0.0, 80.0, 0.0)), Disturbance(force_n=(0.0, 0.0, -600.0))]
    with _backend() as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        builds = b._builds
        detached = [run_disturbance(b, snap, d, detached=True) for d in ds]
        assert b._builds == builds and b.trial_state.steps == snap.state.steps
        replayed = [run_disturbance(b, snap, d) for d in ds]
        assert b._builds > builds
        b.fork_runs = False
        unforked = [run_disturbance(b, snap, d, detached=True) for d in ds]
    assert [r.outcome for r in detached] == ["held", "slipped"]
    for r in (replayed, unforked):
        assert [(x.displacement_m, x.rotation_deg, x.sim_seconds) for x in r] == \
            [(x.displacement_m, x.rotation_deg, x.sim_seconds) for x in detached]


def test_squeeze_the_solver_cannot_hold_is_invalid_not_a_slip():
    with _backend() as b:
        b.reset()
        b.set_gravity(False)
        b.close_fingers(1e5)  # PhysX pushes the clamp through the box at about the closing speed
        b.advance(0.3)
        assert b.health() and "drifting" in b.health()[0] and not b.released


def test_fingers_move_on_their_own_until_coupled_then_together():
    push = np.array([30.0, 0.0, 0.0])  # along the grasp axis, more than one finger's 20 N
    with _backend() as b:
        b.reset()
        b.set_gravity(False)
        b.set_grip_force(20.0)
        b.advance(0.4)  # closing, uncoupled: each finger stops where it meets the box
        x0 = b.object_pose().position[0]
        b.advance(0.1, force_n=push)
        free = b.object_pose().position[0] - x0
        b.close_fingers()  # uncouples (rebuilt scene, same state), re-closes, couples
        assert b._offsets is not None and not b.stopped
        x1 = b.object_pose().position[0]
        b.advance(0.1, force_n=push)
        locked = b.object_pose().position[0] - x1
        assert b._coupling_stretch() < 5e-4
    assert free > 0.01 and abs(locked) < 1e-3, (free, locked)


def test_composite_object_pads_hold_and_restore_exactly():
    """A CoACD-decomposed body (several convex shapes on one rigid body) holds and restores bit-exactly."""
    obj = load_object("builtin:banana")
    with get_backend("sapien") as b:
        b.setup(obj, default_grasp(obj), ContactModel(), "pad")
        assert b.pieces.method == "coacd" and len(b._body.get_collision_shapes()) == len(b.pieces.hulls) > 1
        hold, snap = settled_hold(b, 50.0, 1.0)
        assert hold.held
        d = Disturbance(force_n=(0.0, 0.0, -60.0))
        a = run_disturbance(b, snap, d)
        fresh = run_trial(b, 50.0, 1.0, d)
    assert a.valid and a.displacement_m == fresh.displacement_m
