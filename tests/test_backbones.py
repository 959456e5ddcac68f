"""Fast behavioural tests of the per-point backbones (small clouds)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import torch

from distinct.models.backbones import (
    DGCNNBackbone,
    PointCNNBackbone,
    PointNet2MSGBackbone,
    PointNet2SSGBackbone,
    PointNetBackbone,
)

N = 256
BACKBONES = [PointNetBackbone, PointNet2SSGBackbone, PointNet2MSGBackbone, PointCNNBackbone,
             DGCNNBackbone]
IDS = [c.__name__ for c in BACKBONES]
WITH_HEAD = [c for c in BACKBONES if c is not PointCNNBackbone]  # PointCNN ends in its decoder


def _small(cls, **kw):
    """Reduced widths so the whole file stays fast; same code paths as the defaults."""
    if cls is PointNetBackbone:
        cfg = dict(local_mlp=[16, 16], global_mlp=[16, 32, 64], seg_mlp=[32, 32])
    elif cls is PointCNNBackbone:  # radii and ratios for N = 256 filled-ball test clouds
        cfg = dict(sample_ratios=[0.5, 0.25, 0.125, 0.0625], radii=[0.2, 0.4, 0.6, 0.8],
                   channels=[16, 16, 32, 32], num_neighbors=[8, 8, 8, 8],
                   lifted_channels=None, depth_multipliers=None, decoder_channels=[32, 32, 24])
    elif cls is DGCNNBackbone:
        cfg = dict(num_neighbors=8, edge_mlps=[[16, 16], [16]], emb_channels=32, seg_mlp=[32, 24])
    elif cls is PointNet2SSGBackbone:
        cfg = dict(
            mlps=[[16, 16, 32], [32, 32, 64]],
            global_mlp=[64, 64, 128],
            fp_mlps=[[64, 64], [64, 32], [32, 32]],
            num_neighbors=[16, 32],
        )
    else:
        cfg = dict(
            mlps=[[[8, 16], [16, 16], [16, 24]], [[16, 32], [32, 32], [32, 48]]],
            global_mlp=[64, 128],
            fp_mlps=[[64, 64], [64, 32], [32, 32]],
            num_neighbors=[[8, 16, 32], [8, 16, 32]],
        )
    cfg.update(kw)
    return cls(out_channels=24, **cfg)


def _cloud(b, n=N, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(b, n, 3, generator=g)
    return x / x.norm(dim=-1, keepdim=True).amax(dim=1, keepdim=True)  # unit sphere


def _warm_bn(model, b=3):
    """A few train-mode passes so eval uses non-trivial running statistics."""
    model.train()
    with torch.no_grad():
        for s in range(3):
            model(_cloud(b, seed=100 + s))
    model.eval()


@pytest.mark.parametrize("cls", BACKBONES, ids=IDS)
def test_default_construction(cls):
    m = cls()
    assert m.out_channels == 128
    with torch.no_grad():
        y = m.eval()(_cloud(1, 1024))
    assert y.shape == (1, 1024, 128)


@pytest.mark.parametrize("cls", BACKBONES, ids=IDS)
def test_shape_and_all_parameters_get_gradients(cls):
    torch.manual_seed(0)
    m = _small(cls).train()
    x = _cloud(3)
    y = m(x)
    assert y.shape == (3, N, m.out_channels) == (3, N, 24)
    (y * torch.randn_like(y)).sum().backward()
    for name, p in m.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name


@pytest.mark.parametrize("cls", BACKBONES, ids=IDS)
def test_eval_permutation_equivariance(cls):
    torch.manual_seed(1)
    m = _small(cls)
    _warm_bn(m)
    x = _cloud(2, seed=7)
    perm = torch.randperm(N, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        y = m(x)
        yp = m(x[:, perm])
    torch.testing.assert_close(yp, y[:, perm], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(yp.mean(1), y.mean(1), atol=1e-5, rtol=1e-4)
    with torch.no_grad():  # deterministic
        torch.testing.assert_close(m(x), y, atol=0, rtol=0)


@pytest.mark.parametrize("cls", BACKBONES, ids=IDS)
def test_batch_size_one_eval_and_other_sizes(cls):
    m = _small(cls)
    _warm_bn(m)
    x = _cloud(2, seed=9)
    with torch.no_grad():
        y1 = m(x[:1])
        y2 = m(x)
        assert y1.shape == (1, N, 24)
        torch.testing.assert_close(y1[0], y2[0], atol=1e-5, rtol=1e-4)  # per-shape in eval
        assert m(_cloud(1, n=100)).shape == (1, 100, 24)


def _degenerate_clouds():
    dup = _cloud(2, n=16, seed=11).repeat(1, N // 16, 1)  # every point 16 times
    same = torch.zeros(1, N, 3) + 0.3  # a single position
    g = torch.Generator().manual_seed(12)
    cluster = torch.randn(2, N - 6, 3, generator=g) * 1e-3
    outliers = torch.randn(2, 6, 3, generator=g)
    outliers = 5 * outliers / outliers.norm(dim=-1, keepdim=True)  # isolated: balls of one point
    return {
        "duplicates": dup,
        "single_position": same,
        "cluster_outliers": torch.cat([cluster, outliers], 1),
    }


@pytest.mark.parametrize("cls", BACKBONES, ids=IDS)
def test_no_nan_on_degenerate_clouds(cls):
    torch.manual_seed(2)
    m = _small(cls)
    for name, x in _degenerate_clouds().items():
        m.train()
        y = m(x)
        (y * torch.randn_like(y)).sum().backward()
        assert torch.isfinite(y).all(), name
        for pname, p in m.named_parameters():
            assert p.grad is None or torch.isfinite(p.grad).all(), (name, pname)
        m.zero_grad()
        m.eval()
        with torch.no_grad():
            assert torch.isfinite(m(x)).all(), name


@pytest.mark.parametrize("cls", WITH_HEAD, ids=[c.__name__ for c in WITH_HEAD])
@pytest.mark.parametrize("head", ["bn_relu", "elu_bn", "linear"])
def test_heads(cls, head):
    torch.manual_seed(3)
    m = _small(cls, head=head, bn_momentum=0.5)
    x = _cloud(2, seed=13)
    y = m.train()(x)
    assert y.shape == (2, N, 24)
    if head == "bn_relu":
        assert (y >= 0).all()
    elif head == "elu_bn":
        assert (y < 0).any() and (y > 0).any()
        # train-mode BN output: per-channel zero mean over all points of the batch
        torch.testing.assert_close(y.mean((0, 1)), torch.zeros(24), atol=1e-4, rtol=0)
    else:
        assert (y < 0).any() and (y > 0).any()
    _warm_bn(m)
    with torch.no_grad():
        assert torch.isfinite(m(x)).all()
    bns = [mod for mod in m.modules() if isinstance(mod, torch.nn.BatchNorm1d)]
    assert bns and all(b.momentum == 0.5 for b in bns)


def test_invalid_arguments():
    with pytest.raises(ValueError):
        PointNetBackbone(head="relu")
    with pytest.raises(ValueError):
        PointNet2SSGBackbone(fp_mlps=[[64], [64]])
    with pytest.raises(ValueError):
        PointNet2MSGBackbone(radii=[[0.1, 0.2], [0.2, 0.4, 0.8]])
    with pytest.raises(ValueError):
        PointNetBackbone()(torch.zeros(2, 10, 2))


def test_pointnet2_normalize_xyz_and_sample_counts():
    m = _small(PointNet2SSGBackbone, normalize_xyz=True)
    y = m.train()(_cloud(2))
    assert torch.isfinite(y).all()
    from distinct.models.backbones.pointnet2 import num_samples_for

    assert [num_samples_for(r, 1024, 1024) for r in (0.5, 0.125)] == [512, 128]
    assert [num_samples_for(r, 2048, 2048) for r in (0.5, 0.125)] == [1024, 256]
    assert num_samples_for(0.125, 3, 2) == 1
    assert m.train()(_cloud(2, n=5)).shape == (2, 5, 24)  # tiny clouds: >= 1 point per level


def test_first_layer_decomposition_matches_concat_formulation():
    """The SA first layer equals Linear(concat(rel_xyz, feats)) on the grouped tensor."""
    from distinct.models.backbones.pointnet2 import SetAbstraction
    from distinct.ops import ball_query, farthest_point_sample, gather_points

    torch.manual_seed(4)
    sa = SetAbstraction(5, 0.25, [0.3], [8], [[16, 16]], normalize_xyz=True).eval()
    with torch.no_grad():
        for mod in sa.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.running_mean.uniform_(-1, 1)
                mod.running_var.uniform_(0.5, 2)
    xyz, feats = _cloud(2, n=64), torch.randn(2, 64, 5)
    with torch.no_grad():
        new_xyz, out = sa(xyz, feats)
        c_idx = farthest_point_sample(xyz, 16)
        centers = gather_points(xyz, c_idx)
        idx = ball_query(xyz, centers, 0.3, 8)
        rel = (gather_points(xyz, idx) - centers[:, :, None]) / 0.3
        grouped = torch.cat([rel, gather_points(feats, idx)], -1)
        h = grouped
        for layer in sa.mlps[0].layers:
            z = layer.linear(h)
            h = torch.relu(layer.bn(z.reshape(-1, z.shape[-1])).view(z.shape))
        ref = h.max(2).values
    torch.testing.assert_close(new_xyz, centers)
    torch.testing.assert_close(out, ref, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("training", [True, False])
def test_fused_bn_relu_max_matches_reference(training):
    from distinct.models.fused import bn_relu_max
    from distinct.models.layers import bn_act

    torch.manual_seed(5)
    y = torch.randn(3, 5, 6, 4, dtype=torch.float64)
    y[0, 1, 2:] = y[0, 1, 1]  # ties along the pooled dim (padded neighbours)
    bn_ref = torch.nn.BatchNorm1d(4, momentum=0.3).double()
    with torch.no_grad():
        bn_ref.weight.copy_(torch.tensor([1.5, -0.7, 0.0, 0.3]))
        bn_ref.bias.copy_(torch.tensor([0.1, 0.2, -0.3, 0.5]))
        bn_ref.running_mean.uniform_(-1, 1)
        bn_ref.running_var.uniform_(0.5, 2)
    bn_new = copy.deepcopy(bn_ref)
    bn_ref.train(training)
    bn_new.train(training)
    g = torch.randn(3, 5, 4, dtype=torch.float64)
    y1 = y.clone().requires_grad_()
    y2 = y.clone().requires_grad_()
    ref = bn_act(y1, bn_ref).amax(dim=2)
    out = bn_relu_max(y2, bn_new, dim=2)
    torch.testing.assert_close(out, ref)
    (ref * g).sum().backward()
    (out * g).sum().backward()
    torch.testing.assert_close(y2.grad, y1.grad)
    torch.testing.assert_close(bn_new.weight.grad, bn_ref.weight.grad)
    torch.testing.assert_close(bn_new.bias.grad, bn_ref.bias.grad)
    for name in ("running_mean", "running_var", "num_batches_tracked"):
        torch.testing.assert_close(getattr(bn_new, name), getattr(bn_ref, name))


@pytest.mark.parametrize("training", [True, False])
def test_fused_linear_bn_relu_max_matches_unfused_layers(training):
    """Values, running statistics and gradients of linear_bn_relu_max against the literal
    Linear -> BatchNorm -> ReLU -> amax; ties (repeated neighbour rows) only move the input
    gradient among the copies, whose sum is unchanged."""
    import torch.nn.functional as F

    from distinct.models.fused import linear_bn_relu_max
    from distinct.models.layers import bn_act

    torch.manual_seed(6)
    x = torch.randn(2, 4, 9, 5, dtype=torch.float64).relu()
    x[0, 1, 3:] = x[0, 1, 2]  # padded neighbours repeat one row
    w = torch.randn(6, 5, dtype=torch.float64)
    bn_ref = torch.nn.BatchNorm1d(6, momentum=0.3).double()
    with torch.no_grad():  # mixed signs (arg-max and arg-min channels); gamma = 0 with a
        bn_ref.weight.copy_(torch.tensor([1.5, -0.7, 0.0, 0.3, 1.0, -2.0]))  # dead ReLU
        bn_ref.bias.copy_(torch.tensor([0.1, 0.2, -0.3, 0.5, -0.1, 0.2]))
        bn_ref.running_mean.uniform_(-1, 1)
        bn_ref.running_var.uniform_(0.5, 2)
    bn_new = copy.deepcopy(bn_ref)
    bn_ref.train(training)
    bn_new.train(training)
    x1, x2 = x.clone().requires_grad_(), x.clone().requires_grad_()
    w1, w2 = w.clone().requires_grad_(), w.clone().requires_grad_()
    ref = bn_act(F.linear(x1, w1), bn_ref).amax(dim=-2)
    out = linear_bn_relu_max(x2, w2, bn_new)
    torch.testing.assert_close(out, ref)
    g = torch.randn_like(ref)
    (ref * g).sum().backward()
    (out * g).sum().backward()
    torch.testing.assert_close(w2.grad, w1.grad)
    torch.testing.assert_close(bn_new.weight.grad, bn_ref.weight.grad)
    torch.testing.assert_close(bn_new.bias.grad, bn_ref.bias.grad)
    untied = torch.ones(2, 4, dtype=torch.bool)
    untied[0, 1] = False
    torch.testing.assert_close(x2.grad[untied], x1.grad[untied])
    torch.testing.assert_close(x2.grad[0, 1, :2], x1.grad[0, 1, :2])
    torch.testing.assert_close(x2.grad[0, 1, 2:].sum(0), x1.grad[0, 1, 2:].sum(0))
    for name in ("running_mean", "running_var", "num_batches_tracked"):
        torch.testing.assert_close(getattr(bn_new, name), getattr(bn_ref, name))
    if training:  # BatchNorm's own error for a single value per channel
        with pytest.raises(ValueError, match="more than 1 value"):
            linear_bn_relu_max(x[:1, :1, :1], w, bn_new)


@pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16, torch.float64])
def test_max_with_index_matches_torch_max(dtype):
    """The channels-last max_pool2d path (float32 / bf16) and the fallback give torch.max's
    values and first-maximum indices, ties and all-negative channels included; the arg-min
    of mixed-sign BatchNorm channels likewise."""
    from distinct.models.fused import max_with_index, select_extremes

    torch.manual_seed(7)
    y = torch.randn(37, 11, 19).to(dtype)
    y[:, 6] = y[:, 2]  # ties: the first index wins
    y[3] = y[3, :1]  # a group whose neighbours are all one row
    y[:, :, 4] = -y[:, :, 4].abs() - 1  # an all-negative channel
    for arr in (y, y.transpose(0, 1).contiguous().transpose(0, 1)):  # also non-contiguous
        val, idx = max_with_index(arr, 1)
        ref_val, ref_idx = arr.max(1)
        assert torch.equal(val, ref_val) and torch.equal(idx, ref_idx)
        assert idx.dtype == torch.int64 and val.shape == (37, 19)
    pos = torch.rand(19) > 0.5
    sel, arg = select_extremes(y, 1, pos, with_index=True)
    lo_val, lo_idx = y.min(1)
    hi_val, hi_idx = y.max(1)
    assert torch.equal(sel, torch.where(pos, hi_val, lo_val))
    assert torch.equal(arg, torch.where(pos, hi_idx, lo_idx))
    for flag in (True, False):
        sel, arg = select_extremes(y, 1, torch.full((19,), flag), with_index=True)
        want = y.max(1) if flag else y.min(1)
        assert torch.equal(sel, want[0]) and torch.equal(arg, want[1])


def _unfused(monkeypatch):
    from distinct.models import layers

    monkeypatch.setattr(layers, "fusable", lambda *args: False)


@pytest.mark.parametrize("name", ["pointnet2", "pointnet2_lite", "pointnet2_local",
                                  "pointnet2_msg", "pointnet"])
def test_fused_pointnet2_equals_unfused_layers_same_weights(name, monkeypatch):
    """Same state_dict (keys and shapes unchanged, so old checkpoints load) -> same outputs
    and parameter gradients: float64 to 1e-10, float32 within float rounding."""
    for dtype, tol in ((torch.float64, 1e-10), (torch.float32, 2e-3)):
        torch.manual_seed(7)
        fused = _from_yaml(name).to(dtype).train()
        plain = _from_yaml(name).to(dtype).train()
        assert fused.state_dict().keys() == plain.state_dict().keys()
        plain.load_state_dict(fused.state_dict())
        x = _cloud(2, n=N).to(dtype)
        out = fused(x)
        out.square().mean().backward()
        with monkeypatch.context() as m:
            _unfused(m)
            ref = plain(x)
            ref.square().mean().backward()
        torch.testing.assert_close(out, ref, atol=tol, rtol=tol)
        # (a BatchNorm bias feeding only another BatchNorm has a gradient of 0 + rounding)
        floor = max(tol, 1e-6) * max(q.grad.abs().max() for q in plain.parameters())
        for (key, p), q in zip(fused.named_parameters(), plain.parameters(), strict=True):
            scale = q.grad.abs().max() + floor
            assert ((p.grad - q.grad).abs().max() / scale) < tol, key
        for key, buf in fused.named_buffers():
            torch.testing.assert_close(buf, dict(plain.named_buffers())[key], atol=tol, rtol=tol)
        with torch.no_grad():
            ev = fused.eval()(x)
            with monkeypatch.context() as m:
                _unfused(m)
                torch.testing.assert_close(ev, plain.eval()(x), atol=tol, rtol=tol)


BACKBONE_CONFS = sorted(
    p.stem for p in (Path(__file__).resolve().parents[1] / "conf" / "backbone").glob("*.yaml"))


def _from_yaml(name):
    """Compose conf/backbone/<name>.yaml (in-group defaults included) and build it."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.utils import instantiate

    GlobalHydra.instance().clear()
    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose("train", overrides=[f"backbone={name}", "paths.output_dir=."])
    return instantiate(cfg.backbone)


