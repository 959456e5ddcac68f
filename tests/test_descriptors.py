"""Training-free occupancy descriptors: hand-computed grids and a separation check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter
from sklearn.metrics import normalized_mutual_info_score

from distinct.clustering import agglomerative, bank_silhouette
from distinct.descriptors import occupancy_embedding, occupancy_grid


def test_occupancy_grid_counts_points_per_cell():
    # resolution 2: cell i covers [-1, 0) (0) or [0, 1] (1) on each axis; flat index
    # (x * 2 + y) * 2 + z
    pts = np.array([[[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5], [0.5, 0.5, 0.9], [1.0, -1.0, 0.0]]])
    grid = occupancy_grid(pts, resolution=2, sigma=0)
    expected = np.zeros(8)
    expected[0] = 1      # (0, 0, 0)
    expected[7] = 2      # (1, 1, 1) twice
    expected[5] = 1      # x = 1.0 clipped into cell 1, y = -1 -> 0, z = 0 -> 1: (1, 0, 1)
    np.testing.assert_allclose(grid[0], expected / 4)


def test_blur_is_scipys_gaussian_filter_of_the_counts():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, size=(3, 200, 3))
    raw = occupancy_grid(pts, resolution=6, sigma=0) * 200
    blurred = occupancy_grid(pts, resolution=6, sigma=0.8)
    for s in range(3):
        ref = gaussian_filter(raw[s].reshape(6, 6, 6), 0.8, mode="constant").ravel()
        np.testing.assert_allclose(blurred[s], ref / ref.sum(), rtol=1e-5, atol=1e-7)
    assert np.allclose(blurred.sum(axis=1), 1.0, atol=1e-5)


def test_embedding_separates_shapes_by_where_their_material_is():
    rng = np.random.default_rng(1)
    rod = np.stack([np.c_[rng.uniform(-0.9, 0.9, 300), rng.normal(0, 0.03, (300, 2))]
                    for _ in range(10)])
    plate = np.stack([np.c_[rng.normal(0, 0.03, 300), rng.uniform(-0.9, 0.9, (300, 2))]
                      for _ in range(10)])
    z = occupancy_embedding(np.concatenate([rod, plate]), resolution=8, dims=6)
    assert z.shape == (20, 6) and np.allclose(np.linalg.norm(z, axis=1), 1, atol=1e-5)
    labels = np.repeat([0, 1], 10)
    found = agglomerative(z, 2, seed=0)
    assert normalized_mutual_info_score(labels, found) == pytest.approx(1.0)
    assert bank_silhouette(z, found) > 0.5
    assert bank_silhouette(z, np.zeros(20, int)) == -1.0


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="points must be"):
        occupancy_grid(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="resolution"):
        occupancy_grid(np.zeros((1, 4, 3)), resolution=1)
    with pytest.raises(ValueError, match=">= 2 shapes"):
        occupancy_embedding(np.zeros((1, 4, 3)))
