"""Training losses: cluster softmax, adapted contrastive, center, supervised.

Each loss is an ``nn.Module`` built from ``conf/loss/*.yaml``. They all share one
call contract so the LightningModule never branches on the loss type::

    terms = criterion(outputs, batch, centroids, assignments)  # dict, terms["loss"] is optimised

``outputs`` holds ``g`` (anchor shape features, (B, M), unit length) and, when the loss lists
them in its ``clouds`` attribute, ``g_pos`` (positive) and ``g_neg`` (negative); the module only
runs the network on the clouds a loss asks for. ``batch["index"]`` are the anchors' shape
indices into ``assignments`` (S,), ``centroids`` is (C, M); a shape assigned -1 has no
cluster target and adds nothing to a cluster term.
"""

from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor, nn


def _targeted_mean(per_shape: Tensor, targets: Tensor) -> Tensor:
    """The mean of ``per_shape`` over the shapes with a target (>= 0); 0 (with a zero
    gradient) for a batch without any. No host sync: the training step's hot path."""
    has = (targets >= 0).to(per_shape.dtype)
    return (per_shape * has).sum() / has.sum().clamp(min=1.0)


def cluster_softmax_loss(
    g: Tensor, centroids: Tensor, targets: Tensor, tau: float = 0.07
) -> Tensor:
    """Mean of ``-log softmax(centroids . g / tau)[target]`` over the batch.

    Args:
        g: (B, M) shape features (dropout already applied by the caller, if any).
        centroids: (C, M) unit-length cluster centroids.
        targets: (B,) long, the current cluster of each shape (-1: none, skipped).
        tau: softmax temperature (0.07 in the paper).
    """
    logits = g @ centroids.t() / tau
    return _targeted_mean(F.cross_entropy(logits, targets.clamp(min=0), reduction="none"),
                          targets)


def contrastive_loss(
    g: Tensor, g_pos: Tensor, g_neg: Tensor, margin: float = 2.0, form: str = "code"
) -> Tensor:
    """Adapted contrastive loss between anchor, positive and negative shape features.

    ``form="code"`` (the authors' TensorFlow code):
    ``mean ||g - g+||^2 + mean max(0, margin - ||g - g-||)^2``.
    ``form="paper"`` (Eq. 6): ``mean(||g - g+|| + max(0, margin - ||g - g-||))``.
    """
    d_pos = (g - g_pos).norm(dim=1)
    d_neg = (g - g_neg).norm(dim=1)
    hinge = (margin - d_neg).clamp(min=0.0)
    if form == "code":
        return (d_pos**2).mean() + (hinge**2).mean()
    if form == "paper":
        return (d_pos + hinge).mean()
    raise ValueError(f"loss.contrastive_form must be 'code' or 'paper', got {form!r}")


def center_loss(g: Tensor, centroids: Tensor, targets: Tensor) -> Tensor:
    """``1/2 ||g_j - c_q||^2`` averaged over the shapes of the batch with a target
    (A-Center-Cont ablation)."""
    per_shape = 0.5 * ((g - centroids[targets.clamp(min=0)]) ** 2).sum(dim=1)
    return _targeted_mean(per_shape, targets)


def _dropout_cluster_term(
    outputs: dict, batch: dict, centroids: Tensor, assignments: Tensor, tau: float,
    dropout: float, training: bool,
) -> Tensor:
    """Cluster softmax on TF-style dropped-out g (rescaled by 1/keep) of the anchors, each
    assigned its current cluster."""
    g = F.dropout(outputs["g"], p=dropout, training=training)
    return cluster_softmax_loss(g, centroids, assignments[batch["index"]], tau)


class JointLoss(nn.Module):
    """L_cluster + alpha * L_contrastive (the full method; ``alpha=0`` is never special-cased).

    The cluster term applies dropout (``dropout`` = 1 - keep probability, 0.2 in the code) to
    ``g`` in training mode, rescaling by 1/keep as TensorFlow does.
    """

    clouds = ("anchor", "positive", "negative")

    def __init__(
        self,
        alpha: float = 3.0,
        tau: float = 0.07,
        dropout: float = 0.2,
        margin: float = 2.0,
        contrastive_form: str = "code",
    ) -> None:
        super().__init__()
        if contrastive_form not in ("code", "paper"):
            raise ValueError(
                f"loss.contrastive_form must be 'code' or 'paper', got {contrastive_form!r}"
            )
        self.alpha, self.tau, self.dropout = alpha, tau, dropout
        self.margin, self.contrastive_form = margin, contrastive_form

    def forward(
        self, outputs: dict, batch: dict, centroids: Tensor, assignments: Tensor
    ) -> dict[str, Tensor]:
        l_cluster = _dropout_cluster_term(outputs, batch, centroids, assignments, self.tau,
                                          self.dropout, self.training)
        l_cont = contrastive_loss(
            outputs["g"], outputs["g_pos"], outputs["g_neg"], self.margin, self.contrastive_form
        )
        return {"loss": l_cluster + self.alpha * l_cont, "cluster": l_cluster,
                "contrastive": l_cont}


class ClusterOnlyLoss(nn.Module):
    """L_cluster alone (the "w/o contrastive" ablation): no negative cloud is needed."""

    clouds = ("anchor",)

    def __init__(self, tau: float = 0.07, dropout: float = 0.2) -> None:
        super().__init__()
        self.tau, self.dropout = tau, dropout

    def forward(
        self, outputs: dict, batch: dict, centroids: Tensor, assignments: Tensor
    ) -> dict[str, Tensor]:
        loss = _dropout_cluster_term(outputs, batch, centroids, assignments, self.tau,
                                     self.dropout, self.training)
        return {"loss": loss, "cluster": loss}


class CenterContrastiveLoss(nn.Module):
    """A-Center-Cont: center loss replaces the cluster softmax, plus alpha * contrastive."""

    clouds = ("anchor", "positive", "negative")

    def __init__(
        self, alpha: float = 3.0, margin: float = 2.0, contrastive_form: str = "code"
    ) -> None:
        super().__init__()
        self.alpha, self.margin, self.contrastive_form = alpha, margin, contrastive_form

    def forward(
        self, outputs: dict, batch: dict, centroids: Tensor, assignments: Tensor
    ) -> dict[str, Tensor]:
        targets = assignments[batch["index"]]
        l_center = center_loss(outputs["g"], centroids, targets)
        l_cont = contrastive_loss(
            outputs["g"], outputs["g_pos"], outputs["g_neg"], self.margin, self.contrastive_form
        )
        return {"loss": l_center + self.alpha * l_cont, "center": l_center, "contrastive": l_cont}


class SupervisedLoss(nn.Module):
    """Weakly-supervised variant: a linear layer on g with cross-entropy on class labels.

    The linear classifier lives here so its parameters join the optimiser with the network.
    """

    clouds = ("anchor",)

    def __init__(self, feature_dim: int = 128, num_classes: int = 40) -> None:
        super().__init__()
        self.classifier = nn.Linear(feature_dim, num_classes)

    def forward(
        self, outputs: dict, batch: dict, centroids: Tensor, assignments: Tensor
    ) -> dict[str, Tensor]:
        labels = batch["label"]
        if bool((labels < 0).any()):
            raise ValueError(
                "loss=supervised needs class labels, but the dataset has shapes without one "
                "(label -1); use a labelled dataset (h5 with 'label', a class-folder mesh "
                "layout, or a synthetic family)"
            )
        logits = self.classifier(outputs["g"])
        loss = F.cross_entropy(logits, labels)
        acc = (logits.argmax(1) == labels).float().mean()
        return {"loss": loss, "ce": loss, "train_acc": acc}
