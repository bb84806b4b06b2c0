"""The per-object example cache of `dnn train --data-cache`, the seeded object split and the object list."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from advgrasp_xsim.dnn import data
from advgrasp_xsim.errors import UserError

SOURCE = "pybullet_data:random/4"  # has both good and bad grasps in a small pool


def _build(tmp_path, **kw):
    return data.build_dataset(3, [SOURCE], pool=20, per_class=3, views=2, cache_dir=tmp_path, **kw)


def test_an_object_is_computed_once_then_read_back_identically(tmp_path, monkeypatch):
    a = _build(tmp_path)
    files = list(tmp_path.rglob("*.npz"))
    assert len(files) == 1 and len(a.labels) > 0 and a.clouds.shape[1:] == (2, 750, 3)
    assert a.labels.sum() == len(a.labels) - a.labels.sum()  # balanced within the object

    def no_recompute(*args, **kwargs):
        raise AssertionError("recomputed a cached object")

    monkeypatch.setattr(data, "object_examples", no_recompute)
    b = _build(tmp_path)
    assert np.array_equal(a.clouds, b.clouds, equal_nan=True) and np.array_equal(a.labels, b.labels)
    assert b.objects[0].candidates == a.objects[0].candidates > 0
    with pytest.raises(AssertionError, match="recomputed"):  # other settings: another cache entry
        data.build_dataset(3, [SOURCE], pool=21, per_class=3, views=2, cache_dir=tmp_path)


@pytest.mark.parametrize("content", [b"", b"not a zip file", b"PK\x03\x04garbage"])
def test_a_cache_file_that_is_not_one_is_a_user_error(tmp_path, content):
    _build(tmp_path)
    path = next(tmp_path.rglob("*.npz"))
    path.write_bytes(content)
    with pytest.raises(UserError, match="not a data cache"):
        _build(tmp_path)


def test_another_object_s_cache_file_is_refused(tmp_path):
    _build(tmp_path)
    path = next(tmp_path.rglob("*.npz"))
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta["record"]["source"] = "pybullet_data:random/5"
    arrays["meta"] = np.array(json.dumps(meta))
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    with pytest.raises(UserError, match="another object"):
        _build(tmp_path)


def test_the_split_is_by_object_seeded_and_has_the_stated_fractions():
    sources = data.training_objects(100, 4)
    a, b, c = data.split_objects(sources, 0), data.split_objects(sources, 0), data.split_objects(sources, 1)
    assert a == b and a != c and set(a) == set(sources)
    counts = {s: sum(v == s for v in a.values()) for s in data.SPLITS}
    assert counts == {"train": 84, "validation": 18, "test": 18}


def test_objects_are_disjoint_from_advgrasp20_and_smaller_lists_are_prefixes():
    suite = json.loads(Path("suites/advgrasp20.json").read_text())
    suite_sources = {o["source"] for o in suite["objects"]}
    big, small = data.training_objects(1000, 40), data.training_objects(10, 3)
    assert len(set(big)) == len(big) == 1200 and not suite_sources & set(big)
    assert all(not s.startswith("objects:") and "banana" not in s for s in big)
    assert set(small) <= set(big)
