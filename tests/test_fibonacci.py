import numpy as np

from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere


def test_unit_spread_and_deterministic():
    d = fibonacci_sphere(50)
    assert d.shape == (50, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.array_equal(d, fibonacci_sphere(50))
    assert np.linalg.norm(d.mean(axis=0)) < 0.05  # balanced: no hemisphere favoured
    gaps = np.linalg.norm(d[:, None] - d[None], axis=-1) + 3 * np.eye(50)
    assert gaps.min(axis=1).min() > 0.3  # no two directions nearly coincide
