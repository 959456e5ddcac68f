"""Plain labelled clouds for supervised classification (the reference classifier).

Unlike :class:`distinct.data.datamodule.ShapeDataModule` (triplets, memory bank), this serves
one augmented random subset per shape and label for training, and the full, unaugmented
held-out clouds for validation.
"""

from __future__ import annotations

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from distinct.data.augment import Augmentation
from distinct.data.sources import ShapeCollection
from distinct.data.triplets import random_subset


def _require_labels(collection: ShapeCollection, what: str) -> None:
    if not collection.has_labels:
        raise ValueError(f"data.{what}: the classifier needs a class label for every shape "
                         f"({len(collection)} shapes, labels: {collection.labels is not None})")


class LabelledCloudDataset(Dataset):
    """Per shape: a cloud of ``num_points`` (augmented when ``augmentation``) and its label.

    Randomness is a pure function of ``(seed, epoch, index)``; ``num_points=None`` serves
    the whole point pool in stored order (evaluation on full clouds).
    """

    def __init__(self, collection: ShapeCollection, num_points: int | None = None,
                 augmentation: Augmentation | None = None, seed: int = 0) -> None:
        self.collection = collection
        self.num_points = None if num_points is None else int(num_points)
        self.augmentation = augmentation
        self.seed = int(seed)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.collection)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        pts = self.collection.points[index]
        rng = np.random.default_rng((self.seed, self.epoch, index))
        if self.num_points is not None:
            pts = pts[random_subset(len(pts), self.num_points, rng)]
        if self.augmentation is not None:
            pts = self.augmentation(pts, rng)
        return {"points": torch.from_numpy(np.ascontiguousarray(pts, dtype=np.float32)),
                "label": torch.tensor(int(self.collection.labels[index]))}


class LabelledDataModule(L.LightningDataModule):
    """Training clouds with labels, plus the held-out set (full clouds) for validation.

    Takes the same arguments as ``ShapeDataModule`` so any ``data=...`` config works with
    ``experiment=classifier``; extra keys (``num_clusters``...) are ignored.
    """

    def __init__(
        self,
        train: ShapeCollection,
        num_points: int = 2048,
        batch_size: int = 32,
        augmentation: Augmentation | None = None,
        eval: ShapeCollection | None = None,  # noqa: A002 - the config key users type
        num_workers: int = 0,
        seed: int = 0,
        eval_batch_size: int = 64,
        **_: object,
    ) -> None:
        super().__init__()
        _require_labels(train, "train")
        if eval is not None:
            _require_labels(eval, "eval")
        self.train_collection = train
        self.eval_collection = eval
        self.num_points = int(num_points)
        self.batch_size = int(batch_size)
        self.eval_batch_size = int(eval_batch_size)
        self.num_workers = int(num_workers)
        self.train_set = LabelledCloudDataset(train, self.num_points, augmentation, seed)
        self.eval_set = LabelledCloudDataset(eval) if eval is not None else None

    def train_dataloader(self) -> DataLoader:
        self.train_set.set_epoch(self.trainer.current_epoch if self.trainer else 0)
        return DataLoader(self.train_set, batch_size=min(self.batch_size, len(self.train_set)),
                          shuffle=True, drop_last=len(self.train_set) > self.batch_size,
                          num_workers=self.num_workers)

    def val_dataloader(self) -> DataLoader | list:
        if self.eval_set is None:
            return []
        return DataLoader(self.eval_set, batch_size=self.eval_batch_size,
                          num_workers=self.num_workers)
