"""The aligned-part descriptor and the spectral-gap test of first clusters, against cases
whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from distinct.cluster_evidence import laplacian_spectrum, null_spectral_gap_test, spectral_gap
from distinct.clustering import spectral_knn
from distinct.data.unit_sphere import scale_axes_to_extent
from distinct.descriptors import (
    _region_quantiles,
    aligned_part_distances,
    aligned_part_embedding,
    classical_mds,
    landmark_mds,
)
from distinct.first_clusters import descriptor_clusters, trusted


def box_surface(rng: np.random.Generator, n: int, extent=(1.0, 0.5, 0.3)) -> np.ndarray:
    """``n`` points on the surface of an axis-aligned box of half-extents ``extent``."""
    pts = rng.uniform(-1, 1, size=(n, 3))
    axis = rng.integers(0, 3, size=n)
    pts[np.arange(n), axis] = rng.choice([-1.0, 1.0], size=n)
    return pts * np.asarray(extent)


def with_knob(rng: np.random.Generator, n: int, extent=(1.0, 0.5, 0.3)) -> np.ndarray:
    """A box whose last 6 % of points form a knob above its top face."""
    pts = box_surface(rng, n, extent)
    knob = int(0.06 * n)
    pts[-knob:] = rng.normal(scale=0.04, size=(knob, 3)) + [0.0, 0.0, extent[2] + 0.25]
    return pts


def test_a_stretched_copy_is_at_distance_zero_and_a_missing_part_is_far():
    rng = np.random.default_rng(0)
    box = box_surface(rng, 600)
    stretched = box * [1.25, 0.85, 1.1] + [0.3, -0.2, 0.1]  # proportions and position only
    knobbed = with_knob(np.random.default_rng(0), 600)
    dist = aligned_part_distances(np.stack([box, stretched, knobbed]), num_points=600)
    assert dist[0, 1] < 1e-6 and np.allclose(dist, dist.T) and np.all(np.diag(dist) == 0)
    assert dist[0, 2] > 20 * max(dist[0, 1], 1e-3)
    # the high quantile sees the knob (6 % of the points); the median does not
    median = aligned_part_distances(np.stack([box, knobbed]), num_points=600, quantile=0.5)
    assert median[0, 1] < 0.2 * dist[0, 2]


def test_regions_align_a_part_moved_a_little_and_keep_a_missing_part_far():
    rng = np.random.default_rng(8)
    knobbed = box_surface(rng, 800)
    knobbed[-48:] = rng.normal(scale=0.04, size=(48, 3)) + [0.0, 0.0, 1.3]  # its own region
    moved_knob = knobbed.copy()
    moved_knob[-48:, 0] += 0.15  # the same knob placed a little further along x
    plain = box_surface(rng, 800)
    shapes = np.stack([knobbed, moved_knob, plain])
    global_only = aligned_part_distances(shapes, num_points=800)
    regional = aligned_part_distances(shapes, num_points=800, regions=8, max_shift=0.1)
    converged = aligned_part_distances(shapes, num_points=800, regions=8, max_shift=0.1,
                                       region_steps=10)
    assert global_only[0, 1] > 0.1  # one scale cannot move the knob alone
    assert regional[0, 1] < 0.5 * global_only[0, 1] and converged[0, 1] < 1e-9
    assert min(regional[0, 2], converged[0, 2]) > 0.4  # the plain box still lacks the knob


def test_region_quantiles_are_numpys_quantile_in_each_region():
    rng = np.random.default_rng(10)
    for _ in range(50):
        values = rng.random(int(rng.integers(1, 60)))
        regions = rng.integers(0, 6, len(values))
        want = [np.quantile(values[regions == r], 0.9) if (regions == r).any() else 0.0
                for r in range(7)]
        assert np.allclose(_region_quantiles(values, regions, 7, 0.9), want)


def test_dense_targets_measure_against_every_pool_point():
    rng = np.random.default_rng(9)
    shapes = np.stack([box_surface(rng, 400), with_knob(rng, 400)])
    dense = aligned_part_distances(shapes, num_points=100, target_points=400, iterations=0)
    framed = scale_axes_to_extent(shapes)
    drawn = framed[:, np.random.default_rng(0).choice(400, 100, replace=False)]
    want = max(np.quantile(cdist(drawn[0], framed[1]).min(axis=1), 0.98),
               np.quantile(cdist(drawn[1], framed[0]).min(axis=1), 0.98))
    assert dense[0, 1] == pytest.approx(want, rel=1e-9)


def test_distance_is_the_quantile_of_brute_force_nearest_distances_without_alignment():
    rng = np.random.default_rng(1)
    a = box_surface(rng, 300)
    b = a.copy()
    b[:30] += [0.0, 0.0, 0.05]  # a shift too small to change the bounding box
    b[:30, 2] = np.clip(b[:30, 2], -0.3, 0.3)
    fa, fb = scale_axes_to_extent(a), scale_axes_to_extent(b)  # the bounding-box frame
    want = max(np.quantile(cdist(fa, fb).min(axis=1), 0.98),
               np.quantile(cdist(fb, fa).min(axis=1), 0.98))
    got = aligned_part_distances(np.stack([a, b]), num_points=300, quantile=0.98, iterations=0)
    assert want > 0.05  # the shifted points are what the quantile sees
    assert got[0, 1] == pytest.approx(want, rel=1e-9)


def test_classical_mds_recovers_euclidean_distances():
    x = np.random.default_rng(2).normal(size=(30, 3))
    z = classical_mds(cdist(x, x), dims=3)
    assert z.shape == (30, 3)
    assert np.allclose(cdist(z, z), cdist(x, x), atol=1e-8)


def test_landmark_mds_places_every_shape_as_classical_scaling_does():
    x = np.random.default_rng(6).normal(size=(40, 4))
    full = cdist(x, x)
    landmarks = np.arange(0, 40, 3)
    z = landmark_mds(full[:, landmarks], landmarks, dims=4)
    assert np.allclose(cdist(z, z), full, atol=1e-8)  # Euclidean distances: exact


def test_embedding_on_landmarks_measures_only_against_them():
    rng = np.random.default_rng(7)
    shapes = np.stack([box_surface(rng, 200) * rng.uniform(0.8, 1.2, size=3) for _ in range(8)])
    all_pairs = aligned_part_distances(shapes, num_points=200)
    some = aligned_part_distances(shapes, num_points=200, columns=np.array([1, 4]))
    assert np.allclose(some, all_pairs[:, [1, 4]])
    assert aligned_part_embedding(shapes, num_points=200, dims=3, landmarks=4).shape == (8, 3)


def test_spectral_gap_is_zero_for_separate_groups_and_the_test_tells_them_from_one_group():
    rng = np.random.default_rng(3)
    two = np.concatenate([rng.normal(size=(40, 5)), rng.normal(size=(40, 5)) + 12.0])
    one = rng.normal(size=(80, 5))
    assert spectral_gap(two, 2) == pytest.approx(0.0, abs=1e-9)
    assert spectral_gap(one, 2) > 0.01
    separated = null_spectral_gap_test(two, 2, num_references=9, seed=0)
    single = null_spectral_gap_test(one, 2, num_references=9, seed=0)
    assert separated["p_value"] == pytest.approx(0.1)  # the smallest with 9 references
    assert separated["statistic"] < separated["null_q05"]
    assert single["p_value"] > 0.1


def test_eigengap_ratio_is_small_for_two_groups_and_not_for_a_continuum():
    rng = np.random.default_rng(5)
    two = np.concatenate([rng.uniform(size=(50, 3)), rng.uniform(size=(50, 3)) + [3.0, 0, 0]])
    box = rng.uniform(size=(100, 3))  # a continuum in every direction
    separated = null_spectral_gap_test(two, 2, num_references=9)
    continuum = null_spectral_gap_test(box, 2, num_references=9)
    values = laplacian_spectrum(two)
    assert separated["gap_ratio"] == pytest.approx(values[1] / values[2])
    assert separated["gap_ratio"] < 0.05 and separated["separated"] == 1.0
    assert continuum["gap_ratio"] > 0.35 and continuum["separated"] == 0.0
    assert not trusted({**continuum, "silhouette": 1.0, "p_value": 0.0}, -1.0)
    # a rod is a continuum whose eigengap looks like types; its Gaussian references cut alike
    rod = rng.uniform(size=(100, 3)) * [10.0, 1.0, 1.0]
    assert not trusted({**null_spectral_gap_test(rod, 2, num_references=19), "silhouette": 1.0},
                       -1.0)


def test_aligned_first_clusters_find_the_knob_and_are_trusted_only_with_types():
    shapes, labels = [], []
    rng = np.random.default_rng(4)
    for i in range(24):
        extent = rng.uniform(0.8, 1.2, size=3) * [1.0, 0.5, 0.3]  # a continuum of proportions
        make = with_knob if i % 2 else box_surface
        shapes.append(make(rng, 400, tuple(extent)))
        labels.append(i % 2)
    points, labels = np.stack(shapes), np.asarray(labels)
    _, assignments, centroids, null = descriptor_clusters(
        aligned_part_embedding, spectral_knn, points, 2, 16, 0, null_spectral_gap_test)
    assert (assignments == labels).all() or (assignments == 1 - labels).all()
    assert centroids.shape == (2, 16) and trusted(null, -1.0)
    plain = points[labels == 0]
    _, _, _, null_one = descriptor_clusters(
        aligned_part_embedding, spectral_knn, plain, 2, 16, 0, null_spectral_gap_test)
    assert not trusted(null_one, -1.0)


def test_bad_arguments_name_the_value():
    with pytest.raises(ValueError, match="points must be"):
        aligned_part_distances(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="regions must be >= 1, got 0"):
        aligned_part_distances(np.zeros((2, 4, 3)), regions=0)
    with pytest.raises(ValueError, match="quantile"):
        aligned_part_distances(np.zeros((2, 4, 3)), quantile=0.0)
    with pytest.raises(ValueError, match=">= 2 shapes"):
        aligned_part_embedding(np.zeros((1, 4, 3)))
