"""TopRegionErasing and LocalCrop: which points go, what replaces them, and that the network is
untouched."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from distinct.erasing import LocalCrop, TopRegionErasing


class XScore(nn.Module):
    """refined = the x coordinate on every channel (so the mean read-out is x), with a
    BatchNorm whose running statistics must not move."""

    def __init__(self) -> None:
        super().__init__()
        self.bn = nn.BatchNorm1d(3)

    def forward(self, points):
        self.bn(points.transpose(1, 2))
        return {"refined": points[..., :1].expand(-1, -1, 4)}


def test_the_top_fraction_is_replaced_by_kept_points():
    torch.manual_seed(0)
    clouds = torch.rand(3, 20, 3)
    net = XScore().train()
    out = TopRegionErasing(prob=1.0, fraction=0.25)(net, clouds)
    assert out.shape == clouds.shape
    for cloud, erased in zip(clouds, out, strict=True):
        top = cloud[cloud[:, 0].argsort(descending=True)[:5]]
        kept = cloud[cloud[:, 0].argsort(descending=True)[5:]]
        rows = {tuple(p.tolist()) for p in erased}
        assert rows == {tuple(p.tolist()) for p in kept}  # every kept point, no erased one
        assert not any(tuple(p.tolist()) in rows for p in top)
        assert erased[:, 0].max() <= kept[:, 0].max()
    assert net.training
    assert torch.equal(net.bn.running_mean, torch.zeros(3))  # the scoring pass ran in eval


def test_prob_picks_the_share_of_clouds_and_zero_is_the_identity():
    clouds = torch.rand(64, 10, 3)
    net = XScore()
    assert TopRegionErasing(prob=0.0, fraction=0.5)(net, clouds) is clouds
    out = TopRegionErasing(prob=0.5, fraction=0.5)(net, clouds,
                                                   torch.Generator().manual_seed(1))
    changed = (out != clouds).flatten(1).any(dim=1)
    expected = torch.rand(64, generator=torch.Generator().manual_seed(1)) < 0.5
    assert torch.equal(changed, expected)


class MaxXEvidence(XScore):
    """XScore plus g = normalize([max x, 0.5]): a cloud whose points with x > 0.5 are gone
    is nearer the centroid (0, 1) than (1, 0)."""

    def forward(self, points):
        out = super().forward(points)
        top = points[..., 0].amax(dim=1)
        out["g"] = torch.nn.functional.normalize(
            torch.stack([top, torch.full_like(top, 0.5)], dim=1), dim=1)
        return out


def test_require_evidence_keeps_a_cloud_whole_when_the_erased_one_changes_cluster():
    torch.manual_seed(0)
    clouds = torch.rand(4, 50, 3)
    # x = 0, 1/49, ..., 1 in a random order: every intact cloud is cluster 0 by g
    clouds[..., 0] = torch.stack([torch.randperm(50) for _ in range(4)]).float() / 49
    centroids = torch.eye(2)
    clusters = torch.tensor([0, 1, 0, 1])
    eraser = TopRegionErasing(prob=1.0, fraction=0.6, require_evidence=True)
    out = eraser(MaxXEvidence(), clouds, centroids=centroids, clusters=clusters)
    # erasing the top 60 % of x leaves max x < 0.5, i.e. cluster 1: kept only where that is
    # the anchor's cluster; the others stay whole
    assert torch.equal(out[0], clouds[0]) and torch.equal(out[2], clouds[2])
    for i in (1, 3):
        assert out[i, :, 0].max() < 0.5
        assert torch.isclose(out[i, :, 0].max(), torch.tensor(19 / 49))  # the 20 lowest stay
    assert eraser.kept_share == 0.5
    eraser.prob = 0.0  # a call that erases nothing does not report the last call's share
    assert eraser(MaxXEvidence(), clouds, centroids=centroids, clusters=clusters) is clouds
    assert eraser.kept_share is None
    eraser.prob = 1.0
    plain = TopRegionErasing(prob=1.0, fraction=0.6)(MaxXEvidence(), clouds)
    assert (plain[:, :, 0].amax(dim=1) < 0.5).all()  # without the check every cloud is erased
    with pytest.raises(ValueError, match="require_evidence needs the cluster centroids"):
        eraser(MaxXEvidence(), clouds)
    with pytest.raises(ValueError, match="erasing.require_evidence must be true or false"):
        TopRegionErasing(require_evidence="yes")


@pytest.mark.parametrize("kwargs", [{"prob": 1.5}, {"prob": -0.1}, {"fraction": 0.0},
                                    {"fraction": 1.0}])
@pytest.mark.parametrize("eraser,group", [(TopRegionErasing, "erasing"),
                                          (LocalCrop, "local_views")])
def test_bad_settings_name_the_key(kwargs, eraser, group):
    key = next(iter(kwargs))
    with pytest.raises(ValueError, match=rf"^{group}\.{key} must be"):
        eraser(**kwargs)


@pytest.mark.parametrize("start", [-1, 1.5, True, "2"])
def test_a_bad_start_epoch_names_the_key(start):
    with pytest.raises(ValueError, match=r"^erasing\.start_epoch must be an integer >= 0"):
        TopRegionErasing(start_epoch=start)


def test_start_epoch_is_the_first_epoch_that_erases():
    eraser = TopRegionErasing(start_epoch=3)
    assert [eraser.active(e) for e in range(5)] == [False, False, False, True, True]
    assert TopRegionErasing().active(0)


def test_a_local_crop_keeps_the_nearest_points_of_one_of_the_cloud_s_points():
    torch.manual_seed(0)
    clouds = torch.rand(4, 30, 3)
    out = LocalCrop(prob=1.0, fraction=0.2)(None, clouds)
    assert out.shape == clouds.shape
    for cloud, cropped in zip(clouds, out, strict=True):
        rows = {tuple(p.tolist()) for p in cropped}
        assert len(rows) == 6
        # brute force: some point of the cloud has exactly these six nearest points
        neighbourhoods = [{tuple(cloud[j].tolist()) for j in
                           torch.cdist(cloud[i:i + 1], cloud)[0].argsort()[:6]}
                          for i in range(30)]
        assert rows in neighbourhoods


def test_local_crop_prob_picks_the_share_of_clouds_and_zero_is_the_identity():
    clouds = torch.rand(64, 10, 3)
    assert LocalCrop(prob=0.0, fraction=0.5)(None, clouds) is clouds
    out = LocalCrop(prob=0.5, fraction=0.5)(None, clouds, torch.Generator().manual_seed(1))
    changed = (out != clouds).flatten(1).any(dim=1)
    expected = torch.rand(64, generator=torch.Generator().manual_seed(1)) < 0.5
    assert torch.equal(changed, expected)


def one_step(module, cfg, tmp_path):
    """Train ``module`` for one step on ``cfg``'s data (clusters: shape index mod 2)."""
    import lightning as L

    from distinct.recluster import ReclusterCallback
    from distinct.train import instantiate_data

    trainer = L.Trainer(max_epochs=1, limit_train_batches=1, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, accelerator="cpu",
                        default_root_dir=tmp_path,
                        callbacks=[ReclusterCallback(2, lambda bank, k, seed=0:
                                                     np.arange(len(bank)) % k)])
    trainer.fit(module, datamodule=instantiate_data(cfg))
    return trainer


