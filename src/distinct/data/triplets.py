"""Triplet and fixed-sampling datasets over a :class:`ShapeCollection`.

Anchor and positive are two independent random subsets of the same shape's point pool;
the negative is the anchor-style cloud of a random shape whose *current cluster* differs
from the anchor's. Each cloud is augmented independently. Randomness is a pure function of
``(seed, epoch, index)``, so runs are reproducible and resume exactly.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset

from distinct.data.augment import Augmentation
from distinct.data.sources import ShapeCollection


def random_subset(pool_size: int, num_points: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of a random subset of ``num_points`` of ``pool_size`` points.

    Without replacement when the pool is large enough, otherwise all points plus a random
    top-up (so a cloud is never shorter than ``num_points``).
    """
    if num_points <= pool_size:
        return rng.permutation(pool_size)[:num_points]
    extra = rng.integers(0, pool_size, num_points - pool_size)
    return np.concatenate([rng.permutation(pool_size), extra])


class NegativeSampler:
    """Draw, for a shape, a random shape from a different cluster in O(1) with O(S) memory."""

    def __init__(self, assignments: np.ndarray) -> None:
        self.update(assignments)

    def update(self, assignments: np.ndarray) -> None:
        a = np.asarray(assignments, dtype=np.int64)
        self.assignments = a
        self.order = np.argsort(a, kind="stable")  # shapes sorted by cluster
        num_clusters = int(a.max()) + 1 if len(a) else 0
        counts = np.bincount(a, minlength=num_clusters)
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.counts = counts

    def sample(self, index: int, rng: np.random.Generator) -> int:
        """A shape of another cluster; any other shape if all share one cluster."""
        n = len(self.assignments)
        c = self.assignments[index]
        start, size = self.starts[c], self.counts[c]
        if size == n:  # degenerate clustering: fall back to any other shape
            j = int(rng.integers(0, n - 1))
            return j + (j >= index)
        r = int(rng.integers(0, n - size))
        pos = r if r < start else r + size  # skip the anchor's own cluster block
        return int(self.order[pos])


class TripletDataset(Dataset):
    """Per shape index: anchor, positive (same shape, other points), negative (other cluster)."""

    def __init__(
        self,
        collection: ShapeCollection,
        num_points: int,
        augmentation: Augmentation,
        seed: int = 0,
        with_negative: bool = True,
    ) -> None:
        self.collection = collection
        self.num_points = int(num_points)
        self.augmentation = augmentation
        self.seed = int(seed)
        self.with_negative = with_negative
        self.epoch = 0
        # until the first clustering every shape is its own cluster
        self.negatives = NegativeSampler(np.arange(len(collection)))

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def set_assignments(self, assignments: np.ndarray) -> None:
        if len(assignments) != len(self.collection):
            raise ValueError(f"{len(assignments)} assignments for {len(self.collection)} shapes")
        self.negatives.update(assignments)

    def __len__(self) -> int:
        return len(self.collection)

    def _cloud(self, shape: int, rng: np.random.Generator) -> torch.Tensor:
        pool = self.collection.points[shape]
        pts = pool[random_subset(len(pool), self.num_points, rng)]
        return torch.from_numpy(self.augmentation(pts, rng))

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        rng = np.random.default_rng((self.seed, self.epoch, index))
        labels = self.collection.labels
        item = {
            "index": torch.tensor(index),
            "label": torch.tensor(int(labels[index]) if labels is not None else -1),
            "anchor": self._cloud(index, rng),
            "positive": self._cloud(index, rng),
        }
        if self.with_negative:
            neg = self.negatives.sample(index, rng)
            item["negative"] = self._cloud(neg, rng)
            item["neg_index"] = torch.tensor(neg)
        return item


class FixedSampleDataset(Dataset):
    """One fixed random subset per shape, no augmentation: bank refresh and evaluation."""

    def __init__(self, collection: ShapeCollection, num_points: int, seed: int = 0) -> None:
        self.collection = collection
        self.num_points = int(num_points)
        self.seed = int(seed)

    def __len__(self) -> int:
        return len(self.collection)

    def indices(self, index: int) -> np.ndarray:
        rng = np.random.default_rng((self.seed, 7919, index))
        return random_subset(self.collection.pool_size, self.num_points, rng)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        idx = self.indices(index)
        return {"index": torch.tensor(index),
                "points": torch.from_numpy(self.collection.points[index][idx])}

    def points(self, shapes: np.ndarray) -> np.ndarray:
        """(len(shapes), N, 3) the fixed clouds of the given shape indices."""
        return np.stack([self.collection.points[i][self.indices(i)] for i in shapes])

    def all_points(self) -> np.ndarray:
        """(S, N, 3) every shape's fixed cloud."""
        return self.points(np.arange(len(self)))

    def all_masks(self) -> np.ndarray | None:
        """(S, N) ground-truth masks of the fixed clouds, if the collection has them."""
        m = self.collection.gt_mask
        if m is None:
            return None
        return np.stack([m[i][self.indices(i)] for i in range(len(self))])
