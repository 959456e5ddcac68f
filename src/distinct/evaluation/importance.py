"""Per-point importance providers: one interface for our detector and every baseline.

A provider maps clouds ``points (B, N, 3)`` (and, for supervised ones, their ``labels``) to
a non-negative, finite importance ``(B, N)``; higher means "keep this point". Each one is a
config option ``importance=<name>`` (``conf/importance/<name>.yaml``).

Flags read by the evaluation tasks:
    ``supervised``: it needs the class labels of the clouds it scores (marked in tables).
    ``uses_classifier``: it reads the reference classifier (circular in the downsampling test).
    ``seeded``: the result depends on ``seed`` (recomputed per seed).
    ``circular``: its positive points alone reproduce the classifier's output (critical
    points: the max-pooled global feature is unchanged), so keeping all of them is circular.
    ``rule``: how the downsampling test keeps n points (``proportional`` or ``top``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from distinct.classifier import load_classifier
from distinct.data.sources import resolve_path
from distinct.detector import Detector
from distinct.evaluation.baselines import population_rarity, surface_variation
from distinct.ops import farthest_point_sample, weighted_farthest_point_sample


class ImportanceProvider:
    """Base class: ``provider(points, labels=None, seed=0) -> (B, N)`` importance."""

    name = "importance"
    supervised = False
    uses_classifier = False
    seeded = False
    circular = False
    rule = "proportional"

    def __call__(self, points: np.ndarray, labels: np.ndarray | None = None,
                 seed: int = 0) -> np.ndarray:
        points = np.asarray(points, dtype=np.float32)
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"{self.name}: points must be (B, N, 3), got {points.shape}")
        if self.supervised and labels is None:
            raise ValueError(f"{self.name}: this provider is supervised and needs labels")
        out = np.asarray(self.score(points, labels, seed), dtype=np.float64)
        if out.shape != points.shape[:2] or not np.isfinite(out).all() or (out < 0).any():
            raise RuntimeError(f"{self.name}: importance must be finite, >= 0 and of shape "
                               f"{points.shape[:2]}; got shape {out.shape}, min {out.min()}")
        return out

    def score(self, points: np.ndarray, labels: np.ndarray | None, seed: int) -> np.ndarray:
        raise NotImplementedError

    def label(self) -> str:
        """Row name in tables, with the supervision marks."""
        marks = [m for m, on in (("supervised", self.supervised),
                                 ("reads the classifier", self.uses_classifier)) if on]
        return self.name + (f" [{', '.join(marks)}]" if marks else "")


class DistinctImportance(ImportanceProvider):
    """Our detector: d of a ``train.py`` checkpoint, scored by
    :class:`~distinct.detector.Detector` with the checkpoint's settings
    (:class:`~distinct.scoring.ScoreSettings`); ``d_rule``, ``reduce``, ``passes`` and
    ``smooth_k`` override them when not ``None`` (``d_rule``: ``rule`` names the downsampling
    selection here).
    """

    def __init__(self, ckpt: str | Path, name: str = "distinct", reduce: str | None = None,
                 batch_size: int = 16, device: str = "cpu", passes: int | None = None,
                 smooth_k: int | None = None, d_rule: str | None = None) -> None:
        self.name = name
        self.batch_size = int(batch_size)
        self.detector = Detector.from_checkpoint(resolve_path(ckpt), device=device)
        self.settings = self.detector.scorer.resolve(rule=d_rule, reduce=reduce,
                                                     passes=passes, smooth_k=smooth_k)
        self.d_rule = self.settings.rule

    def score(self, points, labels, seed):
        return self.detector.predict_batch(points, batch_size=self.batch_size, seed=seed,
                                           **self.settings.to_dict())["d"]


class CurvatureImportance(ImportanceProvider):
    """PCA surface variation of the k nearest neighbours (Pauly et al. 2002)."""

    def __init__(self, k: int = 16, name: str = "curvature") -> None:
        self.k = int(k)
        self.name = name

    def score(self, points, labels, seed):
        return np.maximum(surface_variation(points, self.k), 0.0)  # eigenvalue round-off


class RarityImportance(ImportanceProvider):
    """Population rarity (:func:`~distinct.evaluation.baselines.population_rarity`): the mean
    distance of a point to the nearest point of each ``reference`` shape. Training-free and
    unsupervised, meaningful on aligned collections only (ModelNet, the synthetic sets).

    Args:
        reference: a shape collection (``.points`` (R, P, 3)) or an (R, P, 3) array, e.g. the
            training shapes; at most ``max_reference`` of them, evenly spaced, are used.
    """

    def __init__(self, reference, name: str = "rarity", max_reference: int | None = 200) -> None:
        pts = np.asarray(getattr(reference, "points", reference), dtype=np.float32)
        if pts.ndim != 3 or pts.shape[-1] != 3 or not len(pts):
            raise ValueError(f"{name}: reference must hold (R, P, 3) clouds, got {pts.shape}")
        if max_reference and len(pts) > int(max_reference):
            pts = pts[np.linspace(0, len(pts) - 1, int(max_reference)).round().astype(int)]
        self.name, self.reference = name, pts

    def score(self, points, labels, seed):
        return population_rarity(points, self.reference, workers=-1)


class RandomImportance(ImportanceProvider):
    """Uniform random importance: proportional sampling of it is close to uniform sampling."""

    seeded = True

    def __init__(self, name: str = "random") -> None:
        self.name = name

    def score(self, points, labels, seed):
        return np.random.default_rng((seed, 104729)).random(points.shape[:2])


class FPSImportance(ImportanceProvider):
    """Farthest-point-sampling order: the first n FPS points are the n most important.

    Importance is ``(N - rank) / N`` for the first ``max_points`` FPS points and 0 for the
    rest; with ``rule: top`` the downsampling test keeps exactly the first n points of the
    FPS sequence (the coverage reference). The start point is random per seed.
    """

    seeded = True
    rule = "top"

    def __init__(self, name: str = "fps", max_points: int | None = None) -> None:
        self.name = name
        self.max_points = max_points

    def score(self, points, labels, seed):
        b, n, _ = points.shape
        m = n if self.max_points is None else min(int(self.max_points), n)
        gen = torch.Generator().manual_seed(int(seed))
        xyz = torch.from_numpy(points)
        # a random start: rotate each cloud's index order, run FPS from its point 0
        shift = torch.randint(0, n, (b,), generator=gen)
        perm = (torch.arange(n)[None] + shift[:, None]) % n
        rolled = torch.gather(xyz, 1, perm[..., None].expand(-1, -1, 3))
        order = torch.gather(perm, 1, farthest_point_sample(rolled, m, start="first"))
        importance = torch.zeros(b, n, dtype=torch.float64)
        importance.scatter_(1, order, ((n - torch.arange(m)).double() / n).expand(b, m))
        return importance.numpy()


class DistinctFPSImportance(DistinctImportance):
    """Coverage plus distinctiveness: the order of farthest point sampling weighted by
    ``1 + strength * d`` (:func:`~distinct.ops.weighted_farthest_point_sample`), d of a
    checkpoint as in :class:`DistinctImportance`. With ``rule: top`` the downsampling test
    keeps its first n points: ``strength = 0`` is plain FPS (random start per seed), a
    larger strength moves samples toward distinctive regions while keeping the cover.
    """

    seeded = True
    rule = "top"

    def __init__(self, ckpt: str | Path, name: str = "distinct_fps", strength: float = 1.0,
                 max_points: int | None = None, **kwargs) -> None:
        super().__init__(ckpt, name=name, **kwargs)
        if float(strength) < 0:
            raise ValueError(f"importance {name}: strength must be >= 0, got {strength}")
        self.strength, self.max_points = float(strength), max_points
        self._d_cache: tuple[bytes, np.ndarray] | None = None

    def score(self, points, labels, seed):
        # d does not depend on the seed: computed once per set of clouds
        key = hashlib.blake2b(np.ascontiguousarray(points).tobytes(), digest_size=16).digest()
        if self._d_cache is None or self._d_cache[0] != key:
            self._d_cache = (key, np.asarray(super().score(points, labels, seed)))
        d = self._d_cache[1]
        b, n, _ = points.shape
        m = n if self.max_points is None else min(int(self.max_points), n)
        gen = torch.Generator().manual_seed(int(seed))
        first = torch.randint(0, n, (b,), generator=gen)
        weights = 1.0 + self.strength * torch.from_numpy(d).float()
        order = weighted_farthest_point_sample(torch.from_numpy(points).float(), weights, m,
                                               first)
        importance = torch.zeros(b, n, dtype=torch.float64)
        importance.scatter_(1, order, ((n - torch.arange(m)).double() / n).expand(b, m))
        return importance.numpy()


class _ClassifierProvider(ImportanceProvider):
    uses_classifier = True

    def __init__(self, classifier: str | Path, name: str, batch_size: int = 32,
                 device: str = "cpu") -> None:
        if classifier in (None, ""):
            raise ValueError(f"importance {name}: needs the reference classifier: set "
                             "classifier.ckpt=<outputs/.../last.ckpt> (train it with "
                             "`python train.py experiment=classifier data=modelnet10`)")
        self.name = name
        self.batch_size = int(batch_size)
        self.device = torch.device(device)
        self.net = load_classifier(resolve_path(classifier), self.device)

    def _batches(self, points, labels):
        for s in range(0, len(points), self.batch_size):
            pts = torch.from_numpy(points[s:s + self.batch_size]).to(self.device)
            lab = None if labels is None else torch.as_tensor(
                np.asarray(labels[s:s + self.batch_size]), device=self.device)
            yield pts, lab


class CriticalImportance(_ClassifierProvider):
    """PointNet critical points: how many max-pool channels each point wins (Qi et al. 2017)."""

    circular = True

    def __init__(self, classifier: str | Path, name: str = "critical", batch_size: int = 32,
                 device: str = "cpu") -> None:
        super().__init__(classifier, name, batch_size, device)

    def score(self, points, labels, seed):
        return np.concatenate([self.net.critical_counts(p).cpu().numpy()
                               for p, _ in self._batches(points, None)])


class SaliencyImportance(_ClassifierProvider):
    """Point-cloud saliency maps (Zheng et al., ICCV 2019), from the true class labels.

    Moving point i towards the cloud centre c (the median) changes the loss by
    ``dL/dr_i`` (r_i = |x_i - c|); its saliency is ``s_i = -dL/dr_i * r_i ** (1 + alpha)``
    (high: dropping the point, i.e. moving it to the centre, raises the loss). Negative
    saliency (moving the point in lowers the loss) is clipped to 0.
    """

    supervised = True

    def __init__(self, classifier: str | Path, name: str = "saliency", alpha: float = 1.0,
                 batch_size: int = 32, device: str = "cpu") -> None:
        super().__init__(classifier, name, batch_size, device)
        self.alpha = float(alpha)

    def score(self, points, labels, seed):
        out = []
        for pts, lab in self._batches(points, labels):
            pts = pts.clone().requires_grad_(True)
            loss = F.cross_entropy(self.net(pts), lab.long(), reduction="sum")
            (grad,) = torch.autograd.grad(loss, pts)
            offset = pts.detach() - pts.detach().median(dim=1, keepdim=True).values
            r = offset.norm(dim=-1)
            dl_dr = (grad * offset).sum(-1) / r.clamp_min(1e-12)
            out.append((-dl_dr * r ** (1 + self.alpha)).clamp_min(0).cpu().numpy())
        return np.concatenate(out)

