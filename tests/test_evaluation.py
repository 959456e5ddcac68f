"""Evaluation suite: FNE/FPE/WME, downsampling rules, importance providers, gt AUROC."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import TINY, TINY_SYNTHETIC, compose_config

from distinct.data.sources import ShapeCollection
from distinct.evaluation.downsample import select_points
from distinct.evaluation.importance import (
    CriticalImportance,
    CurvatureImportance,
    DistinctImportance,
    FPSImportance,
    ImportanceProvider,
    RandomImportance,
    SaliencyImportance,
)
from distinct.evaluation.keypoints import (
    bounding_sphere_diameter,
    covered_count,
    detector_fne_fpe,
    fne_fpe,
    weighted_miss_error,
)
from distinct.evaluation.metrics import per_shape_auroc
from distinct.evaluation.tasks import run_gt

ORIGIN, X1, X05 = [0.0, 0, 0], [1.0, 0, 0], [0.5, 0, 0]


# ---------------------------------------------------------------- FNE / FPE / WME

def test_fne_fpe_single_match():
    fne, fpe = fne_fpe(np.array([[0.05, 0, 0]]), np.array([ORIGIN, X1]), radius=0.1, diameter=1.0)
    assert (fne, fpe) == (0.5, 0.0)
    # the tolerance scales with the diameter: D = 0.4 -> 0.04 < 0.05, nothing covered
    assert fne_fpe(np.array([[0.05, 0, 0]]), np.array([ORIGIN, X1]), 0.1, 0.4) == (1.0, 1.0)


def test_one_tested_point_covers_only_its_nearest_reference():
    # within 0.2 of both reference points, but matched one-to-one to the nearer one
    tested, reference = np.array([[0.04, 0, 0]]), np.array([ORIGIN, [0.1, 0, 0]])
    assert covered_count(tested, reference, 0.2) == 1
    assert fne_fpe(tested, reference, 0.2, 1.0) == (0.5, 0.0)
    # within r of ORIGIN, but closer to B (0.3): it covers B, not ORIGIN
    assert fne_fpe(np.array([[0.2, 0, 0]]), np.array([ORIGIN, [0.3, 0, 0]]), 0.25, 1.0) == (0.5, 0.0)


def test_two_tested_points_on_one_reference_count_once():
    tested = np.array([[0.01, 0, 0], [-0.01, 0, 0]])
    assert fne_fpe(tested, np.array([ORIGIN]), 0.1, 1.0) == (0.0, 0.5)


def test_r_zero_needs_exact_positions():
    reference = np.array([ORIGIN, X1])
    assert fne_fpe(np.array([ORIGIN, X05]), reference, 0.0, 2.0) == (0.5, 0.5)
    assert fne_fpe(np.array([[1e-9, 0, 0]]), reference, 0.0, 2.0) == (1.0, 1.0)
    with pytest.raises(ValueError, match="radius"):
        fne_fpe(reference, reference, -0.1, 1.0)


def test_empty_sets_give_nan_where_undefined():
    fne, fpe = fne_fpe(np.zeros((0, 3)), np.array([ORIGIN]), 0.1, 1.0)
    assert fne == 1.0 and np.isnan(fpe)
    fne, fpe = fne_fpe(np.array([ORIGIN]), np.zeros((0, 3)), 0.1, 1.0)
    assert np.isnan(fne) and fpe == 1.0


def test_weighted_miss_error_pools_annotators():
    # annotator 1 marks ORIGIN and X1, annotator 2 marks ORIGIN; the detector finds ORIGIN only
    assert weighted_miss_error(np.array([ORIGIN]), [np.array([ORIGIN, X1]), np.array([ORIGIN])], 0.0,
                               1.0) == pytest.approx(1 / 3)


def test_bounding_sphere_diameter():
    pts = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]) + 5
    assert bounding_sphere_diameter(pts) == pytest.approx(2.0)


def test_detector_fne_fpe_identical_and_disjoint_scores():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(3, 50, 3))
    d = rng.random((3, 50))
    same = detector_fne_fpe(points, d, d, [0.0, 0.05], threshold=0.5)
    assert np.allclose(same["fne"], 0) and np.allclose(same["fpe"], 0)
    other = detector_fne_fpe(points, d, 1 - d, [0.0], threshold=0.5)  # disjoint sets
    assert np.allclose(other["fne"], 1) and np.allclose(other["fpe"], 1)
    # a huge radius covers every reference point that some tested point is nearest to
    wide = detector_fne_fpe(points, d, 1 - d, [100.0], threshold=0.5)
    assert (wide["fne"] < 1).all()


# ---------------------------------------------------------------- downsampling rule

def test_selection_keeps_exactly_n_distinct_points():
    rng = np.random.default_rng(0)
    importance = rng.random((5, 300))
    for rule in ("proportional", "top"):
        for n in (1, 17, 300):
            idx = select_points(importance, n, rng, rule)
            assert idx.shape == (5, n)
            assert all(len(set(row)) == n for row in idx)


def test_proportional_first_draw_matches_weights():
    w = np.array([[1.0, 2.0, 3.0, 4.0]])
    rng = np.random.default_rng(1)
    draws = np.array([select_points(w, 1, rng)[0, 0] for _ in range(20000)])
    freq = np.bincount(draws, minlength=4) / len(draws)
    assert np.allclose(freq, w[0] / w.sum(), atol=0.015)


def test_proportional_favours_high_importance():
    w = np.concatenate([np.full(500, 10.0), np.full(500, 1.0)])[None]
    idx = select_points(w, 100, np.random.default_rng(2))
    high = (idx < 500).mean()
    assert 0.85 < high < 0.95  # about 10 / 11, not all (it is a random draw)


def test_zero_importance_points_come_last_and_top_rule():
    w = np.array([[0.0, 0.0, 1.0, 0.5, 2.0]])
    rng = np.random.default_rng(3)
    assert set(select_points(w, 3, rng)[0]) == {2, 3, 4}
    assert {2, 3, 4} < set(select_points(w, 4, rng)[0])
    assert set(select_points(w, 2, rng, "top")[0]) == {2, 4}


def test_selection_rejects_bad_input():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="n=6"):
        select_points(np.ones((1, 5)), 6, rng)
    with pytest.raises(ValueError, match=">= 0"):
        select_points(-np.ones((1, 5)), 2, rng)
    with pytest.raises(ValueError, match="rule"):
        select_points(np.ones((1, 5)), 2, rng, "bernoulli")


# ---------------------------------------------------------------- providers

@pytest.fixture(scope="session")
def tiny_checkpoints(tmp_path_factory):
    """A tiny classifier and a tiny distinct checkpoint on synthetic airplanes."""
    from distinct.train import train

    root = tmp_path_factory.mktemp("ckpts")
    out = {}
    for name, extra in (("classifier", ["experiment=classifier"]), ("distinct", [])):
        cfg = compose_config([*extra, *TINY, *TINY_SYNTHETIC, "logger=csv"], root / name)
        train(cfg)
        out[name] = root / name / "checkpoints" / "last.ckpt"
    return out


def _clouds(num=3, n=96, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(num, n, 3)).astype(np.float32)
    return pts / np.linalg.norm(pts, axis=-1).max(axis=1)[:, None, None]


def test_every_provider_gives_one_finite_value_per_point(tiny_checkpoints):
    points, labels = _clouds(), np.array([0, 1, 0])
    clf = tiny_checkpoints["classifier"]
    providers = [DistinctImportance(tiny_checkpoints["distinct"]), CurvatureImportance(8),
                 RandomImportance(), FPSImportance(), CriticalImportance(clf),
                 SaliencyImportance(clf)]
    for p in providers:
        imp = p(points, labels, seed=0)
        assert imp.shape == (3, 96), p.name
        assert np.isfinite(imp).all() and (imp >= 0).all(), p.name
        assert imp.std() > 0, p.name  # not a constant placeholder
    assert [p.supervised for p in providers] == [False] * 5 + [True]
    assert "supervised" in providers[-1].label()
    with pytest.raises(ValueError, match="needs labels"):
        providers[-1](points)


def test_seeded_providers_change_with_the_seed():
    points = _clouds()
    for p in (RandomImportance(), FPSImportance()):
        assert not np.array_equal(p(points, seed=0), p(points, seed=1))
        assert np.array_equal(p(points, seed=4), p(points, seed=4))


def test_fps_order_covers_better_than_random():
    from scipy.spatial.distance import pdist

    points = _clouds(1, 400)
    fps = FPSImportance(max_points=64)(points, seed=0)
    assert (fps > 0).sum() == 64 and len(np.unique(fps[fps > 0])) == 64
    kept = points[0][select_points(fps, 32, np.random.default_rng(0), "top")[0]]
    rand = points[0][:32]
    assert pdist(kept).min() > 2 * pdist(rand).min()


def test_critical_counts_are_max_pool_winners(tiny_checkpoints):
    from distinct.classifier import load_classifier

    net = load_classifier(tiny_checkpoints["classifier"]).double()
    points = torch.from_numpy(_clouds()).double()
    feats = net.point_features(points)
    pooled = net.point_mlp(points, pool_dim=1)  # the forward's fused max-pool
    assert torch.allclose(feats.amax(1), pooled, atol=1e-9)
    counts = net.critical_counts(points)
    positive_channels = (feats.amax(1) > 0).sum(1)
    assert torch.equal(counts.sum(1).long(), positive_channels)
    # keeping only the critical points leaves the global feature unchanged (circularity)
    keep = counts[0] > 0
    assert torch.allclose(net.point_features(points[:1, keep]).amax(1), pooled[:1])


def test_saliency_is_the_loss_gradient_along_the_radius(tiny_checkpoints):
    import torch.nn.functional as F

    provider = SaliencyImportance(tiny_checkpoints["classifier"], alpha=1.0)
    provider.net.double()
    points, labels = _clouds(1, 65).astype(np.float64), np.array([1])  # odd: one median
    sal = provider.score(points, labels, 0)[0]
    i = int(np.argmax(sal))
    assert sal[i] > 0
    centre = np.median(points[0], axis=0)
    r = np.linalg.norm(points[0, i] - centre)

    def loss(pts):
        with torch.no_grad():
            return F.cross_entropy(provider.net(torch.from_numpy(pts)), torch.tensor([1])).item()

    eps = 1e-6  # move point i towards the centre by eps: dL = -dL/dr * eps
    moved = points.copy()
    moved[0, i] -= eps * (points[0, i] - centre) / r
    finite_diff = (loss(moved) - loss(points)) / eps
    assert finite_diff == pytest.approx(sal[i] / r ** 2, rel=1e-3)


# ---------------------------------------------------------------- ground truth

class _Oracle(ImportanceProvider):
    """Scores the synthetic rule of the test collection exactly (or its negation)."""

    def __init__(self, negate: bool = False) -> None:
        self.name, self.negate = ("not_gt" if negate else "gt"), negate

    def score(self, points, labels, seed):
        inside = points[..., 0] > 0
        return (~inside if self.negate else inside).astype(float)


def test_gt_auroc_of_the_mask_is_one_and_of_its_negation_zero(tmp_path):
    mask = np.random.default_rng(0).random((4, 50)) > 0.7
    assert np.allclose(per_shape_auroc(mask.astype(float), mask), 1)
    assert np.allclose(per_shape_auroc((~mask).astype(float), mask), 0)
    pts = _clouds(6, 200)
    coll = ShapeCollection(points=pts, names=[f"s{i}" for i in range(6)],
                           labels=np.array([0, 1] * 3), class_names=["a", "b"],
                           gt_mask=pts[..., 0] > 0)
    summary = run_gt(coll, [_Oracle(), _Oracle(negate=True), CurvatureImportance(8)],
                     tmp_path, num_points=100)
    assert summary["gt/auroc"] == 1.0 and summary["gt/ap"] == 1.0
    assert summary["not_gt/auroc"] == 0.0
    assert 0.2 < summary["curvature/auroc"] < 0.8
    table = (tmp_path / "gt.md").read_text()
    assert "| gt | 1.000 ± 0.000 | 1.000 ± 0.000 |" in table and "AUROC a" in table
    with pytest.raises(ValueError, match="ground-truth"):
        run_gt(ShapeCollection(points=pts, names=coll.names), [_Oracle()], tmp_path)


def test_distinct_provider_follows_the_checkpoint_rule(tiny_checkpoints):
    from distinct.distinctiveness import geometric_contrast, smooth_scores
    from distinct.scoring import normalize_d as minmax_normalize

    points = _clouds()
    default = DistinctImportance(tiny_checkpoints["distinct"], smooth_k=4)
    assert default.d_rule == "geometric_contrast"  # train.py stored its clustered clouds
    assert default.rule == "proportional"  # the downsampling selection is a separate setting
    det = default.detector
    ref = det.clustering.reference_points
    ref_clusters = det.clustering.reference_clusters
    # the cluster of each cloud: the centroid nearest its g, the mean over the views
    clusters = np.argmax(det.predict_batch(points, seed=0)["g"] @ det.centroids.T, axis=1)
    want = minmax_normalize(smooth_scores(points, geometric_contrast(points, clusters, ref,
                                                                     ref_clusters), 4))
    np.testing.assert_allclose(default(points, seed=0), want, rtol=1e-5, atol=1e-6)
    network = DistinctImportance(tiny_checkpoints["distinct"], d_rule="network")
    np.testing.assert_allclose(network(points, seed=0),
                               det.predict_batch(points, rule="network", seed=0)["d"],
                               rtol=1e-6)
    with pytest.raises(ValueError, match="choose one of"):
        DistinctImportance(tiny_checkpoints["distinct"], d_rule="median")
