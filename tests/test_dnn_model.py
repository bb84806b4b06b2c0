"""The PointNetGPD network: shapes, determinism, order invariance, and a tiny training run that overfits."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason='PyTorch not installed: pip install -e ".[dnn]"')

from advgrasp_xsim.dnn.model import PointNetGPD, good_probability  # noqa: E402
from advgrasp_xsim.dnn.train import seed_torch, train_model  # noqa: E402


def test_forward_gives_two_logits_per_cloud_for_any_point_count():
    seed_torch(0)
    model = PointNetGPD().eval()
    for n in (750, 100):
        out = model(torch.randn(3, n, 3) * 0.02)
        assert out.shape == (3, 2) and torch.isfinite(out).all()
    p = good_probability(model, torch.randn(4, 750, 3) * 0.02)
    assert p.shape == (4,) and bool(((p >= 0) & (p <= 1)).all())


def test_same_seed_same_network_and_outputs_and_point_order_does_not_matter():
    x = torch.randn(2, 750, 3) * 0.02
    seed_torch(7)
    a = PointNetGPD().eval()
    seed_torch(7)
    b = PointNetGPD().eval()
    with torch.no_grad():
        ya, yb = a(x), b(x)
        assert torch.equal(ya, yb)
        assert torch.allclose(a(x[:, torch.randperm(750)]), ya, atol=1e-5)  # max pooling: a set function
    seed_torch(8)
    c = PointNetGPD().eval()
    with torch.no_grad():
        assert not torch.allclose(c(x), ya)


def _toy_clouds(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two plane patches per cloud (256 points: the network takes any count): parallel (1) or 40 degrees apart (0)."""
    clouds, labels = [], []
    for i in range(8):
        tilt = 0.0 if i % 2 else np.radians(40)
        u, v = rng.uniform(-0.015, 0.015, (2, 128)), rng.uniform(-0.01, 0.01, (2, 128))
        left = np.stack([u[0], 0.03 + np.tan(tilt) * u[0], v[0]], axis=1)
        right = np.stack([u[1], -0.03 * np.ones(128), v[1]], axis=1)
        clouds.append(np.vstack([left, right]) + rng.normal(0, 0.0005, (256, 3)))
        labels.append(i % 2)
    return np.asarray(clouds, dtype=np.float32), np.asarray(labels)


def test_a_tiny_training_run_overfits_a_handful_of_examples():
    x, y = _toy_clouds(np.random.default_rng(0))
    model, curves = train_model(x[:, None], y, epochs=30, seed=0, batch_size=4)  # one view per grasp
    losses = [c["train_loss"] for c in curves]
    assert losses[-1] < 0.3 * losses[0]
    assert curves[-1]["lr"] < curves[0]["lr"]  # the cosine schedule decays
    pred = (good_probability(model, torch.from_numpy(x)).numpy() >= 0.5).astype(int)
    assert np.array_equal(pred, y)
    _, again = train_model(x[:, None], y, epochs=30, seed=0, batch_size=4)
    assert [c["train_loss"] for c in again] == losses  # seeded and deterministic


def test_early_stopping_keeps_the_best_validation_epoch():
    x, y = _toy_clouds(np.random.default_rng(0))
    vx, vy = _toy_clouds(np.random.default_rng(1))
    vy = 1 - vy  # validation labels flipped: the better it fits training, the worse validation gets
    model, curves = train_model(x[:, None], y, vx[:, None], vy, epochs=40, seed=0, batch_size=4, patience=2)
    assert len(curves) < 40  # stopped early
    best = min(curves, key=lambda c: c["val_loss"])
    assert [c["epoch"] for c in curves][-1] == best["epoch"] + 2  # patience 2 after the best epoch
    from advgrasp_xsim.dnn.train import all_views, logits_of

    lx, ly = all_views(vx[:, None], vy)
    got = float(torch.nn.functional.cross_entropy(torch.from_numpy(logits_of(model, lx)), torch.from_numpy(ly)))
    assert got == pytest.approx(best["val_loss"], rel=1e-5)  # the model returned has the best epoch's weights


def test_point_dropout_keeps_the_count_and_only_the_cloud_s_own_points():
    from advgrasp_xsim.dnn.train import augment

    x, _ = _toy_clouds(np.random.default_rng(0))
    out = augment(x, np.random.default_rng(3), (0.4, 0.4))
    assert out.shape == x.shape
    for a, b in zip(x, out):
        own = {tuple(p) for p in a}
        assert all(tuple(p) in own for p in b)
        assert len({tuple(p) for p in b}) <= round(0.6 * len(a))  # 40 % of the points are gone


def test_run_training_writes_weights_and_a_strict_json_record(tmp_path, monkeypatch):
    import hashlib
    import json

    from advgrasp_xsim.dnn import data
    from advgrasp_xsim.dnn.api import load_pointnetgpd
    from advgrasp_xsim.dnn.train import run_training

    sources = [f"pybullet_data:random/{k}" for k in (1, 3, 4, 6, 11)] + ["builtin:box?size=0.04,0.06,0.08&edge=0.015"]
    monkeypatch.setattr(data, "training_objects", lambda n, m: sources)
    seen: list[tuple[int, int]] = []
    out = tmp_path / "w.pt"
    rec = run_training(out, seed=1, epochs=2, pool=40, per_class=3, patience=5,
                       epoch_progress=lambda e, n, entry: seen.append((e, n)), figures=tmp_path / "fig")
    assert seen == [(1, 2), (2, 2)]
    stored = json.loads(out.with_suffix(".json").read_text())  # strict JSON (no NaN) by construction
    assert stored == json.loads(json.dumps(rec))
    assert stored["weights_sha256"] == hashlib.sha256(out.read_bytes()).hexdigest()
    assert stored["counts"]["train"]["good"] + stored["counts"]["train"]["bad"] == stored["train"]["examples"] > 0
    assert stored["split"]["objects"] == {"train": 4, "validation": 1, "test": 1}
    ho = stored["held_out"]
    assert {"accuracy", "balanced_accuracy", "roc_auc", "ece", "confusion_matrix"} <= set(ho)
    assert sum(map(sum, ho["confusion_matrix"])) == ho["examples"]
    assert stored["temperature"] > 0 and len(stored["curves"]) == 2
    assert all((tmp_path / "fig" / f).is_file() for f in stored["figures"])
    assert stored["sampler"]["name"] == "suite" and "mu_min" in stored["label_rule"]
    assert load_pointnetgpd(str(out)) is not None  # the file loads as PointNetGPD weights
