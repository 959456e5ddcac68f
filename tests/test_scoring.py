"""The multi-view, smoothed d of the training report and the distinct importance provider."""

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from distinct.distinctiveness import (
    ensemble_distinctiveness,
    minmax_normalize,
    predict_distinctiveness,
    rotation_about_axis,
    smooth_scores,
)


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


def test_single_pass_is_the_paper_rule():
    pts = np.random.default_rng(1).normal(size=(4, 64, 3)).astype(np.float32)
    net = x_net()
    want = predict_distinctiveness(net, pts)["d"]
    got = ensemble_distinctiveness(net, pts, passes=1, smooth_k=1)
    np.testing.assert_allclose(got, want, atol=1e-6)


def test_views_are_scored_at_their_unrotated_positions():
    pts = np.random.default_rng(2).normal(size=(2, 80, 3)).astype(np.float32)
    # an invariant score does not change when averaged over rotated views
    inv = ensemble_distinctiveness(radial_net(), pts, passes=4, smooth_k=1)
    np.testing.assert_allclose(inv, predict_distinctiveness(radial_net(), pts)["d"], atol=1e-5)
    # x over 3 views a third of a turn apart: the score of each point is that of its rotated
    # copy, so the ensemble is min-max of mean_t minmax(x of view t), not of the input's x
    got = ensemble_distinctiveness(x_net(), pts, passes=3, smooth_k=1)
    views = []
    for t in range(3):
        rot = rotation_about_axis(2 * np.pi * t / 3, 2).astype(np.float32)
        views.append(minmax_normalize((pts @ rot.T)[..., 0]))
    np.testing.assert_allclose(got, minmax_normalize(np.mean(views, 0)), atol=1e-5)
    assert np.abs(got - views[0]).max() > 0.1


def test_pool_subsets_are_interpolated_back():
    rng = np.random.default_rng(3)
    pools = rng.normal(size=(2, 400, 3)).astype(np.float32)
    pts = pools[:, :100]
    d = ensemble_distinctiveness(radial_net(), pts, pools, num_points=200, passes=3,
                                 smooth_k=1)
    assert d.shape == (2, 100) and d.min() == 0 and d.max() == 1
    # a smooth invariant score survives subsetting + 3-NN interpolation closely
    want = predict_distinctiveness(radial_net(), pts)["d"]
    assert np.corrcoef(d.ravel(), want.ravel())[0, 1] > 0.95
    with pytest.raises(ValueError, match="pools"):
        ensemble_distinctiveness(radial_net(), pts, pools[:1])
    with pytest.raises(ValueError, match="passes"):
        ensemble_distinctiveness(radial_net(), pts, passes=0)


def test_checkpoint_entries_take_provider_keys(tmp_path):
    from distinct.evaluation.app import distinct_config

    cfg = OmegaConf.create({"device": "cpu", "classifier": {"ckpt": None}})
    node = distinct_config(cfg, "ens", {"ckpt": "a.ckpt", "passes": 8, "smooth_k": 16})
    assert (node.ckpt, node.name, node.passes, node.smooth_k) == ("a.ckpt", "ens", 8, 16)
    assert distinct_config(cfg, "plain", "b.ckpt").passes == 1
    with pytest.raises(ValueError, match="task.checkpoints.bad.*pases"):
        distinct_config(cfg, "bad", {"ckpt": "a.ckpt", "pases": 8})