def test_the_module_erases_only_the_anchor(tmp_path, monkeypatch):
    from conftest import TINY, TINY_SYNTHETIC, compose_config

    from distinct.train import build_module

    assert build_module(compose_config([*TINY, *TINY_SYNTHETIC], tmp_path)).erasing is None
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "erasing=top_region",
                          "backbone=pointnet2_local"], tmp_path)
    module = build_module(cfg)
    assert isinstance(module.erasing, TopRegionErasing)
    assert (module.erasing.prob, module.erasing.fraction) == (0.5, 0.2)
    handed, fed = [], []
    monkeypatch.setattr(TopRegionErasing, "__call__",
                        lambda self, net, clouds, **kw: handed.append(clouds) or clouds + 100.0)
    forward = module.net.forward
    module.net.forward = lambda x: fed.append(x) or forward(x)
    one_step(module, cfg, tmp_path)
    b = cfg.data.batch_size
    assert len(handed) == 1 and handed[0].shape[0] == b  # one step, its anchor clouds
    step_input = [x for x in fed if x.shape[0] == 3 * b][0]  # anchor, positive, negative
    assert torch.equal(step_input[:b], handed[0] + 100.0)  # the erased anchor was trained
    assert (step_input[b:] < 50).all()  # positive and negative untouched


def test_the_module_does_not_erase_before_start_epoch(tmp_path, monkeypatch):
    from conftest import TINY, TINY_SYNTHETIC, compose_config

    from distinct.train import build_module

    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "erasing=top_region",
                          "erasing.start_epoch=1", "backbone=pointnet2_local"], tmp_path)
    module = build_module(cfg)
    assert module.erasing.start_epoch == 1
    handed = []
    monkeypatch.setattr(TopRegionErasing, "__call__",
                        lambda self, net, clouds, **kw: handed.append(clouds) or clouds)
    one_step(module, cfg, tmp_path)  # epoch 0 only
    assert handed == []


def test_the_module_trains_a_local_view_of_every_anchor(tmp_path, monkeypatch):
    from conftest import TINY, TINY_SYNTHETIC, compose_config

    from distinct.train import build_module

    assert build_module(compose_config([*TINY, *TINY_SYNTHETIC], tmp_path)).local_views is None
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "local_views=crop",
                          "backbone=pointnet2_local"], tmp_path)
    module = build_module(cfg)
    assert isinstance(module.local_views, LocalCrop)
    assert (module.local_views.prob, module.local_views.fraction) == (1.0, 0.4)
    assert module.criterion.local_weight == 1.0
    fed, logged = [], {}
    forward = module.net.forward
    module.net.forward = lambda x: fed.append(x) or forward(x)
    criterion = module.criterion.forward
    monkeypatch.setattr(module.criterion, "forward", lambda outputs, *a: logged.update(
        outputs) or criterion(outputs, *a))
    trainer = one_step(module, cfg, tmp_path)
    b, n = cfg.data.batch_size, cfg.data.num_points
    step_input = [x for x in fed if x.shape[0] == 4 * b][0]  # anchor, pos, neg, local
    anchors, local = step_input[:b], step_input[3 * b:]
    for anchor, view in zip(anchors, local, strict=True):
        rows = {tuple(p.tolist()) for p in view}
        assert len(rows) == round(0.4 * n)  # a crop of this anchor, refilled by copies
        assert rows <= {tuple(p.tolist()) for p in anchor}
    assert logged["g_local"].shape == logged["g"].shape
    assert "train/local" in trainer.callback_metrics
