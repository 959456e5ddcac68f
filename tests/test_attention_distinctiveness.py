import numpy as np
import pytest
import torch

from distinct.distinctiveness import predict_distinctiveness, raw_distinctiveness
from distinct.models.attention import CBAMAttention, NoAttention
from distinct.models.network import DistinctNet
from distinct.scoring import normalize_d as minmax_normalize


class TinyBackbone(torch.nn.Module):
    out_channels = 8

    def __init__(self):
        super().__init__()
        self.lin = torch.nn.Linear(3, 8)

    def forward(self, x):
        return self.lin(x)


def test_cbam_weights_match_code_semantics():
    torch.manual_seed(0)
    att = CBAMAttention(channels=8, final_relu=True)
    feats = torch.randn(3, 50, 8)
    att.train()
    refined, w = att(feats)
    cw, sw = w["channel_weights"], w["spatial_weights"]
    assert refined.shape == feats.shape and cw.shape == (3, 1, 8) and sw.shape == (3, 50, 1)
    # sigmoid of a sum of two ReLU outputs / of a ReLU output: weights in [0.5, 1)
    assert cw.min() >= 0.5 and cw.max() < 1 and sw.min() >= 0.5 and sw.max() < 1
    assert torch.allclose(refined, feats * cw * sw)
    # spatial weights come from F itself: recompute by hand from max/mean over channels
    desc = torch.stack([feats.amax(2), feats.mean(2)], -1)
    s = att.spatial_bn(att.spatial(desc).reshape(-1, 1)).reshape(3, 50, 1)
    assert torch.allclose(sw, torch.sigmoid(torch.relu(s)), atol=1e-6)


def test_cbam_textbook_form_can_go_below_half():
    torch.manual_seed(0)
    att = CBAMAttention(channels=8, final_relu=False).train()
    _, w = att(torch.randn(4, 64, 8))
    assert w["spatial_weights"].min() < 0.5


def test_no_attention_is_identity():
    f = torch.randn(2, 5, 4)
    r, w = NoAttention()(f)
    assert r is f and w == {}


def test_network_g_is_unit_mean_of_refined():
    torch.manual_seed(0)
    net = DistinctNet(TinyBackbone(), CBAMAttention(8)).eval()
    out = net(torch.randn(2, 30, 3))
    assert out["g"].shape == (2, 8)
    assert torch.allclose(out["g"].norm(dim=1), torch.ones(2), atol=1e-6)
    mean = out["refined"].mean(1)
    assert torch.allclose(out["g"], mean / mean.norm(dim=1, keepdim=True), atol=1e-6)
    with pytest.raises(ValueError, match=r"\(B, N, 3\)"):
        net(torch.randn(30, 3))


def test_reducers_hand_computed():
    f = torch.tensor([[[1.0, -2.0, 3.0, 0.0], [0.5, 0.5, 0.5, 0.5]]])
    assert torch.allclose(raw_distinctiveness(f, "max"), torch.tensor([[3.0, 0.5]]))
    assert torch.allclose(raw_distinctiveness(f, "top3"), torch.tensor([[4.0 / 3, 0.5]]))
    assert torch.allclose(raw_distinctiveness(f, "l2"), torch.tensor([[14**0.5, 1.0]]))
    assert torch.allclose(raw_distinctiveness(f, "mean"), torch.tensor([[0.5, 0.5]]))
    with pytest.raises(ValueError, match="reduce must be one of"):
        raw_distinctiveness(f, "median")


def test_minmax_per_shape():
    raw = np.array([[2.0, 4.0, 3.0], [1.0, 1.0, 1.0]])
    d = minmax_normalize(raw)
    assert np.allclose(d, [[0, 1, 0.5], [0, 0, 0]])
    dt = minmax_normalize(torch.tensor(raw))
    assert torch.allclose(dt, torch.tensor(d))


def test_predict_distinctiveness_ranges_and_restores_mode():
    net = DistinctNet(TinyBackbone(), CBAMAttention(8)).train()
    res = predict_distinctiveness(net, np.random.default_rng(0).normal(size=(5, 40, 3)),
                                  batch_size=2)
    assert net.training
    assert res["raw"].shape == (5, 40) and res["g"].shape == (5, 8)
    assert "d" not in res  # d is the Scorer's (distinct.scoring.normalize_d)
    assert res["spatial_weights"].shape == (5, 40)


def test_contrast_rule_hand_computed():
    from distinct.distinctiveness import contrast_distinctiveness

    f = torch.tensor([[[1.0, 0.0], [0.0, 1.0], [2.0, 0.0]]])
    c = torch.tensor([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    # g ~ (1, 1/3) -> cluster 0; others' mean = (-0.5, 0.5); direction = (1.5, -0.5)
    assert torch.allclose(contrast_distinctiveness(f, c), torch.tensor([[1.5, -0.5, 3.0]]))
    with pytest.raises(ValueError, match="needs the cluster centroids"):
        raw_distinctiveness(f, "contrast")
    assert torch.allclose(raw_distinctiveness(f, "contrast", c), contrast_distinctiveness(f, c))
