"""F_r -> g pooling: values against hand-computed cases, the network and checkpoints."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from distinct.checkpointing import build_network
from distinct.models.attention import NoAttention
from distinct.models.backbones import PointNetBackbone
from distinct.models.network import DistinctNet
from distinct.models.pooling import GeMPooling, MaxPooling, MeanPooling

# one cloud, three points, two channels
REFINED = torch.tensor([[[1.0, 0.0], [2.0, 0.0], [3.0, 4.0]]])


def test_mean_and_max_by_hand():
    torch.testing.assert_close(MeanPooling()(REFINED), torch.tensor([[2.0, 4.0 / 3.0]]))
    torch.testing.assert_close(MaxPooling()(REFINED), torch.tensor([[3.0, 4.0]]))


def test_gem_by_hand_and_its_limits():
    # p = 2, channel 0: sqrt((1 + 4 + 9) / 3); channel 1: sqrt(16 / 3) (zeros clamp to eps)
    expected = torch.tensor([[(14.0 / 3.0) ** 0.5, (16.0 / 3.0) ** 0.5]])
    torch.testing.assert_close(GeMPooling(p=2.0)(REFINED), expected)
    torch.testing.assert_close(GeMPooling(p=1.0)(REFINED), MeanPooling()(REFINED.clamp(min=1e-6)))
    x = torch.rand(4, 50, 8) + 0.1
    big_p = GeMPooling(p=200.0)(x)
    assert torch.all(big_p <= x.amax(dim=1) + 1e-5)
    assert torch.all(big_p >= x.amax(dim=1) * 50 ** (-1 / 200) - 1e-5)  # mean >= max / N


def test_gem_gradient_is_finite_on_zero_channels():
    x = torch.zeros(2, 5, 3, requires_grad=True)
    GeMPooling(p=4.0)(x).sum().backward()
    assert torch.isfinite(x.grad).all()


@pytest.mark.parametrize("p,eps", [(0.0, 1e-6), (-1.0, 1e-6), (3.0, 0.0)])
def test_gem_rejects_bad_settings(p, eps):
    with pytest.raises(ValueError, match="must be > 0"):
        GeMPooling(p=p, eps=eps)


def test_network_g_is_the_normalised_pooled_refined_features():
    torch.manual_seed(0)
    backbone = PointNetBackbone(out_channels=8, local_mlp=[8], global_mlp=[8], seg_mlp=[8])
    points = torch.randn(3, 32, 3)
    for pooling, reduce in ((None, lambda r: r.mean(1)), (MaxPooling(), lambda r: r.amax(1))):
        net = DistinctNet(backbone, NoAttention(), pooling=pooling).eval()
        with torch.no_grad():
            out = net(points)
        torch.testing.assert_close(out["g"], F.normalize(reduce(out["refined"]), dim=1))


def test_checkpoint_configs_build_their_pooling_and_old_ones_the_mean():
    config = {"backbone": {"_target_": "distinct.models.backbones.PointNetBackbone",
                           "out_channels": 16},
              "attention": {"_target_": "distinct.models.attention.NoAttention"}}
    assert isinstance(build_network(config).pooling, MeanPooling)  # saved before pooling existed
    gem = build_network({**config, "pooling": {"_target_": "distinct.models.pooling.GeMPooling",
                                               "p": 3.0}}).pooling
    assert isinstance(gem, GeMPooling) and gem.p == 3.0