@pytest.mark.parametrize("name", BACKBONE_CONFS)
def test_instantiate_from_backbone_yaml(name):
    """Every conf/backbone/*.yaml builds and maps (1, N, 3) -> (1, N, M)."""
    m = _from_yaml(name)
    assert isinstance(m, tuple(BACKBONES))
    with torch.no_grad():
        y = m.eval()(_cloud(1, n=N))
    assert y.shape == (1, N, m.out_channels)


@pytest.mark.parametrize("cls", BACKBONES, ids=IDS)
def test_runs_under_cpu_bf16_autocast(cls):
    m = _small(cls).train()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = m(_cloud(2, n=64))
    y.float().square().mean().backward()
    assert torch.isfinite(y.float()).all()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in m.parameters())


def test_pointnet2_without_global_level_is_local():
    """global_mlp=[] drops the global level: a far-away change leaves a point's feature alone."""
    m = PointNet2SSGBackbone(out_channels=16, sample_ratios=[0.25, 0.0625], radii=[0.15, 0.3],
                             num_neighbors=[8, 16], mlps=[[16, 16], [16, 32]], global_mlp=[],
                             fp_mlps=[[32, 32], [32, 32]])
    assert not m.has_global
    x = _cloud(2, n=256)
    out = m(x)
    assert out.shape == (2, 256, 16)
    out.sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in m.parameters())
    with pytest.raises(ValueError, match="fp_mlps needs 2 entries"):
        PointNet2SSGBackbone(global_mlp=[], fp_mlps=[[8], [8], [8]])


