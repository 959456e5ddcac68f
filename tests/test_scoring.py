"""The one scoring path (:class:`distinct.scoring.Scorer`): views, smoothing, rules."""

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from distinct.distinctiveness import (
    geometric_contrast,
    predict_distinctiveness,
    rotation_about_axis,
    smooth_scores,
)
from distinct.scoring import Clustering, Scorer, ScoreSettings
from distinct.scoring import normalize_d as minmax_normalize


def ensemble(net, pts, pools=None, view_points=None, passes=1, smooth_k=1, **kw):
    settings = ScoreSettings(passes=passes, smooth_k=smooth_k, view_points=view_points)
    return Scorer(net, settings, **kw).score(pts, pools)["d"]


class CoordinateNet(torch.nn.Module):
    """refined = a fixed function of each point's coordinates: d is known in closed form."""

    def __init__(self, feature):
        super().__init__()
        self.feature = feature
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def forward(self, xyz):
        refined = self.feature(xyz)[..., None].repeat(1, 1, 2)
        return {"refined": refined, "g": torch.nn.functional.normalize(refined.mean(1), dim=-1)}


def radial_net():  # |(x, y)|: invariant to rotations about z
    return CoordinateNet(lambda p: p[..., :2].norm(dim=-1))


def x_net():  # the x coordinate: changes under rotations about z
    return CoordinateNet(lambda p: p[..., 0])


def test_rotation_about_axis_hand_computed():
    r = rotation_about_axis(np.pi / 2, axis=2)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [0, 0, 1], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(rotation_about_axis(0.3, 0) @ rotation_about_axis(0.3, 0).T,
                               np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match="axis"):
        rotation_about_axis(0.1, 3)


def test_smooth_scores_matches_brute_force():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(3, 50, 3)).astype(np.float32)
    scores = rng.random((3, 50))
    out = smooth_scores(pts, scores, 5)
    for s in range(3):
        d = ((pts[s][:, None] - pts[s][None]) ** 2).sum(-1)
        nn = np.argsort(d, axis=1)[:, :5]
        np.testing.assert_allclose(out[s], scores[s][nn].mean(1), rtol=1e-6)
    np.testing.assert_array_equal(smooth_scores(pts, scores, 1), scores)


def test_smooth_scores_in_chunks_of_shapes_match_one_pass(monkeypatch):
    import distinct.distinctiveness as dist

    rng = np.random.default_rng(1)
    pts = rng.normal(size=(7, 40, 3)).astype(np.float32)
    scores = rng.random((7, 40))
    whole = smooth_scores(pts, scores, 6)
    monkeypatch.setattr(dist, "SMOOTH_CHUNK_NEIGHBOURS", 3 * 40 * 6)  # 3 shapes a chunk
    np.testing.assert_array_equal(dist.smooth_scores(pts, scores, 6), whole)
    monkeypatch.setattr(dist, "SMOOTH_CHUNK_NEIGHBOURS", 1)  # one shape a chunk
    np.testing.assert_array_equal(dist.smooth_scores(pts, scores, 6), whole)


def test_single_pass_is_the_paper_rule():
    pts = np.random.default_rng(1).normal(size=(4, 64, 3)).astype(np.float32)
    net = x_net()
    want = minmax_normalize(predict_distinctiveness(net, pts)["raw"])
    np.testing.assert_allclose(ensemble(net, pts), want, atol=1e-6)


def relu_x_net():  # max(x, 0): not invariant under rotations about z, and not cancelled by them
    return CoordinateNet(lambda p: p[..., 0].clamp(min=0))


def test_views_are_scored_at_their_unrotated_positions():
    pts = np.random.default_rng(2).normal(size=(2, 80, 3)).astype(np.float32)
    # an invariant score does not change when averaged over rotated views
    inv = ensemble(radial_net(), pts, passes=4)
    np.testing.assert_allclose(inv, minmax_normalize(predict_distinctiveness(radial_net(), pts)["raw"]),
                               atol=1e-5)
    # relu(x) over 3 views a third of a turn apart: the raw score of each point is that of its
    # rotated copy; the views' raw scores are averaged, then min-max normalised
    got = ensemble(relu_x_net(), pts, passes=3)
    views = []
    for t in range(3):
        rot = rotation_about_axis(2 * np.pi * t / 3, 2).astype(np.float32)
        views.append(np.maximum((pts @ rot.T)[..., 0], 0))
    np.testing.assert_allclose(got, minmax_normalize(np.mean(views, 0)), atol=1e-5)
    assert np.abs(got - minmax_normalize(views[0])).max() > 0.1


def test_smoothing_follows_the_views():
    pts = np.random.default_rng(5).normal(size=(2, 60, 3)).astype(np.float32)
    got = Scorer(relu_x_net(), ScoreSettings(passes=2, smooth_k=7)).score(pts)
    views = [np.maximum((pts @ rotation_about_axis(np.pi * t, 2).T.astype(np.float32))[..., 0],
                        0) for t in range(2)]
    raw = smooth_scores(pts, np.mean(views, 0), 7)
    np.testing.assert_allclose(got["raw"], raw, atol=1e-5)
    np.testing.assert_allclose(got["d"], minmax_normalize(raw), atol=1e-5)
    np.testing.assert_allclose(got["raw_network"], np.mean(views, 0), atol=1e-5)


