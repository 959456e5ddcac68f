"""DistinctModule.training_step: one network pass per cloud type (the authors' BatchNorm
statistics) or one pass over their concatenation."""

from __future__ import annotations

import copy
import functools

import numpy as np
import pytest
import torch
from conftest import compose_config
from torch import nn

from distinct.losses import JointLoss
from distinct.models.attention import CBAMAttention
from distinct.models.backbones import PointNetBackbone
from distinct.models.network import DistinctNet
from distinct.module import DistinctModule
from distinct.train import build_module

NAMES = ("anchor", "positive", "negative")


def make_module(separate_passes: bool) -> DistinctModule:
    torch.manual_seed(0)
    net = DistinctNet(PointNetBackbone(out_channels=16, local_mlp=[16], global_mlp=[32],
                                       seg_mlp=[32]), CBAMAttention(16))
    module = DistinctModule(net, JointLoss(), functools.partial(torch.optim.Adam, lr=1e-3),
                            separate_passes=separate_passes)
    module.log = lambda *args, **kwargs: None  # no trainer attached
    rng = np.random.default_rng(0)
    centroids = rng.normal(size=(3, 16))
    module.set_clusters(centroids / np.linalg.norm(centroids, axis=1, keepdims=True),
                        np.array([0, 1, 2, 0, 1, 2]))
    return module


def make_batch(b: int = 4, n: int = 64) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(1)
    # the three cloud types differ in scale, so shared and per-type statistics differ
    batch = {name: torch.randn(b, n, 3, generator=gen) * (1 + i)
             for i, name in enumerate(NAMES)}
    batch["index"] = torch.arange(b)
    batch["neg_index"] = (torch.arange(b) + 1) % 6
    return batch


def batchnorms(net: nn.Module) -> list[nn.BatchNorm1d]:
    return [m for m in net.modules() if isinstance(m, nn.BatchNorm1d)]


def expected_loss(module: DistinctModule, batch: dict, separate: bool) -> torch.Tensor:
    """The loss computed by hand from a copy of the network in its state before the step."""
    net = copy.deepcopy(module.net)
    if separate:
        gs = [net(batch[name])["g"] for name in NAMES]
    else:
        gs = net(torch.cat([batch[name] for name in NAMES]))["g"].split(len(batch["anchor"]))
    outputs = dict(zip(("g", "g_pos", "g_neg"), gs, strict=True))
    torch.manual_seed(5)  # the loss' dropout on g
    return module.criterion(outputs, batch, module.centroids, module.assignments)["loss"]


@pytest.mark.parametrize("separate", [True, False])
def test_training_step_loss_and_batchnorm_updates(separate):
    module = make_module(separate)
    module.train()
    batch = make_batch()
    want = expected_loss(module, batch, separate)
    tracked = [int(bn.num_batches_tracked) for bn in batchnorms(module.net)]
    torch.manual_seed(5)
    got = module.training_step(batch, 0)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    # every BatchNorm updated its running statistics once per pass
    passes = 3 if separate else 1
    assert [int(bn.num_batches_tracked) for bn in batchnorms(module.net)] == \
        [t + passes for t in tracked]
    got.backward()
    assert all(p.grad is not None for p in module.net.parameters() if p.requires_grad)


def step_losses(batch: dict, train: bool) -> dict[bool, float]:
    """The training-step loss of the same network with separate passes and with one pass."""
    losses = {}
    for separate in (True, False):
        module = make_module(separate)
        module.train(train)
        torch.manual_seed(5)
        losses[separate] = module.training_step(batch, 0).item()
    return losses


def test_separate_and_joint_passes_differ_only_by_the_statistics():
    batch = make_batch()
    losses = step_losses(batch, train=True)
    assert abs(losses[True] - losses[False]) > 1e-4  # the clouds' scales differ per type
    # with eval-mode BatchNorm (running statistics) the two forms coincide
    evals = step_losses(batch, train=False)
    assert evals[True] == pytest.approx(evals[False], rel=1e-5)


def test_config_switch(tmp_path):
    for overrides, want in (([], False), (["separate_passes=true"], True),
                            (["experiment=paper"], True)):
        cfg = compose_config(["backbone=pointnet", *overrides], tmp_path)
        assert build_module(cfg).separate_passes is want
