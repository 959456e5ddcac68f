"""Cluster-conditioned geometric contrast (distinct.distinctiveness.geometric_contrast)."""

from __future__ import annotations

import numpy as np
import pytest

from distinct.distinctiveness import cluster_contrast, geometric_contrast, select_reference
from distinct.evaluation.metrics import gt_auroc


def _brute_force(points, clusters, reference, ref_clusters, exclude):
    out = np.zeros(points.shape[:2])
    for i, cloud in enumerate(points):
        own, other = [], []
        for r, ref in enumerate(reference):
            if exclude is not None and exclude[i] == r:
                continue
            d = np.sqrt(((cloud[:, None, :] - ref[None]) ** 2).sum(-1)).min(axis=1)
            (own if ref_clusters[r] == clusters[i] else other).append(d)
        out[i] = np.mean(other, axis=0) - (np.mean(own, axis=0) if own else 0.0)
    return out


def test_hand_computed() -> None:
    # cluster 0 shapes sit at the origin, the cluster 1 shape one unit along x
    reference = np.array([[[0.0, 0, 0]], [[0.0, 0, 0]], [[1.0, 0, 0]]])
    points = np.array([[[0.0, 0, 0], [1.0, 0, 0], [0.5, 0, 0]]])
    raw = geometric_contrast(points, [0], reference, [0, 0, 1])
    # origin: other 1, own 0 -> 1; (1, 0, 0): other 0, own 1 -> -1; halfway: 0.5 - 0.5
    np.testing.assert_allclose(raw, [[1.0, -1.0, 0.0]], atol=1e-6)
    # the same points in cluster 1: the signs flip
    np.testing.assert_allclose(geometric_contrast(points, [1], reference, [0, 0, 1]),
                               [[-1.0, 1.0, 0.0]], atol=1e-6)
    # leaving the scored shape's own copy (reference 0) out keeps the own mean from reference 1
    np.testing.assert_allclose(geometric_contrast(points, [0], reference, [0, 0, 1],
                                                  exclude=[0]), [[1.0, -1.0, 0.0]], atol=1e-6)



def test_cluster_contrast_of_given_distances() -> None:
    """Any distance: shape 0 (cluster 0) against references 0, 1 (cluster 0) and 2 (cluster 1);
    its own copy, reference 0, is left out."""
    dist = {0: np.array([[9.0, 9.0]]), 1: np.array([[1.0, 3.0]]), 2: np.array([[4.0, 2.0]])}
    raw = cluster_contrast(iter(dist.items()), [0], [0, 0, 1], exclude=[0])
    np.testing.assert_allclose(raw, [[4.0 - 1.0, 2.0 - 3.0]])
    raw = cluster_contrast(iter(dist.items()), [0], [0, 0, 1])  # both own references count
    np.testing.assert_allclose(raw, [[4.0 - 5.0, 2.0 - 6.0]])
    with pytest.raises(ValueError, match="probe: scored shape 0 .* another cluster"):
        cluster_contrast(iter(dist.items()), [0], [0, 0, 0], name="probe")

def test_matches_brute_force_on_random_clouds() -> None:
    rng = np.random.default_rng(3)
    reference = rng.normal(size=(7, 40, 3))
    ref_clusters = np.array([0, 1, 2, 0, 1, 2, 2])
    points = rng.normal(size=(4, 25, 3))
    clusters = np.array([2, 0, 1, 2])
    exclude = np.array([6, -1, 4, -1])
    got = geometric_contrast(points, clusters, reference, ref_clusters, exclude)
    want = _brute_force(points, clusters, reference, ref_clusters, exclude)
    assert got.dtype == np.float32 and got.shape == (4, 25)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


def test_scores_the_part_only_one_type_has() -> None:
    """Two types share a square plate; type A also has a post on it. The post scores high on
    A shapes, the plate ~0; a duplicate of a shape does not change anything."""
    rng = np.random.default_rng(0)

    def shape(post: bool) -> tuple[np.ndarray, np.ndarray]:
        plate = np.c_[rng.uniform(-1, 1, (300, 2)), np.zeros(300)]
        top = np.c_[rng.normal(0, 0.02, (60, 2)), rng.uniform(0.1, 1, 60)]
        pts = np.r_[plate, top] if post else np.r_[plate, plate[:60] + [0, 0, 1e-3]]
        return pts, np.r_[np.zeros(300, bool), np.full(60, post)]

    shapes = [shape(i % 2 == 0) for i in range(8)]
    clouds = np.stack([s[0] for s in shapes])
    masks = np.stack([s[1] for s in shapes])
    clusters = np.arange(8) % 2
    raw = geometric_contrast(clouds, clusters, clouds, clusters, exclude=np.arange(8))
    a = clusters == 0
    assert gt_auroc(raw[a], masks[a]) > 0.99
    assert raw[a][masks[a]].mean() > 0.3 > np.abs(raw[a][~masks[a]]).mean()


def test_errors_name_the_problem() -> None:
    ref = np.zeros((2, 5, 3))
    with pytest.raises(ValueError, match="another cluster"):
        geometric_contrast(np.zeros((1, 4, 3)), [0], ref, [0, 0])
    with pytest.raises(ValueError, match="clusters must have one entry"):
        geometric_contrast(np.zeros((2, 4, 3)), [0], ref, [0, 1])
    with pytest.raises(ValueError, match="reference_clusters"):
        geometric_contrast(np.zeros((1, 4, 3)), [0], ref, [0, 1, 1])
    with pytest.raises(ValueError, match=r"points must be \(S, N, 3\)"):
        geometric_contrast(np.zeros((4, 3)), [0], ref, [0, 1])


def test_select_reference_balanced() -> None:
    clusters = np.array([0] * 10 + [1] * 3 + [2] * 7)
    keep = select_reference(clusters, 9, seed=1)
    assert len(keep) == 9 and len(np.unique(keep)) == 9
    assert np.bincount(clusters[keep], minlength=3).tolist() == [3, 3, 3]
    keep = select_reference(clusters, 12)
    # cluster 1 has only 3: the others share the rest, the larger ones first
    assert np.bincount(clusters[keep], minlength=3).tolist() == [5, 3, 4]
    np.testing.assert_array_equal(select_reference(clusters, 0), np.arange(20))
    np.testing.assert_array_equal(select_reference(clusters, 50), np.arange(20))
    np.testing.assert_array_equal(select_reference(clusters, 9, seed=1),
                                  select_reference(clusters, 9, seed=1))