def test_pool_subsets_are_interpolated_back():
    rng = np.random.default_rng(3)
    pools = rng.normal(size=(2, 400, 3)).astype(np.float32)
    pts = pools[:, :100]
    d = ensemble(radial_net(), pts, pools, view_points=200, passes=3)
    assert d.shape == (2, 100) and d.min() == 0 and d.max() == 1
    # a smooth invariant score survives subsetting + 3-NN interpolation closely
    want = minmax_normalize(predict_distinctiveness(radial_net(), pts)["raw"])
    assert np.corrcoef(d.ravel(), want.ravel())[0, 1] > 0.95
    with pytest.raises(ValueError, match="pools"):
        ensemble(radial_net(), pts, pools[:1])
    with pytest.raises(ValueError, match="passes"):
        ensemble(radial_net(), pts, passes=0)


def test_geometric_contrast_rule_uses_the_nearest_centroid_and_smooths():
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(3, 50, 3)).astype(np.float32)
    ref = rng.normal(size=(4, 60, 3)).astype(np.float32)
    ref_clusters = np.array([0, 0, 1, 1])
    centroids = np.array([[1.0, 0.0], [0.0, 1.0]], np.float32)
    clustering = Clustering(centroids=centroids, reference_points=ref,
                            reference_clusters=ref_clusters)
    scorer = Scorer(radial_net(), ScoreSettings(rule="geometric_contrast", smooth_k=5),
                    clustering)
    out = scorer.score(pts)
    # the radial net's g is (1, 1)/sqrt(2) for every shape: the first centroid wins the tie
    np.testing.assert_array_equal(out["clusters"], [0, 0, 0])
    raw = smooth_scores(pts, geometric_contrast(pts, out["clusters"], ref, ref_clusters), 5)
    np.testing.assert_allclose(out["raw"], raw, atol=1e-5)
    np.testing.assert_allclose(out["d"], minmax_normalize(raw), atol=1e-5)
    np.testing.assert_allclose(out["d_network"], minmax_normalize(
        smooth_scores(pts, out["raw_network"], 5)), atol=1e-5)
    with pytest.raises(ValueError, match="geometric_contrast needs"):
        Scorer(radial_net(), ScoreSettings(rule="geometric_contrast"))


def test_settings_are_checked_and_round_trip():
    s = ScoreSettings(rule="network", reduce="top3", passes=4, smooth_k=8, view_points=512)
    assert ScoreSettings.from_dict(s.to_dict()) == s
    assert ScoreSettings.from_dict({"passes": 2, "curvature_k": 16}).passes == 2
    for bad, match in (({"rule": "x"}, "rule"), ({"reduce": "x"}, "reduce"),
                       ({"passes": 0}, "passes"), ({"smooth_k": 0}, "smooth_k"),
                       ({"view_points": 0}, "view_points"), ({"up_axis": 3}, "up_axis")):
        with pytest.raises(ValueError, match=match):
            ScoreSettings(**bad)


def test_checkpoint_entries_take_provider_keys(tmp_path):
    from distinct.evaluation.app import distinct_config

    cfg = OmegaConf.create({"device": "cpu", "classifier": {"ckpt": None}})
    node = distinct_config(cfg, "ens", {"ckpt": "a.ckpt", "passes": 8, "smooth_k": 16})
    assert (node.ckpt, node.name, node.passes, node.smooth_k) == ("a.ckpt", "ens", 8, 16)
    assert distinct_config(cfg, "plain", "b.ckpt").passes is None  # the checkpoint's
    with pytest.raises(ValueError, match="task.checkpoints.bad.*pases"):
        distinct_config(cfg, "bad", {"ckpt": "a.ckpt", "pases": 8})


class TwoChannelNet(CoordinateNet):
    """refined = (relu(x), relu(-x)): shapes lean to one of two centroids by their x."""

    def forward(self, xyz):
        x = xyz[..., 0]
        refined = torch.stack([x.clamp(min=0), (-x).clamp(min=0)], -1)
        return {"refined": refined, "g": torch.nn.functional.normalize(refined.mean(1), dim=-1)}


def test_cluster_contrast_matches_the_direct_rule_and_groups_share_a_cluster():
    from distinct.distinctiveness import contrast_distinctiveness

    rng = np.random.default_rng(6)
    pts = rng.normal(size=(4, 50, 3)).astype(np.float32)
    pts[:2, :, 0] += 0.5  # these lean to cluster 0, the others to cluster 1
    pts[2:, :, 0] -= 0.5
    centroids = np.eye(2, dtype=np.float32)
    scorer = Scorer(TwoChannelNet(None), ScoreSettings(reduce="contrast"),
                    Clustering(centroids=centroids))
    out = scorer.score(pts)
    refined = TwoChannelNet(None)(torch.from_numpy(pts))["refined"]
    want = contrast_distinctiveness(refined, torch.from_numpy(centroids)).numpy()
    np.testing.assert_allclose(out["raw"], want, atol=1e-5)
    np.testing.assert_array_equal(out["clusters"], [0, 0, 1, 1])
    # one group: every cloud is scored toward the cluster of the group's mean g (here 0,
    # since the first two clouds lean further), so the last two turn around
    pts[2:, :, 0] += 0.3
    grouped = scorer.score(pts, groups=np.zeros(4, int))
    assert len(set(grouped["clusters"].tolist())) == 1
    q = int(grouped["clusters"][0])
    direction = centroids[q] - centroids[1 - q]
    np.testing.assert_allclose(grouped["raw"], np.einsum(
        "bnm,m->bn", TwoChannelNet(None)(torch.from_numpy(pts))["refined"].numpy(),
        direction), atol=1e-5)


