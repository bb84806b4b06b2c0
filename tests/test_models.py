"""Data model: defaults, JSON round trips and a clear message for every malformed field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec, load_json_model, parse_model, save_json_model


def test_contact_model_defaults_are_the_methods():
    cm = ContactModel()
    assert (cm.mu, cm.gamma, cm.cone_edges, cm.torque_scale) == (0.6, 0.3, 8, 1.0)


def test_grasp_round_trip(tmp_path):
    g = Grasp(gripper="three_finger", contacts=[(0.03, 0, 0), (-0.02, 0.02, 0), (-0.02, -0.02, 0)])
    p = tmp_path / "g.json"
    save_json_model(g, p)
    assert load_json_model(Grasp, p) == g


def test_object_spec_round_trip(tmp_path):
    s = ObjectSpec(source="builtin:box", mass=0.5, com=(0.01, 0, 0))
    p = tmp_path / "o.json"
    save_json_model(s, p)
    assert load_json_model(ObjectSpec, p) == s


def test_default_closing_points_toward_centroid():
    g = Grasp(contacts=[(0.05, 0.01, 0), (-0.03, 0.01, 0)])
    np.testing.assert_allclose(g.closing_array(), [[-1, 0, 0], [1, 0, 0]])


def test_default_approach_is_top_down_and_normal_to_closing():
    g = Grasp(contacts=[(0.03, 0, 0), (-0.03, 0, 0)])
    a = g.approach_array()
    np.testing.assert_allclose(a, [0, 0, -1])
    g2 = Grasp(contacts=[(0, 0, 0.03), (0, 0, -0.03)])
    a2 = g2.approach_array()
    assert abs(np.dot(a2, [0, 0, 1])) < 1e-9 and np.isclose(np.linalg.norm(a2), 1)


def test_closing_directions_are_normalised():
    g = Grasp(contacts=[(0.03, 0, 0), (-0.03, 0, 0)], closing=[(-2, 0, 0), (3, 0, 0)])
    np.testing.assert_allclose(g.closing_array(), [[-1, 0, 0], [1, 0, 0]])


@pytest.mark.parametrize(
    "data, fragment",
    [
        ({"contacts": [[0, 0, 0]]}, "needs 2 contacts"),
        ({"gripper": "three_finger", "contacts": [[0, 0, 0], [1, 0, 0]]}, "needs 3 contacts"),
        ({"gripper": "four_finger", "contacts": [[0, 0, 0], [1, 0, 0]]}, "gripper"),
        ({"contacts": [[0, 0, 0], [0, 0, 0]]}, "coincide"),
        ({"contacts": [[0, 0], [1, 0, 0]]}, "contacts.0"),
        ({"contacts": [[0, 0, "x"], [1, 0, 0]]}, "contacts.0"),
        ({"contacts": [[0, 0, float("nan")], [1, 0, 0]]}, "finite"),
        ({"contacts": [[0, 0, 0], [1, 0, 0]], "closing": [[0, 0, 0], [1, 0, 0]]}, "non-zero"),
        ({"contacts": [[0, 0, 0], [1, 0, 0]], "closing": [[1, 0, 0]]}, "one direction per finger"),
        ({"contacts": [[0, 0, 0], [1, 0, 0]], "approach": [0, 0, 0]}, "non-zero"),
        ({"contacts": [[0, 0, 0], [1, 0, 0]], "extra": 1}, "extra"),
    ],
)
def test_bad_grasp_fields_give_one_line_errors(data, fragment):
    with pytest.raises(UserError) as err:
        parse_model(Grasp, data, "grasp")
    assert fragment in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "data, fragment",
    [({"mu": 0}, "mu"), ({"mu": -1}, "mu"), ({"gamma": -0.1}, "gamma"), ({"cone_edges": 2}, "cone_edges"),
     ({"torque_scale": 0}, "torque_scale"), ({"mu": "a"}, "mu")],
)
def test_bad_contact_model_fields(data, fragment):
    with pytest.raises(UserError, match=fragment):
        parse_model(ContactModel, data, "contact model")


@pytest.mark.parametrize("data, fragment", [({"source": ""}, "source"), ({"source": "a.obj", "mass": 0}, "mass"),
                                            ({"source": "a.obj", "com": [0, 0]}, "com")])
def test_bad_object_spec_fields(data, fragment):
    with pytest.raises(UserError, match=fragment):
        parse_model(ObjectSpec, data, "object")


def test_json_file_errors(tmp_path):
    with pytest.raises(UserError, match="not found"):
        load_json_model(Grasp, tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(UserError, match="not valid JSON"):
        load_json_model(Grasp, bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps([1, 2]))
    with pytest.raises(UserError, match="invalid grasp"):
        load_json_model(Grasp, wrong)
