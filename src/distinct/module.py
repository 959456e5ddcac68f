"""The LightningModule: runs the network on triplet clouds and optimises the configured loss.

Cluster centroids and assignments are not learnt here: :class:`ReclusterCallback` owns the
memory bank, clusters it each epoch and hands the result over with :meth:`set_clusters`.
"""

from __future__ import annotations

from collections.abc import Callable

import lightning as L
import numpy as np
import torch
from torch import Tensor, nn

from distinct.checkpoint_keys import CHECKPOINT_FORMAT, CHECKPOINT_KEY, SCORING_KEY
from distinct.optim import lightning_optimizers, run_steps

_OUTPUT_NAME = {"anchor": "g", "positive": "g_pos", "negative": "g_neg"}


class NonFiniteLossError(FloatingPointError):
    """The loss became NaN or inf; carries where (epoch, step) it happened."""

    def __init__(self, loss: float, epoch: int, step: int) -> None:
        self.loss, self.epoch, self.step = loss, epoch, step
        super().__init__(f"non-finite loss ({loss}) at epoch {epoch + 1}, step {step}: "
                         "lower optim.lr or check the input data")


class DistinctModule(L.LightningModule):
    """Unsupervised distinctiveness training.

    Args:
        net: :class:`distinct.models.network.DistinctNet`.
        criterion: a loss from :mod:`distinct.losses` (its ``clouds`` says which clouds it needs).
        optimizer: partial optimiser, called with the parameters.
        scheduler: partial LR scheduler, called with the optimiser (stepped every step), or None.
        config: the resolved network/data settings, stored in every checkpoint (key
            ``"distinct"``) so that :class:`distinct.detector.Detector` can rebuild the network.
        separate_passes: run the network once per cloud type (anchor, positive, negative), so
            every BatchNorm normalises each type with its own batch statistics and updates its
            running statistics once per type, as the authors' code (three model calls per
            step); ``False``: one pass over their concatenation (statistics shared by all
            three, the default; quality and speed of both: docs/performance.md and the
            ``triplet_step`` rows of ``benchmarks/bench_train.py``).
    """

    def __init__(
        self,
        net: nn.Module,
        criterion: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., object] | None = None,
        config: dict | None = None,
        separate_passes: bool = False,
    ) -> None:
        super().__init__()
        self.net = net
        self.criterion = criterion
        self.optimizer_factory = optimizer
        self.scheduler_factory = scheduler
        self.config = config or {}
        self.separate_passes = bool(separate_passes)
        self.centroids: Tensor | None = None
        self.assignments: Tensor | None = None
        # the run's d settings (ScoreSettings.to_dict()), stored in every checkpoint so an
        # epoch's or an interrupted run's file scores as the run is configured to
        self.score_settings: dict | None = None

    @property
    def clouds(self) -> tuple[str, ...]:
        return tuple(getattr(self.criterion, "clouds", ("anchor", "positive", "negative")))

    def set_clusters(self, centroids: np.ndarray, assignments: np.ndarray,
                     untargeted: np.ndarray | None = None) -> None:
        """Receive unit centroids (C, M) and per-shape assignments (S,) from the callback;
        the shapes of the (S,) mask ``untargeted`` get no cluster target (assignment -1,
        which the cluster terms of :mod:`distinct.losses` skip)."""
        targets = np.asarray(assignments, dtype=np.int64)
        if untargeted is not None:
            targets = np.where(np.asarray(untargeted, dtype=bool), -1, targets)
        self.centroids = torch.as_tensor(centroids, dtype=torch.float32, device=self.device)
        self.assignments = torch.as_tensor(targets, dtype=torch.long, device=self.device)

    def forward(self, points: Tensor) -> dict[str, Tensor]:
        return self.net(points)

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        if self.centroids is None or self.assignments is None:
            raise RuntimeError("no clusters yet: DistinctModule needs a ReclusterCallback")
        names = self.clouds
        b = batch["anchor"].shape[0]
        if self.separate_passes:  # BatchNorm statistics per cloud type
            gs = [self.net(batch[n])["g"] for n in names]
        else:  # one pass: BatchNorm statistics shared by the cloud types
            gs = self.net(torch.cat([batch[n] for n in names]))["g"].split(b)
        outputs = {_OUTPUT_NAME[n]: g for n, g in zip(names, gs, strict=True)}
        terms = self.criterion(outputs, batch, self.centroids, self.assignments)
        loss = terms["loss"]
        # stop before the optimiser step spreads NaN to the weights; under DDP every rank
        # stops together (a lone failing rank would leave the others waiting in all-reduce)
        finite = bool(torch.isfinite(loss))
        if self._trainer is not None:
            finite = self.trainer.strategy.reduce_boolean_decision(finite, all=True)
        if not finite:
            raise NonFiniteLossError(loss.item(), self.current_epoch, self.global_step)
        for name, value in terms.items():
            self.log(f"train/{name}", value, on_step=False, on_epoch=True, batch_size=b,
                     prog_bar=name == "loss", sync_dist=True)  # DDP: mean over all ranks
        return loss

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint[CHECKPOINT_KEY] = {"format": CHECKPOINT_FORMAT, "config": self.config}
        if self.score_settings is not None:
            checkpoint[CHECKPOINT_KEY][SCORING_KEY] = dict(self.score_settings)

    def configure_optimizers(self) -> dict:
        return lightning_optimizers(self.parameters(), self.optimizer_factory,
                                    self.scheduler_factory, total_steps=run_steps(self))
