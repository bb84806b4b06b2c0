"""MuJoCo specifics: contact-parameter mapping, explicit mass properties, force control, coupling, bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="mujoco not installed (pip install mujoco)")

from advgrasp_xsim.backends.base import Disturbance  # noqa: E402
from advgrasp_xsim.backends.mujoco import MuJoCoBackend, MuJoCoSettings  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.models import ContactModel  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols import run_disturbance, run_trial, settled_hold  # noqa: E402

pytestmark = pytest.mark.engine


def _box_backend(tip: str = "point", cm: ContactModel = ContactModel(), settings: MuJoCoSettings | None = None,
                 gripper: str = "two_finger") -> MuJoCoBackend:
    obj = load_object("builtin:box")
    b = MuJoCoBackend(settings=settings)
    b.setup(obj, default_grasp(obj, gripper), cm, tip)
    return b


def test_every_finger_contact_gets_exactly_mu_and_gamma():
    """Explicit pairs only (no geom takes part in dynamic collisions), condim 4, friction (mu, mu, gamma)."""
    cm = ContactModel(mu=0.45, gamma=0.02)
    with _box_backend(cm=cm) as b:
        m = b._m
        assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
        assert m.npair == 2 * len(b.pieces.hulls)
        assert np.all(m.pair_dim == 4)
        assert np.allclose(m.pair_friction[:, :3], [0.45, 0.45, 0.02])
        assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        b.close_fingers(20.0)
        assert b._d.ncon >= 2
        for i in range(b._d.ncon):
            assert b._d.contact[i].dim == 4
            assert np.allclose(b._d.contact[i].friction[:3], [0.45, 0.45, 0.02])


def test_mass_properties_come_from_the_object_and_scale_with_mass():
    with _box_backend("pad") as b:
        m, body = b._m, b._obj_body
        assert m.body_mass[body] == pytest.approx(1.0)
        assert np.allclose(m.body_ipos[body], b.obj.com)
        assert sorted(m.body_inertia[body]) == pytest.approx(sorted(np.linalg.eigvalsh(b.obj.inertia)))
        b.set_mass(4.5)
        assert m.body_mass[body] == pytest.approx(4.5)
        assert sorted(m.body_inertia[body]) == pytest.approx(sorted(4.5 * np.linalg.eigvalsh(b.obj.inertia)))
        # Regression: MuJoCo places a geom whose frame equals the inertial frame from that frame; changing the
        # inertia at run time turned the box by 90 degrees into the open pads.
        b.reset()
        b.set_mass(4.5)
        mujoco.mj_forward(m, b._d)
        assert b._d.ncon == 0


def test_grip_force_is_exactly_f_with_pads_and_points():
    for tip in ("point", "pad"):
        with _box_backend(tip) as b:
            b.close_fingers(20.0)
            contacts = b.finger_contacts()
            assert [c.normal_force_n for c in contacts] == pytest.approx([20.0, 20.0], rel=1e-3)
            assert max(c.penetration_m for c in contacts) < 0.001


def test_fingers_move_together_after_closing():
    """An 8 ms axial push moves the coupled fingers together: their relative travel stays locked."""
    with _box_backend() as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        locked = float(b._m.eq_data[b._eq[0], 0])
        r = run_disturbance(b, snap, Disturbance(force_n=(300.0, 0.0, 0.0)))
        q = b._d.qpos[b._finger_qadr]
        assert r.valid
        assert abs((q[1] - q[0]) - locked) < 5e-4


def test_three_fingers_close_independently_and_all_press(late_first_finger):
    """Fingers are uncoupled while closing: one starting 1.5 mm too far out still arrives and presses with F."""
    obj = load_object("builtin:cylinder")
    with MuJoCoBackend() as b:
        b.setup(obj, default_grasp(obj, "three_finger"), ContactModel(), "point")
        b.close_fingers(30.0)
        assert [c.normal_force_n for c in b.finger_contacts()] == pytest.approx([30.0] * 3, rel=1e-2)
        assert np.all(b._d.eq_active[b._eq] == 1)  # coupled from the end of closing on


def test_results_record_engine_version_and_settings():
    with _box_backend() as b:
        assert b.version == f"mujoco {mujoco.__version__}"
        s = b.settings.model_dump()
        assert s["integrator"] == "discrete" and s["noslip_iterations"] > 0 and s["cone"] == "elliptic"


def test_missing_package_gives_one_line_message():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "from advgrasp_xsim.errors import UserError\n"
            "try:\n    import advgrasp_xsim.backends.mujoco\n"
            "except UserError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    msg = out.stdout.strip()
    assert "\n" not in msg and "pip install mujoco" in msg


def test_composite_object_pads_hold_and_restore_exactly():
    """A non-convex object becomes one mesh geom per CoACD piece, each paired with every fingertip."""
    obj = load_object("builtin:banana")
    with MuJoCoBackend() as b:
        b.setup(obj, default_grasp(obj), ContactModel(), "pad")
        assert b.pieces.method == "coacd" and len(b.pieces.hulls) > 1
        assert b._m.npair == 2 * len(b.pieces.hulls)
        hold, snap = settled_hold(b, 50.0, 1.0)
        assert hold.held
        d = Disturbance(force_n=(0.0, 0.0, -60.0))
        a = run_disturbance(b, snap, d)
        fresh = run_trial(b, 50.0, 1.0, d)
    assert a.displacement_m == fresh.displacement_m