def test_soft_cluster_contrast_blends_the_directions_by_the_cluster_softmax():
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(3, 40, 3)).astype(np.float32)
    centroids = np.eye(2, dtype=np.float32)
    net = TwoChannelNet(None)
    out = Scorer(net, ScoreSettings(reduce="contrast", temperature=0.5),
                 Clustering(centroids=centroids)).score(pts)
    refined = net(torch.from_numpy(pts))["refined"].numpy()
    g = refined.mean(1) / np.linalg.norm(refined.mean(1), axis=1, keepdims=True)
    p = np.exp(g @ centroids.T / 0.5)
    p /= p.sum(1, keepdims=True)
    directions = np.array([[1.0, -1.0], [-1.0, 1.0]])  # each centroid minus the other
    want = np.einsum("bnm,bm->bn", refined, p @ directions)
    np.testing.assert_allclose(out["raw"], want, atol=1e-5)
    with pytest.raises(ValueError, match="temperature"):
        ScoreSettings(temperature=-1)


def test_mean_over_clouds_and_merged_d_hand_computed():
    from distinct.scoring import mean_over_clouds, merged_d

    values = [np.array([1.0, 2.0]), np.array([3.0, 5.0])]
    index = [np.array([0, 1]), np.array([1, 2])]
    mean, count = mean_over_clouds(values, index, 4)
    np.testing.assert_allclose(mean, [1.0, 2.5, 5.0, 0.0])
    np.testing.assert_array_equal(count, [1, 2, 1, 0])
    d, _ = merged_d(values, index, 4)
    np.testing.assert_allclose(d, [0.2, 0.5, 1.0, 0.0])  # (v - 0) / 5, normalised once
    kept, _ = merged_d(values, index, 4, normalize=False)
    np.testing.assert_allclose(kept, mean)


def test_score_shape_merges_the_clouds_then_normalises_once():
    """A point cloud covered by subsets: each point's raw score is its mean over the clouds
    holding it; a mesh's vertices get the mean over clouds of the projected raw scores."""
    from distinct.projection import project_to_vertices

    rng = np.random.default_rng(3)
    shape = rng.normal(size=(50, 3)).astype(np.float32)
    cover = np.stack([rng.permutation(50)[:30] for _ in range(3)])
    scorer = Scorer(x_net(), ScoreSettings())
    got = scorer.score_shape(shape[cover], cover=cover, size=50)
    per_cloud = scorer.score(shape[cover], groups=np.zeros(3, int))["raw"]
    total, count = np.zeros(50), np.zeros(50)
    for k in range(3):  # brute force
        for j, i in enumerate(cover[k]):
            total[i] += per_cloud[k, j]
            count[i] += 1
    want = np.where(count > 0, total / np.maximum(count, 1), 0.0)
    np.testing.assert_allclose(got["raw"], want, atol=1e-6)
    np.testing.assert_allclose(got["d"], minmax_normalize(want), atol=1e-6)
    assert np.isclose(np.linalg.norm(got["g"]), 1.0)
    vertices = rng.normal(size=(7, 3))
    clouds = shape[cover]
    mesh = scorer.score_shape(clouds, vertices=vertices, samples=list(clouds), neighbors=4)
    vertex_raw = np.mean([project_to_vertices(clouds[k], per_cloud[k], vertices, neighbors=4)
                          for k in range(3)], axis=0)
    np.testing.assert_allclose(mesh["vertex_raw"], vertex_raw, atol=1e-6)
    np.testing.assert_allclose(mesh["vertex_d"], minmax_normalize(vertex_raw), atol=1e-6)
    np.testing.assert_allclose(mesh["raw"], per_cloud.reshape(-1), atol=1e-6)


def test_score_reductions_are_the_single_pass_of_every_reduce():
    from distinct.distinctiveness import RULES

    pts = np.random.default_rng(4).normal(size=(2, 40, 3)).astype(np.float32)
    scorer = Scorer(x_net(), ScoreSettings(passes=4, smooth_k=8))
    got = scorer.score_reductions(pts)
    for name in RULES:
        if name == "contrast":
            assert "d_contrast" not in got  # needs centroids
            continue
        want = scorer.score(pts, reduce=name, passes=1, smooth_k=1)["d"]
        np.testing.assert_allclose(got[f"d_{name}"], want, atol=1e-6)
