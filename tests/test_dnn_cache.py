"""The `dnn train --data-cache` file: found again under the name given, and a foreign file is refused, not used."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.dnn.data import Dataset, ObjectRecord, load_cache, save_cache
from advgrasp_xsim.dnn.frame import N_POINTS
from advgrasp_xsim.errors import UserError

SETTINGS = {"seed": 3, "n_random": 2, "pool": 8, "per_class": 3, "sampler": "suite"}


def _dataset() -> Dataset:
    rng = np.random.default_rng(0)
    return Dataset(rng.normal(size=(4, N_POINTS, 3)).astype(np.float32), np.array([0, 1, 0, 1]),
                   np.array([False, False, True, True]), [ObjectRecord("builtin:box", "train", candidates=8)])


def test_a_cache_is_read_back_under_the_name_given_and_only_for_its_settings(tmp_path):
    path = tmp_path / "examples.cache"  # no .npz suffix: numpy would add one to a bare path
    save_cache(path, SETTINGS, _dataset())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["examples.cache"]
    ds = load_cache(path, SETTINGS)
    assert ds is not None and ds.clouds.shape == (4, N_POINTS, 3) and ds.labels.tolist() == [0, 1, 0, 1]
    assert ds.objects[0].source == "builtin:box"
    assert load_cache(path, {**SETTINGS, "seed": 4}) is None  # other settings: rebuilt, not reused


@pytest.mark.parametrize("content", [b"", b"not a zip file", b"PK\x03\x04garbage"])
def test_a_file_that_is_not_a_cache_is_a_user_error(tmp_path, content):
    path = tmp_path / "d.npz"
    path.write_bytes(content)
    with pytest.raises(UserError, match="not a data cache"):
        load_cache(path, SETTINGS)
