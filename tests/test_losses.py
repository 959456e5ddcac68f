import math

import pytest
import torch

from distinct.losses import (
    CenterContrastiveLoss,
    ClusterOnlyLoss,
    JointLoss,
    SupervisedLoss,
    center_loss,
    cluster_softmax_loss,
    contrastive_loss,
)

E = torch.tensor([[1.0, 0.0]])
C = torch.tensor([[1.0, 0.0], [0.0, 1.0]])


def test_cluster_softmax_hand_computed():
    # logits [1, 0] / tau; target 0 -> -log(e / (e + 1)) = log(1 + e^-1)
    loss = cluster_softmax_loss(E, C, torch.tensor([0]), tau=1.0)
    assert loss.item() == pytest.approx(math.log(1 + math.exp(-1)), rel=1e-6)
    # tau 0.07 with the wrong target: -log(e^0 / (e^(1/.07) + 1))
    loss = cluster_softmax_loss(E, C, torch.tensor([1]), tau=0.07)
    assert loss.item() == pytest.approx(math.log(math.exp(1 / 0.07) + 1), rel=1e-5)


def test_cluster_softmax_batch_mean():
    g = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    loss = cluster_softmax_loss(g, C, torch.tensor([0, 1]), tau=1.0)
    assert loss.item() == pytest.approx(math.log(1 + math.exp(-1)), rel=1e-6)


def test_contrastive_code_and_paper_forms():
    g, pos = E, torch.tensor([[0.0, 1.0]])
    antipodal = torch.tensor([[-1.0, 0.0]])
    # ||g - g+||^2 = 2; ||g - g-|| = 2 = margin -> hinge 0
    assert contrastive_loss(g, pos, antipodal, 2.0, "code").item() == pytest.approx(2.0)
    # orthogonal negative: ||g - g-|| = sqrt 2, hinge 2 - sqrt 2
    h = 2 - math.sqrt(2)
    assert contrastive_loss(g, pos, pos, 2.0, "code").item() == pytest.approx(2 + h * h, rel=1e-6)
    assert contrastive_loss(g, pos, pos, 2.0, "paper").item() == pytest.approx(
        math.sqrt(2) + h, rel=1e-6)
    with pytest.raises(ValueError, match="contrastive_form"):
        contrastive_loss(g, pos, pos, 2.0, "other")


def test_center_loss_hand_computed():
    g = torch.tensor([[1.0, 0.0], [1.0, 0.0]])
    # first sits on its centroid (0), second is sqrt 2 away: 1/2 * 2 = 1; mean 0.5
    assert center_loss(g, C, torch.tensor([0, 1])).item() == pytest.approx(0.5)


def test_shapes_without_a_cluster_target_add_nothing():
    """A target of -1 (a held first cluster's uncertain shape) is skipped: the loss is the
    mean over the shapes with one; a batch without any gives 0 and a zero gradient."""
    g = torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]], requires_grad=True)
    skipped = cluster_softmax_loss(g, C, torch.tensor([0, -1, 1]), tau=1.0)
    # rows 0 and 2: log(1 + e^-1) and log(e + 1)
    expected = (math.log(1 + math.exp(-1)) + math.log(math.exp(1) + 1)) / 2
    assert skipped.item() == pytest.approx(expected, rel=1e-6)
    none = cluster_softmax_loss(g, C, torch.tensor([-1, -1, -1]), tau=1.0)
    none.backward()
    assert none.item() == 0.0 and torch.equal(g.grad, torch.zeros_like(g))
    # center loss: the second row (sqrt 2 from centroid 1) skipped, the third counts 1
    assert center_loss(g.detach(), C, torch.tensor([0, -1, 1])).item() == pytest.approx(0.5)
    assert center_loss(g.detach(), C, torch.tensor([-1, -1, -1])).item() == 0.0


def _outputs():
    torch.manual_seed(0)
    g = torch.nn.functional.normalize(torch.randn(4, 2), dim=1)
    return {"g": g, "g_pos": g.flip(0), "g_neg": -g}


def test_joint_loss_combines_terms_and_dropout_only_in_training():
    out = _outputs()
    batch = {"index": torch.tensor([0, 1, 2, 3])}
    assignments = torch.tensor([0, 1, 0, 1])
    loss = JointLoss(alpha=3.0, tau=0.07, dropout=0.2).eval()
    terms = loss(out, batch, C, assignments)
    expected_cluster = cluster_softmax_loss(out["g"], C, assignments, 0.07)
    expected_cont = contrastive_loss(out["g"], out["g_pos"], out["g_neg"], 2.0, "code")
    assert terms["cluster"].item() == pytest.approx(expected_cluster.item(), rel=1e-6)
    assert terms["loss"].item() == pytest.approx(
        expected_cluster.item() + 3.0 * expected_cont.item(), rel=1e-6)
    loss.train()
    torch.manual_seed(1)
    assert loss(out, batch, C, assignments)["cluster"].item() != pytest.approx(
        expected_cluster.item())
    assert JointLoss.clouds == ("anchor", "positive", "negative")


def test_cluster_only_center_and_supervised():
    out = _outputs()
    batch = {"index": torch.tensor([0, 1, 2, 3]), "label": torch.tensor([0, 1, 1, 0])}
    a = torch.tensor([1, 1, 0, 0])
    only = ClusterOnlyLoss().eval()(out, batch, C, a)
    assert set(only) == {"loss", "cluster"}
    cc = CenterContrastiveLoss(alpha=2.0).eval()(out, batch, C, a)
    assert cc["loss"].item() == pytest.approx(
        center_loss(out["g"], C, a).item() + 2.0 * cc["contrastive"].item(), rel=1e-6)
    sup = SupervisedLoss(feature_dim=2, num_classes=2)
    terms = sup(out, batch, C, a)
    terms["loss"].backward()
    assert sup.classifier.weight.grad is not None
    with pytest.raises(ValueError, match="needs class labels"):
        sup(out, {"label": torch.tensor([-1, 0, 0, 0])}, C, a)



