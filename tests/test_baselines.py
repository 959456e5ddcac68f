"""The training-free importance baselines against hand-computed and brute-force values."""

from __future__ import annotations

import numpy as np
import pytest

from distinct.evaluation.baselines import population_rarity, surface_variation


def test_population_rarity_hand_computed():
    # scored cloud: a point at the origin and one at (3, 0, 0); two reference shapes
    points = np.array([[[0.0, 0, 0], [3.0, 0, 0]]])
    reference = np.array([[[0.0, 0, 0], [0.0, 1, 0]],      # distances 0 and 3
                          [[1.0, 0, 0], [1.0, 0, 0]]])     # distances 1 and 2
    np.testing.assert_allclose(population_rarity(points, reference), [[0.5, 2.5]])
    # leaving the first reference shape out (the scored shape's own copy)
    np.testing.assert_allclose(population_rarity(points, reference, exclude=np.array([0])),
                               [[1.0, 2.0]])


def test_population_rarity_matches_brute_force_and_singles_out_extra_parts():
    rng = np.random.default_rng(0)
    reference = rng.normal(size=(5, 64, 3))
    points = rng.normal(size=(3, 32, 3))
    brute = np.stack([np.mean([np.linalg.norm(p[:, None] - ref[None], axis=-1).min(1)
                               for j, ref in enumerate(reference) if j != own], axis=0)
                      for p, own in zip(points, [1, -1, 4], strict=True)])
    np.testing.assert_allclose(population_rarity(points, reference, np.array([1, -1, 4])),
                               brute, rtol=1e-5)
    # a shared plate plus one extra blob only the scored shape has: the blob is the rarest
    plate = np.c_[rng.uniform(-1, 1, (200, 2)), np.zeros(200)]
    refs = np.stack([plate + rng.normal(0, 0.01, plate.shape) for _ in range(4)])
    blob = rng.normal([0, 0, 0.5], 0.05, (20, 3))
    scored = np.concatenate([plate[:100], blob])[None]
    r = population_rarity(scored, refs)[0]
    assert r[100:].min() > r[:100].max()


def test_population_rarity_rejects_bad_input():
    with pytest.raises(ValueError, match="must be"):
        population_rarity(np.zeros((2, 3)), np.zeros((1, 4, 3)))
    with pytest.raises(ValueError, match="besides each scored shape's own copy"):
        population_rarity(np.zeros((1, 4, 3)), np.zeros((1, 4, 3)), exclude=np.array([0]))
    with pytest.raises(ValueError, match="one entry per scored shape"):
        population_rarity(np.zeros((2, 4, 3)), np.zeros((3, 4, 3)), exclude=np.array([0]))


def test_surface_variation_plane_and_line():
    rng = np.random.default_rng(1)
    plane = np.c_[rng.uniform(-1, 1, (300, 2)), np.zeros(300)]
    np.testing.assert_allclose(surface_variation(plane, 16), 0.0, atol=1e-9)
    blob = rng.normal(size=(300, 3))
    assert surface_variation(blob, 32).mean() > 0.15  # isotropic clutter: up to 1/3


def test_rarity_provider_reference_and_subsampling():
    from types import SimpleNamespace

    from distinct.evaluation.importance import RarityImportance

    rng = np.random.default_rng(2)
    reference = rng.normal(size=(10, 50, 3)).astype(np.float32)
    provider = RarityImportance(SimpleNamespace(points=reference), max_reference=4)
    np.testing.assert_array_equal(provider.reference, reference[[0, 3, 6, 9]])  # evenly spaced
    points = rng.normal(size=(2, 20, 3)).astype(np.float32)
    np.testing.assert_allclose(provider(points), population_rarity(points, reference[[0, 3, 6, 9]]),
                               rtol=1e-6)
    assert not provider.seeded and not provider.supervised
    with pytest.raises(ValueError, match="reference must hold"):
        RarityImportance(np.zeros((4, 3)))
