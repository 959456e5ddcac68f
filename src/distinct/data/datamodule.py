"""LightningDataModule: a training collection (triplets) and an optional held-out one."""

from __future__ import annotations

from dataclasses import replace

import lightning as L
from torch.utils.data import DataLoader, DistributedSampler

from distinct.data.augment import Augmentation
from distinct.data.sources import ShapeCollection
from distinct.data.triplets import FixedSampleDataset, TripletDataset
from distinct.data.unit_sphere import check_frame, to_frame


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
        frame: the frame the network sees the shapes in (:data:`~distinct.data.unit_sphere.FRAMES`:
            ``unit_sphere`` as loaded, or ``box``, each axis scaled to the shape's extent).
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
        frame: str = "unit_sphere",
        **sources: object,
    ) -> None:
        super().__init__()
        self.frame = check_frame(frame)
        if frame != "unit_sphere":
            train = replace(train, points=to_frame(train.points, frame))
            eval = eval and replace(eval, points=to_frame(eval.points, frame))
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
