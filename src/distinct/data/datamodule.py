"""LightningDataModule: a training collection (triplets) and an optional held-out one."""

from __future__ import annotations

from dataclasses import replace

import lightning as L
from torch.utils.data import DataLoader, DistributedSampler

from distinct.data.augment import Augmentation
from distinct.data.sources import ShapeCollection
from distinct.data.triplets import FixedSampleDataset, TripletDataset
from distinct.data.unit_sphere import scale_axes_to_extent


class ShapeDataModule(L.LightningDataModule):
    """Serves triplets of ``train`` shapes and fixed clouds for the bank and evaluation.

    Args:
        train: the collection the network is trained on (its labels are never used for
            training unless the loss asks for them).
        eval: a held-out collection for metrics (``gt_auroc``), or ``None``.
        num_points: points per training cloud.
        batch_size: anchors per step (each brings a positive and maybe a negative).
        augmentation: applied independently to every cloud.
        num_workers: DataLoader workers (0 on small CPUs: workers compete for the cores).
        seed: sampling seed; the fixed bank clouds use it too.
        scale_axes: scale every shape per axis to its extent
            (:func:`~distinct.data.unit_sphere.scale_axes_to_extent`) before training on it.
        sources: the data config's other keys (``path``, ``root``, ``up_axis``, ...), which its
            ``train`` / ``eval`` entries read; ``train.py`` rejects a key nothing reads.
    """

    def __init__(
        self,
        train: ShapeCollection,
        num_points: int = 1024,
        batch_size: int = 16,
        augmentation: Augmentation | None = None,
        eval: ShapeCollection | None = None,  # noqa: A002 - the config key users type
        num_workers: int = 0,
        seed: int = 0,
        scale_axes: bool = False,
        **sources: object,
    ) -> None:
        super().__init__()
        if not isinstance(scale_axes, bool):
            raise ValueError(f"data.scale_axes must be true or false, got {scale_axes!r}")
        self.scale_axes = scale_axes
        if scale_axes:
            train = replace(train, points=scale_axes_to_extent(train.points))
            eval = eval and replace(eval, points=scale_axes_to_extent(eval.points))
        self.train_collection = train
        self.eval_collection = eval
        self.num_points = int(num_points)
        self.batch_size = int(batch_size)
        self.num_workers = int(num_workers)
        self.seed = int(seed)
        self.augmentation = augmentation or Augmentation()
        self.with_negative = True
        self.train_set = TripletDataset(train, self.num_points, self.augmentation, seed)
        self.bank_set = FixedSampleDataset(train, self.num_points, seed)
        self.eval_set = FixedSampleDataset(eval, self.num_points, seed) if eval else None

    @property
    def num_shapes(self) -> int:
        return len(self.train_collection)

    def train_dataloader(self) -> DataLoader:
        """Shuffled triplets; under DDP each rank gets a disjoint shard of the anchors.

        The order is a pure function of ``(seed, epoch)`` (a :class:`DistributedSampler`,
        one replica without DDP; Lightning calls its ``set_epoch``), so it does not depend on
        the global RNG and a resumed run sees the same batches. Negatives are still drawn
        from the whole collection.
        """
        self.train_set.with_negative = self.with_negative
        trainer = self.trainer
        world, rank = (trainer.world_size, trainer.global_rank) if trainer else (1, 0)
        sampler = DistributedSampler(self.train_set, num_replicas=world, rank=rank,
                                     shuffle=True, seed=self.seed)
        per_rank = len(sampler)
        batch_size = min(self.batch_size, per_rank)
        return DataLoader(
            self.train_set,
            batch_size=batch_size,
            sampler=sampler,
            drop_last=per_rank > batch_size,  # BatchNorm needs > 1 sample
            num_workers=self.num_workers,
            persistent_workers=False,
        )