@pytest.fixture(scope="module")
def airplanes():
    """Three synthetic airplanes, 1,024 surface points each (unit sphere): the density the
    shipped radii are designed for (filled-ball random clouds leave PointCNN's coarsest
    query balls with only their centre)."""
    from distinct.data.sources import load_synthetic

    return torch.from_numpy(load_synthetic(num_shapes=3, pool_size=1024).points).float()


def _random_projection_loss(y):
    # not y.square().mean(): after a final train-mode BatchNorm (PointCNN's decoder) that is
    # ~gamma^2 + beta^2 whatever the input, so no gradient would reach the earlier layers
    w = torch.randn(y.shape, generator=torch.Generator().manual_seed(0))
    return (y * w).sum()


@pytest.mark.parametrize("name", BACKBONE_CONFS)
def test_every_config_trains_and_is_permutation_equivariant(name, airplanes):
    """Each conf/backbone/*.yaml at its shipped sizes: (B, N, M) output, a non-zero gradient
    for every parameter, and in eval mode per-point features that permute with the input
    points and a per-shape g (DistinctNet with CBAM) that does not change."""
    from distinct.models.attention import CBAMAttention
    from distinct.models.network import DistinctNet

    torch.manual_seed(0)
    m = _from_yaml(name).train()
    out = m(airplanes[:2])
    assert out.shape == (2, 1024, m.out_channels)
    _random_projection_loss(out).backward()
    dead = [n for n, p in m.named_parameters() if p.grad is None or p.grad.abs().sum() == 0]
    assert not dead, dead
    net = DistinctNet(m, CBAMAttention(m.out_channels))
    net.train()
    with torch.no_grad():
        for _ in range(2):
            net(airplanes)
    net.eval()
    x = airplanes[2:]
    perm = torch.randperm(x.shape[1], generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        y, y_perm = net(x), net(x[:, perm])
    torch.testing.assert_close(y_perm["features"], y["features"][:, perm], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(y_perm["g"], y["g"], atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("name", BACKBONE_CONFS)
def test_every_config_one_cloud_and_batch(name, airplanes):
    """Eval mode: a cloud gives the same features alone and inside a batch."""
    m = _from_yaml(name)
    m.train()
    with torch.no_grad():
        m(airplanes)
    m.eval()
    with torch.no_grad():
        one, batch = m(airplanes[1:2]), m(airplanes)
    assert one.shape == (1, 1024, m.out_channels) and batch.shape == (3, 1024, m.out_channels)
    torch.testing.assert_close(one[0], batch[1], atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("name", BACKBONE_CONFS)
def test_every_config_finite_on_degenerate_clouds(name):
    """Duplicates, one position, a tight cluster with isolated outliers (query balls of a
    single point): finite outputs and gradients in train mode, finite outputs in eval."""
    torch.manual_seed(2)
    m = _from_yaml(name)
    for what, x in _degenerate_clouds().items():
        m.train()
        y = m(x)
        _random_projection_loss(y).backward()
        assert torch.isfinite(y).all(), what
        for pname, p in m.named_parameters():
            assert p.grad is None or torch.isfinite(p.grad).all(), (what, pname)
        m.zero_grad()
        m.eval()
        with torch.no_grad():
            assert torch.isfinite(m(x)).all(), what


def test_pointnet2_without_xyz_skip_is_translation_invariant():
    """Only relative coordinates reach the features: shifting the cloud changes nothing."""
    m = PointNet2SSGBackbone(out_channels=16, sample_ratios=[0.25, 0.0625], radii=[0.15, 0.3],
                             num_neighbors=[8, 16], mlps=[[16, 16], [16, 32]], global_mlp=[],
                             fp_mlps=[[32, 32], [32, 32]], xyz_skip=False)
    _warm_bn(m)
    x = _cloud(1, n=256, seed=3)
    with torch.no_grad():
        y, y_shift = m(x), m(x + torch.tensor([0.3, -0.2, 0.1]))
    assert torch.allclose(y, y_shift, atol=1e-4)
    with_skip = PointNet2SSGBackbone(out_channels=16, xyz_skip=True)
    _warm_bn(with_skip)
    with torch.no_grad():
        a, b = with_skip(x), with_skip(x + 0.3)
    assert not torch.allclose(a, b, atol=1e-3)  # absolute xyz does reach the output


# ------------------------------------------------------------------------------ PointCNN


def test_pointcnn_parameter_count_matches_the_papers_network():
    """Counted by hand from the authors' TF graph (pointfly layers: no bias before a BN,
    gamma + beta per BN): X-Conv levels 27,248 + 28,664 + 45,680 + 110,816, decoder
    98,816 + 82,432 + 37,120 + 16,640 = 447,416; CBAM (conv + bias + BN, twice 128 x 128, and
    the 2 -> 1 spatial layer) 33,541: 480,957 = the paper's "0.48 M"."""
    from distinct.models.attention import CBAMAttention

    m = PointCNNBackbone()
    count = lambda mod: sum(p.numel() for p in mod.parameters())  # noqa: E731
    assert [count(level) for level in m.encoder] == [27248, 28664, 45680, 110816]
    assert [count(d) for d in m.decoder] == [98816, 82432, 37120, 16640]
    assert count(m) == 447416
    assert count(m) + count(CBAMAttention(128)) == 480957
    # derived sizes: C1//2, C1//4, C2//4, C3//4 and 4, ceil(C_l / C_{l-1})
    derived = PointCNNBackbone(lifted_channels=None, depth_multipliers=None)
    assert count(derived) == 447416
    assert [lv.lift0.out_features for lv in derived.encoder] == [16, 8, 16, 32]
    assert [lv.depthwise.shape[-1] for lv in derived.encoder] == [4, 2, 2, 2]


def _reference_xconv(level, xyz, feats):
    """The authors' X-Conv written with the literal conv layers (channels-first Conv2d with
    kernel (1, K), groups for the depthwise ones), sharing ``level``'s weights."""
    from distinct.ops import ball_query, farthest_point_sample, gather_points

    k = level.k
    s = max(1, round(level.sample_ratio * xyz.shape[1]))
    new_xyz = gather_points(xyz, farthest_point_sample(xyz, s))
    idx = ball_query(xyz, new_xyz, level.radius, k)
    local = gather_points(xyz, idx) - new_xyz[:, :, None]  # (B, S, K, 3)
    b = xyz.shape[0]

    def ebn(y, bn, act=True):  # y channels-last
        return bn((torch.nn.functional.elu(y) if act else y).reshape(-1, y.shape[-1])).view(
            y.shape)

    lifted = ebn(ebn(local @ level.lift0.weight.t(), level.lift0_bn) @ level.lift1.weight.t(),
                 level.lift1_bn)
    if feats is not None:
        lifted = torch.cat([lifted, gather_points(feats, idx)], -1)
    # X_0: conv (1, K) over (B*S, 3, 1, K)
    w0 = level.x0.weight.view(k * k, k, 3).permute(0, 2, 1).unsqueeze(2)  # (K*K, 3, 1, K)
    inp = local.reshape(b * s, k, 3).permute(0, 2, 1).unsqueeze(2)
    x = ebn(torch.nn.functional.conv2d(inp, w0).view(b, s, k * k), level.x0_bn)
    for w, bn, act in ((level.x1_weight, level.x1_bn, True), (level.x2_weight, level.x2_bn, False)):
        # depthwise (1, K), multiplier K: input channel c = column of the K x K matrix
        inp = x.view(b * s, k, k).permute(0, 2, 1).unsqueeze(2)  # (BS, c, 1, w)
        wd = w.permute(1, 2, 0).reshape(k * k, 1, 1, k)  # out c*K + m <- [w, c, m]
        x = ebn(torch.nn.functional.conv2d(inp, wd, groups=k).view(b, s, k * k), bn, act)
    fts = x.view(b, s, k, k) @ lifted  # (B, S, K, C)
    c = fts.shape[-1]
    dm = level.depthwise.shape[-1]
    inp = fts.reshape(b * s, k, c).permute(0, 2, 1).unsqueeze(2)  # (BS, C, 1, K)
    wd = level.depthwise.permute(1, 2, 0).reshape(c * dm, 1, 1, k)
    dw = torch.nn.functional.conv2d(inp, wd, groups=c).view(b, s, c * dm)
    return new_xyz, ebn(dw @ level.pointwise.weight.t(), level.conv_bn)


@pytest.mark.parametrize("with_feats", [True, False])
def test_xconv_matches_literal_conv_layers(with_feats):
    from distinct.models.backbones import XConv

    torch.manual_seed(6)
    level = XConv(5 if with_feats else 0, 24, 8, 3, 0.25, 0.4, num_neighbors=6).double()
    level.eval()
    with torch.no_grad():
        for mod in level.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.running_mean.uniform_(-0.5, 0.5)
                mod.running_var.uniform_(0.5, 2)
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.uniform_(-0.5, 0.5)
    xyz = _cloud(2, n=64).double()
    feats = torch.randn(2, 64, 5, dtype=torch.float64) if with_feats else None
    with torch.no_grad():
        new_xyz, out = level(xyz, feats)
        ref_xyz, ref = _reference_xconv(level, xyz, feats)
    torch.testing.assert_close(new_xyz, ref_xyz)
    torch.testing.assert_close(out, ref)


def test_pointcnn_shared_first_ball_query_is_exact(airplanes):
    """Reusing the covariance balls for level 1 gives what a fresh search gives."""
    m = _from_yaml("pointcnn")
    _warm_bn(m)
    x = airplanes[:2]
    with torch.no_grad():
        cov, cov_idx = m.input_features(x)
        shared = m.encoder[0](x, cov, None, cov_idx)
        fresh = m.encoder[0](x, cov, None, None)
    torch.testing.assert_close(shared[1], fresh[1], atol=0, rtol=0)


def test_pointcnn_options_and_errors():
    torch.manual_seed(7)
    xyz_only = _small(PointCNNBackbone, use_covariance=False, with_x_transform=False)
    assert xyz_only.encoder[0].in_channels == 0 and not hasattr(xyz_only.encoder[0], "x0")
    y = xyz_only.train()(_cloud(2))
    assert y.shape == (2, N, 24) and torch.isfinite(y).all()
    # covariance features: the 9 values of the 16-neighbour covariance within 0.1
    m = PointCNNBackbone()
    feats, idx = m.input_features(_cloud(1))
    assert feats.shape == (1, N, 9) and idx.shape == (1, N, 16)
    with pytest.raises(ValueError, match="radii"):
        PointCNNBackbone(radii=[0.1, 0.2])
    with pytest.raises(ValueError, match="decoder_channels needs 3"):
        PointCNNBackbone(decoder_channels=[256, 128])
    with pytest.raises(ValueError, match="xyz must be"):
        m(torch.zeros(1, 10, 2))


def test_paper_experiment_uses_pointcnn(tmp_path):
    from conftest import compose_config

    cfg = compose_config(["experiment=paper"], tmp_path)
    assert cfg.backbone._target_.endswith("PointCNNBackbone")
    assert cfg.attention._target_.endswith("CBAMAttention")


# ------------------------------------------------------------------------------- DGCNN


def test_feature_knn_matches_brute_force():
    from distinct.models.backbones.dgcnn import feature_knn

    feats = torch.randn(2, 50, 7, dtype=torch.float64)
    idx = feature_knn(feats, 5)
    ref = torch.cdist(feats, feats).argsort(dim=-1)[..., :5]
    assert torch.equal(idx.sort(-1).values, ref.sort(-1).values)
    assert (idx[..., 0] == torch.arange(50)).all()  # itself first


def test_edgeconv_matches_explicit_edge_features():
    from distinct.models.backbones import EdgeConv
    from distinct.models.backbones.dgcnn import feature_knn
    from distinct.ops import gather_points

    torch.manual_seed(8)
    conv = EdgeConv(4, [8, 6]).double().eval()
    feats = torch.randn(2, 30, 4, dtype=torch.float64)
    idx = feature_knn(feats, 5)
    with torch.no_grad():
        out = conv(feats, idx)
        nbr = gather_points(feats, idx)
        center = feats.unsqueeze(2).expand_as(nbr)
        h = torch.cat([nbr - center, center], -1)  # (B, N, k, 2C) edge features
        for lin, bn in zip(conv.linears, conv.bns, strict=True):
            h = torch.nn.functional.leaky_relu(bn(lin(h).reshape(-1, bn.num_features)), 0.2)
            h = h.view(2, 30, 5, -1)
        ref = h.amax(2)
    torch.testing.assert_close(out, ref)


def test_dgcnn_errors():
    with pytest.raises(ValueError, match="num_neighbors"):
        DGCNNBackbone(num_neighbors=0)
    with pytest.raises(ValueError):
        DGCNNBackbone(seg_mlp=[])


def test_fold_batchnorm_matches_eval_batchnorm_by_hand():
    """x W'^T + b == BN_eval(x W^T) for hand-set statistics, affine and not."""
    from distinct.models.fused import fold_batchnorm

    w = torch.tensor([[1.0, 2.0], [-1.0, 0.5], [0.0, 3.0]])
    x = torch.tensor([[1.0, -1.0], [2.0, 0.5]])
    for affine in (True, False):
        bn = torch.nn.BatchNorm1d(3, affine=affine, eps=0.0).eval()
        bn.running_mean.copy_(torch.tensor([1.0, -2.0, 0.5]))
        bn.running_var.copy_(torch.tensor([4.0, 0.25, 1.0]))
        if affine:
            bn.weight.data.copy_(torch.tensor([2.0, -1.0, 0.5]))
            bn.bias.data.copy_(torch.tensor([0.0, 1.0, -3.0]))
        w2, b = fold_batchnorm(w, bn)
        gamma = bn.weight.data if affine else torch.ones(3)
        beta = bn.bias.data if affine else torch.zeros(3)
        # by hand: ((x W^T) - mean) / sqrt(var) * gamma + beta
        expect = ((x @ w.t()) - bn.running_mean) / bn.running_var.sqrt() * gamma + beta
        torch.testing.assert_close(x @ w2.t() + b, expect)
        torch.testing.assert_close(x @ w2.t() + b, bn(x @ w.t()))
    with pytest.raises(ValueError, match="eval mode"):
        fold_batchnorm(w, torch.nn.BatchNorm1d(3).train())


@pytest.mark.parametrize("name", ["pointnet2", "pointnet2_local", "pointnet2_msg", "pointnet"])
def test_eval_batchnorm_folding_equals_plain_layers(name, monkeypatch):
    """Eval mode folds every BatchNorm (and takes the pool before bias + ReLU): same outputs
    as the plain layers with trained running statistics, and same input gradients."""
    from distinct.models import layers

    torch.manual_seed(3)
    m = _from_yaml(name).double().train()
    x = _cloud(3, n=N).double()
    for _ in range(3):  # running statistics away from (0, 1)
        m(x + 0.05 * torch.randn_like(x))
    m.eval()
    xg = x.clone().requires_grad_(True)
    out = m(xg)
    out.square().sum().backward()
    with torch.no_grad():
        folded_nograd = m(x)
    with monkeypatch.context() as mp:
        mp.setattr(layers, "FOLD_BATCHNORM_IN_EVAL", False)
        xr = x.clone().requires_grad_(True)
        ref = m(xr)
        ref.square().sum().backward()
    torch.testing.assert_close(out, ref, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(folded_nograd, ref.detach(), atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(xg.grad, xr.grad, atol=1e-9, rtol=1e-9)
    # under bf16 autocast the folded path stays in bf16 and close to float32
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        low = m.float()(x.float())
    rel = (low.float() - ref.float()).norm() / ref.float().norm()
    assert low.dtype == torch.bfloat16 and rel < 0.05


@pytest.mark.parametrize("name", ["pointnet2", "pointnet2_msg"])
def test_fused_pooled_layers_under_bf16_autocast_match_unfused(name, monkeypatch):
    """Under CPU bf16 autocast the fused pooled layers run their GEMMs in bf16 and keep
    float32 parameter gradients that agree with the unfused autocast layers (same bf16
    rounding class: relative error of a few per cent, gradient cosine ~1)."""
    torch.manual_seed(5)
    fused = _from_yaml(name).train()
    plain = _from_yaml(name).train()
    plain.load_state_dict(fused.state_dict())
    x = _cloud(2, n=N)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = fused(x)
    out.float().square().mean().backward()
    with monkeypatch.context() as m, torch.autocast("cpu", dtype=torch.bfloat16):
        _unfused(m)
        ref = plain(x)
    ref.float().square().mean().backward()
    rel = (out.float() - ref.float()).norm() / ref.float().norm()
    assert rel < 0.05
    # (a BatchNorm bias feeding only another BatchNorm has a gradient of 0 + rounding)
    floor = 1e-3 * max(r.grad.abs().max() for r in plain.parameters())
    for (key, p), q in zip(fused.named_parameters(), plain.parameters(), strict=True):
        assert p.grad.dtype == torch.float32, key
        a, b = p.grad.flatten(), q.grad.flatten()
        if b.abs().max() > floor:
            assert torch.nn.functional.cosine_similarity(a, b, dim=0) > 0.98, key


def test_linear_relu_matches_linear_then_relu():
    """The fused eval GEMM + bias + ReLU equals F.linear + ReLU (float32 and bf16, any
    leading shape, non-contiguous input) and falls back to autograd-able ops under grad."""
    import torch.nn.functional as F

    from distinct.models.fused import linear_relu

    g = torch.Generator().manual_seed(0)
    w, b = torch.randn(5, 4, generator=g), torch.randn(5, generator=g)
    for shape in ((7, 4), (2, 3, 4), (2, 3, 6, 4)):
        x = torch.randn(*shape, generator=g)
        for dtype, tol in ((torch.float32, 1e-6), (torch.bfloat16, 2e-2)):
            with torch.no_grad():
                out = linear_relu(x.to(dtype), w.to(dtype), b.to(dtype))
                ref = F.relu(F.linear(x.to(dtype), w.to(dtype), b.to(dtype)))
            assert out.shape == (*shape[:-1], 5) and out.dtype == dtype
            torch.testing.assert_close(out.float(), ref.float(), atol=tol, rtol=tol)
    x = torch.randn(3, 8, generator=g)[:, ::2]  # non-contiguous
    with torch.no_grad():
        torch.testing.assert_close(linear_relu(x, w, b), F.relu(F.linear(x, w, b)))
    wg = w.clone().requires_grad_(True)
    linear_relu(x, wg, b).sum().backward()
    assert wg.grad is not None and torch.isfinite(wg.grad).all()
