"""Supervised reference classifier: LightningModule and checkpoint loading.

Trained with ``python train.py experiment=classifier data=modelnet10``; loaded for the
evaluation suite with :func:`load_classifier`. Checkpoints are read with
``torch.load(weights_only=True)``; the network config is stored in them under
``"distinct_classifier"`` so the network can be rebuilt without the training config.
"""

from __future__ import annotations

from pathlib import Path

import lightning as L
import torch
import torch.nn.functional as F
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import Tensor, nn

from distinct.checkpointing import build_block, load_net_weights, read_checkpoint
from distinct.optim import lightning_optimizers

CLASSIFIER_KEY = "distinct_classifier"
CLASSIFIER_FORMAT = 1


def _plain(node):
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node


class ClassifierModule(L.LightningModule):
    """Cross-entropy training of a point-cloud classifier; validation accuracy per epoch.

    Args:
        net: config of the network (``_target_`` + arguments), built here and stored in
            every checkpoint so :func:`load_classifier` can rebuild it.
        optimizer: config of a partial optimiser (called with the parameters).
        scheduler: config of a partial LR scheduler stepped every step, or None.
        label_smoothing: cross-entropy label smoothing.
    """

    def __init__(self, net: DictConfig | dict, optimizer: DictConfig | dict,
                 scheduler: DictConfig | dict | None = None,
                 label_smoothing: float = 0.0) -> None:
        super().__init__()
        self.config = {"net": _plain(net)}
        self.net: nn.Module = instantiate(self.config["net"])
        self.optimizer_factory = instantiate(optimizer)
        self.scheduler_factory = instantiate(scheduler) if scheduler else None
        self.label_smoothing = float(label_smoothing)

    def forward(self, points: Tensor) -> Tensor:
        return self.net(points)

    def on_train_epoch_start(self) -> None:
        dm = getattr(self.trainer, "datamodule", None)
        if dm is not None and hasattr(dm, "train_set"):
            dm.train_set.set_epoch(self.current_epoch)  # fresh subsets and augmentation

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        logits = self.net(batch["points"])
        loss = F.cross_entropy(logits, batch["label"], label_smoothing=self.label_smoothing)
        acc = (logits.argmax(1) == batch["label"]).float().mean()
        b = len(logits)
        self.log("train/loss", loss, on_step=False, on_epoch=True, batch_size=b, prog_bar=True)
        self.log("train/acc", acc, on_step=False, on_epoch=True, batch_size=b)
        return loss

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        logits = self.net(batch["points"])
        acc = (logits.argmax(1) == batch["label"]).float().mean()
        self.log("val/acc", acc, on_step=False, on_epoch=True, batch_size=len(logits),
                 prog_bar=True)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint[CLASSIFIER_KEY] = {"format": CLASSIFIER_FORMAT, "config": self.config}

    def configure_optimizers(self) -> dict:
        return lightning_optimizers(self.parameters(), self.optimizer_factory,
                                    self.scheduler_factory)


def load_classifier(path: str | Path, device: str | torch.device = "cpu") -> nn.Module:
    """Rebuild the network of a classifier checkpoint, in eval mode on ``device``."""
    checkpoint = read_checkpoint(path, key=CLASSIFIER_KEY, kind="classifier",
                                 hint="train one with `python train.py experiment=classifier`")
    stored = checkpoint[CLASSIFIER_KEY]
    config = stored.get("config") if isinstance(stored, dict) else None
    # registered classifier classes only: a checkpoint cannot name what gets called
    net = build_block((config or {}).get("net") if isinstance(config, dict) else None,
                      "classifier", f"{path}: config.net")
    load_net_weights(net, checkpoint, path)
    return net.to(device).eval()
