"""score_grasps and the plug-in contract: a user's callable is found and used; bad ones are one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from advgrasp_xsim.dnn import require_torch
from advgrasp_xsim.dnn.api import WEIGHTS_PATH, grasp_cloud, score_grasps
from advgrasp_xsim.dnn.frame import CLOSING_HALF_EXTENTS_M
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import load_object

CLI = [sys.executable, "-m", "advgrasp_xsim.cli"]

PLUGIN = textwrap.dedent("""
    import numpy as np
    CALLS = []

    def width_score(cloud, grasp):
        CALLS.append((cloud.copy(), grasp))
        return float(np.clip(len(cloud) / 1000.0, 0.0, 1.0))

    def too_big(cloud, grasp):
        return 1.5

    def text(cloud, grasp):
        return "good"

    def boom(cloud, grasp):
        raise RuntimeError("model file missing")
""")


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "my_grasp_net.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("my_grasp_net", None)
    yield tmp_path
    sys.modules.pop("my_grasp_net", None)


def _box_grasps(obj) -> list[Grasp]:
    g0 = default_grasp(obj)  # along x through the centre
    g1 = Grasp(contacts=[(0, 0.05, 0.01), (0, -0.05, 0.01)], closing=[(0, -1, 0), (0, 1, 0)], approach=(0, 0, -1))
    return [g0, g1]


def test_a_user_callable_is_found_and_given_the_cropped_cloud_and_the_grasp(plugin):
    obj = load_object("builtin:box")
    grasps = _box_grasps(obj)
    scores = score_grasps(obj, grasps, classifier="my_grasp_net:width_score", seed=3)
    import my_grasp_net

    assert [g for _, g in my_grasp_net.CALLS] == grasps
    for (cloud, g), s in zip(my_grasp_net.CALLS, scores):
        assert cloud.ndim == 2 and cloud.shape[1] == 3 and len(cloud) > 0
        assert np.all(np.abs(cloud) <= CLOSING_HALF_EXTENTS_M + 1e-12)  # gripper frame, inside the region
        np.testing.assert_array_equal(cloud, grasp_cloud(obj, g, seed=3))
        assert s == pytest.approx(min(len(cloud) / 1000, 1.0))
    # The score of a grasp does not depend on its batch: alone it scores the same.
    assert score_grasps(obj, grasps[1:], classifier="my_grasp_net:width_score", seed=3) == scores[1:]


@pytest.mark.parametrize("spec, message", [
    ("no_such_module_xyz:f", "cannot import 'no_such_module_xyz'"),
    ("my_grasp_net:missing", "has no attribute 'missing'"),
    ("my_grasp_net:CALLS", "is not callable"),
    ("my_grasp_net:too_big", "returned 1.5 for grasp 0; it must return a number in [0, 1]"),
    ("my_grasp_net:text", "returned 'good' for grasp 0"),
    ("my_grasp_net:boom", "failed on grasp 0: RuntimeError: model file missing"),
    ("resnet50", "unknown classifier 'resnet50'"),
])
def test_bad_classifiers_are_one_line_user_errors(plugin, spec, message):
    obj = load_object("builtin:box")
    with pytest.raises(UserError) as err:
        score_grasps(obj, [default_grasp(obj)], classifier=spec)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_cli_bad_dotted_path_is_a_one_line_error_with_exit_code_2(tmp_path):
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"gripper": "two_finger", "contacts": [[0.03, 0, 0], [-0.03, 0, 0]]}))
    r = subprocess.run([*CLI, "dnn", "score", "--object", "builtin:box", "--grasp", str(g),
                        "--classifier", "nowhere.at_all:net"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: classifier 'nowhere.at_all:net': cannot import")


def test_without_torch_the_message_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch now raises ImportError
    with pytest.raises(UserError, match=r'pip install -e "\.\[dnn\]"'):
        require_torch()


def test_a_plugin_needs_no_torch(plugin, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)
    obj = load_object("builtin:box")
    assert 0 < score_grasps(obj, [default_grasp(obj)], classifier="my_grasp_net:width_score")[0] <= 1


needs_weights = pytest.mark.skipif(not WEIGHTS_PATH.is_file(), reason="shipped PointNetGPD weights missing")


@needs_weights
def test_pointnetgpd_gives_a_probability_that_repeats_for_the_same_seed():
    pytest.importorskip("torch", reason='PyTorch not installed: pip install -e ".[dnn]"')
    obj = load_object("builtin:box")
    grasps = _box_grasps(obj)
    a = score_grasps(obj, grasps, seed=0)
    assert len(a) == 2 and all(0.0 <= p <= 1.0 for p in a)
    assert score_grasps(obj, grasps, seed=0) == a
    assert score_grasps(obj, grasps[:1], seed=0) == a[:1]
    assert score_grasps(obj, grasps, seed=1) != a  # another seed, another camera noise and resampling


@needs_weights
def test_cli_score_json(tmp_path):
    pytest.importorskip("torch", reason='PyTorch not installed: pip install -e ".[dnn]"')
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"gripper": "two_finger", "contacts": [[0.03, 0, 0], [-0.03, 0, 0]]}))
    r = subprocess.run([*CLI, "dnn", "score", "--object", "builtin:box", "--grasp", str(g), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert 0.0 <= data["probability_good"] <= 1.0 and data["points_in_closing_region"] > 0
    assert data["classifier"] == "pointnetgpd" and data["seed"] == 0


@needs_weights
def test_the_shipped_weights_match_their_training_record():
    import hashlib

    from advgrasp_xsim.dnn.api import classifier_id, shipped_record

    rec = shipped_record()
    sha = hashlib.sha256(WEIGHTS_PATH.read_bytes()).hexdigest()
    assert rec["weights_sha256"] == sha and classifier_id() == f"pointnetgpd@{sha[:12]}"
    assert classifier_id("pkg.mod:fn") == "pkg.mod:fn"
    ho = rec["held_out"]
    assert sum(map(sum, ho["confusion_matrix"])) == ho["examples"] == rec["counts"]["held_out_views"]
    assert {"accuracy", "balanced_accuracy", "roc_auc", "ece"} <= set(ho)
    # Object-disjoint: no test or validation object was trained on, and none is an AdvGrasp-20 object.
    part = {s: {o["source"] for o in rec["objects"] if o["split"] == s} for s in ("train", "validation", "test")}
    assert all(part.values()) and not part["test"] & part["train"] and not part["validation"] & part["train"]
    assert not part["test"] & part["validation"]
    assert all(s.startswith(("pybullet_data:random/", "builtin:")) and "banana" not in s
               for s in set().union(*part.values()))
