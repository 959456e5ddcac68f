"""The one scoring path: a network, its final clustering and a rule -> per-point d.

Every tool that reports a d (the training report, :class:`~distinct.detector.Detector` and
``predict.py``, the ``distinct`` importance provider of ``evaluate.py``, the applications and
the TensorBoard renders) calls :meth:`Scorer.score`, so one checkpoint gives one d:

1. ``passes`` views of each shape are fed to the network: view ``t`` is rotated by
   ``2 pi t / passes`` about ``up_axis`` and, when the shape's pool holds more points than
   ``view_points``, is a fresh random subset of it;
2. each view's raw score (the channel reduction ``reduce`` of the refined features) is
   carried back to the scored points (3-NN inverse-distance interpolation) and the views are
   averaged (``raw_network``); ``g`` is the renormalised mean of the views' shape features;
3. ``rule="geometric_contrast"`` replaces the raw score by
   :func:`~distinct.distinctiveness.geometric_contrast` against the clustered training clouds
   of the checkpoint, each shape in the cluster whose centroid is nearest its ``g``;
4. the raw score is averaged over each point's ``smooth_k`` nearest neighbours (``raw``) and
   min-max normalised per shape (``d``, :func:`normalize_d`).

:meth:`Scorer.score_shape` scores one shape as several clouds (the samplings of a mesh, the
covers of a large point cloud), merges their raw scores onto the shape's points and mesh
vertices and normalises once; :func:`merged_d` merges the clouds of a scene. d is min-max
normalised nowhere else.

``passes=1, smooth_k=1, view_points=None`` with the ``network`` rule is the paper's single
pass.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch
from scipy.special import softmax
from torch import Tensor

from distinct.distinctiveness import (
    D_RULES,
    RULES,
    geometric_contrast,
    nearest_centroid,
    predict_distinctiveness,
    raw_distinctiveness,
    smooth_scores,
    unit_rows,
    view_rotation,
)
from distinct.ops import three_nn_interpolate
from distinct.projection import project_to_vertices

PRECISIONS = ("fp32", "bf16")


def normalize_d(raw: Tensor | np.ndarray) -> Tensor | np.ndarray:
    """d from raw scores: min-max normalise each shape's scores (last axis) to [0, 1]
    (constant -> 0). The one normalisation of d."""
    if isinstance(raw, np.ndarray):
        lo, hi = raw.min(axis=-1, keepdims=True), raw.max(axis=-1, keepdims=True)
        return np.where(hi - lo > 0, (raw - lo) / np.where(hi - lo > 0, hi - lo, 1), 0.0)
    lo, hi = raw.amin(dim=-1, keepdim=True), raw.amax(dim=-1, keepdim=True)
    span = hi - lo
    return torch.where(span > 0, (raw - lo) / span.clamp(min=1e-12), torch.zeros_like(raw))


def mean_over_clouds(values: Sequence[np.ndarray], index: Sequence[np.ndarray],
                     size: int) -> tuple[np.ndarray, np.ndarray]:
    """Per point of a shape (or scene) of ``size`` points: the mean of ``values[k]`` over the
    clouds ``k`` whose ``index[k]`` holds it, and how many clouds do (0 where none: value 0)."""
    flat = np.concatenate([np.asarray(i).reshape(-1) for i in index])
    weights = np.concatenate([np.asarray(v, np.float64).reshape(-1) for v in values])
    count = np.bincount(flat, minlength=size)
    total = np.bincount(flat, weights=weights, minlength=size)
    return total / np.maximum(count, 1), count


def merged_d(values: Sequence[np.ndarray], index: Sequence[np.ndarray], size: int,
             normalize: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """d of a shape or scene from clouds that cover parts of it (:func:`mean_over_clouds`):
    the merged raw scores normalised once (``normalize``) or, for scores that are already d
    of each cloud, their mean. Returns ``(d, count)``."""
    merged, count = mean_over_clouds(values, index, size)
    return (normalize_d(merged) if normalize else merged).astype(np.float32), count


@dataclass(frozen=True)
class ScoreSettings:
    """How d is computed from a network (see the module docstring).

    Attributes:
        rule: ``network`` (the refined features' read-out) or ``geometric_contrast``.
        reduce: channel reduction of the network read-out (max | top3 | l2 | mean |
            contrast).
        passes: views averaged (rotations about ``up_axis``, fresh subsets of the pool).
        smooth_k: neighbours each point's raw score is averaged over (1: none).
        view_points: points per view fed to the network; ``None``: every point of the pool.
        up_axis: the rotation axis of the views (the training augmentation's).
        temperature: ``reduce=contrast`` only: 0 scores each shape toward its nearest
            centroid; > 0 toward every cluster, weighted by the cluster softmax of its g at
            this temperature (the training loss's is 0.07), so a shape between two clusters
            gets a blend instead of a map that flips with the sampling.
    """

    rule: str = "network"
    reduce: str = "max"
    passes: int = 1
    smooth_k: int = 1
    view_points: int | None = None
    up_axis: int = 2
    temperature: float = 0.0

    def __post_init__(self) -> None:
        if self.rule not in D_RULES:
            raise ValueError(f"rule={self.rule!r}: choose one of {', '.join(D_RULES)}")
        if self.reduce not in RULES:
            raise ValueError(f"reduce={self.reduce!r}: choose one of {', '.join(RULES)}")
        if int(self.passes) < 1:
            raise ValueError(f"passes={self.passes}: must be >= 1")
        if int(self.smooth_k) < 1:
            raise ValueError(f"smooth_k={self.smooth_k}: must be >= 1")
        if self.view_points is not None and int(self.view_points) < 1:
            raise ValueError(f"view_points={self.view_points}: must be >= 1 or null")
        if self.up_axis not in (0, 1, 2):
            raise ValueError(f"up_axis={self.up_axis}: must be 0, 1 or 2")
        if not float(self.temperature) >= 0:
            raise ValueError(f"temperature={self.temperature}: must be >= 0")

    def to_dict(self) -> dict:
        """Plain-type settings, as stored in a checkpoint."""
        return asdict(self)

    @classmethod
    def from_dict(cls, stored: dict | None) -> ScoreSettings:
        """Settings from a checkpoint's (or config's) dict; unknown keys are ignored."""
        stored = dict(stored or {})
        known = {k: stored[k] for k in cls.__dataclass_fields__ if stored.get(k) is not None}
        for key in ("passes", "smooth_k", "up_axis"):
            if key in known:
                known[key] = int(known[key])
        if "view_points" in known:
            known["view_points"] = int(known["view_points"])
        if "temperature" in known:
            known["temperature"] = float(known["temperature"])
        return cls(**known)


@dataclass
class Clustering:
    """The final clustering of a run: what the cluster-aware rules need.

    Attributes:
        centroids: (C, M) unit centroids; a new shape belongs to the nearest one.
        assignments: (S,) cluster of every training shape (``None`` when not stored).
        reference_points: (R, P, 3) the training clouds the geometric contrast compares
            with (``None``: the rule is unavailable).
        reference_clusters: (R,) their clusters.
    """

    centroids: np.ndarray
    assignments: np.ndarray | None = None
    reference_points: np.ndarray | None = None
    reference_clusters: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def has_reference(self) -> bool:
        return self.reference_points is not None and self.reference_clusters is not None


class Scorer:
    """A network in eval mode, its final clustering and the settings that turn it into d.

    Args:
        net: the :class:`~distinct.models.network.DistinctNet`.
        settings: the default :class:`ScoreSettings` (overridable per call).
        clustering: the final :class:`Clustering` (needed by ``geometric_contrast`` and by
            ``reduce="contrast"``).
        device: where the network runs.
        precision: ``fp32`` (no autocast context, so a caller's own applies) or ``bf16``
            (bfloat16 autocast).
        batch_size: clouds per forward.
    """

    def __init__(self, net: torch.nn.Module, settings: ScoreSettings | None = None,
                 clustering: Clustering | None = None, device: str | torch.device = "cpu",
                 precision: str = "fp32", batch_size: int = 32) -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision={precision!r}: choose one of {', '.join(PRECISIONS)}")
        self.net = net
        self.settings = settings or ScoreSettings()
        self.clustering = clustering
        self.device = torch.device(device)
        self.precision = precision
        self.batch_size = int(batch_size)
        self.check(self.settings)

    def resolve(self, **overrides) -> ScoreSettings:
        """The default settings with the non-``None`` ``overrides`` applied and checked."""
        chosen = {k: v for k, v in overrides.items() if v is not None}
        settings = replace(self.settings, **chosen) if chosen else self.settings
        self.check(settings)
        return settings

    def check(self, settings: ScoreSettings) -> None:
        """Raise ValueError unless ``settings`` can be used with this clustering."""
        if settings.rule == "geometric_contrast" and (
                self.clustering is None or not self.clustering.has_reference):
            raise ValueError("rule=geometric_contrast needs a checkpoint that carries the "
                             "clustered training clouds (train.py stores them when the final "
                             "clustering has >= 2 populated clusters): use rule=network")
        if settings.reduce == "contrast" and self.clustering is None:
            raise ValueError("reduce=contrast needs the cluster centroids of the checkpoint")

    def _forward(self, clouds: np.ndarray, reduce: str, keep_refined: bool,
                 per_cluster: bool = False) -> dict:
        low = self.precision == "bf16"
        centroids = None if self.clustering is None else self.clustering.centroids
        with torch.autocast(self.device.type, dtype=torch.bfloat16) if low else nullcontext():
            return predict_distinctiveness(self.net, clouds, reduce=reduce,
                                           batch_size=self.batch_size, device=self.device,
                                           centroids=centroids, keep_refined=keep_refined,
                                           per_cluster=per_cluster)

    @torch.no_grad()
    def score(self, points: np.ndarray, pools: np.ndarray | None = None, seed: int = 0,
              clusters: np.ndarray | None = None, exclude: np.ndarray | None = None,
              keep_refined: bool = False, groups: np.ndarray | None = None,
              all_rules: bool = False, **overrides) -> dict[str, np.ndarray]:
        """d of (S, N, 3) clouds in the training frame.

        Args:
            points: the points to score.
            pools: (S, P, 3) the points the views are drawn from (default: ``points``).
            seed: seed of the views' subsets.
            clusters: (S,) the shapes' clusters (default: the centroid nearest each shape's
                g, the mean over its views); the geometric contrast and ``reduce=contrast``
                score toward them.
            exclude: (S,) index into the reference of each shape's own copy (left out of
                the contrast), or -1 / ``None``.
            keep_refined: also return ``refined`` (S, N, M), the refined features of the
                points themselves (unrotated).
            groups: (S,) clouds with the same id are one shape (e.g. several samplings of a
                mesh): they share the cluster of their mean g.
            all_rules: also the geometric contrast's d when the settings' rule is the
                network's (from the same views).
            overrides: :class:`ScoreSettings` fields for this call.

        Returns:
            ``d`` (S, N) in [0, 1], ``raw`` (S, N), ``g`` (S, M), ``raw_network`` (S, N) the
            network read-out before smoothing, ``d_<rule>`` of the settings' rule, of the
            network rule and (``all_rules``) of the geometric contrast,
            ``spatial_weights`` (S, N) with attention, ``clusters`` (S,) when the clustering
            is known, ``refined`` on request.
        """
        settings = self.resolve(**overrides)
        points = np.asarray(points, dtype=np.float32)
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (S, N, 3), got {points.shape}")
        source = points if pools is None else np.asarray(pools, dtype=np.float32)
        if source.ndim != 3 or source.shape[0] != points.shape[0] or source.shape[-1] != 3:
            raise ValueError(f"pools must be (S, P, 3) with S = {points.shape[0]}, got "
                             f"{source.shape}")
        view_points = min(int(settings.view_points or source.shape[1]), source.shape[1])
        # reduce=contrast: the score toward every cluster, so that each shape is scored toward
        # one cluster over all its views (a per-view choice flips near a cluster boundary)
        per_cluster = settings.reduce == "contrast" and self.clustering is not None
        rng = np.random.default_rng(seed)
        channel_sum = 0.0
        g_sum = 0.0
        has_spatial = False
        result: dict[str, np.ndarray] = {}
        for t in range(settings.passes):
            if view_points < source.shape[1]:
                idx = np.argsort(rng.random(source.shape[:2]), axis=1)[:, :view_points]
                view = np.take_along_axis(source, idx[..., None], axis=1)
            else:
                view = source
            rot = view_rotation(t, settings.passes, settings.up_axis).astype(np.float32)
            refine = keep_refined and t == 0 and view is points
            out = self._forward(view @ rot.T if t else view, settings.reduce, refine,
                                per_cluster)
            # channels: raw, [spatial weights], [score toward each cluster]
            has_spatial = "spatial_weights" in out
            channels = np.concatenate(
                [out["raw"][..., None]]
                + ([out["spatial_weights"][..., None]] if "spatial_weights" in out else [])
                + ([out["raw_per_cluster"]] if per_cluster else []), axis=-1)
            if view is not points:  # carry the view's scores to the scored points
                channels = three_nn_interpolate(torch.from_numpy(view),
                                                torch.from_numpy(channels),
                                                torch.from_numpy(points)).numpy()
            channel_sum = channel_sum + channels.astype(np.float64)
            g_sum = g_sum + out["g"].astype(np.float64)
            if refine:
                result["refined"] = out["refined"]
        if keep_refined and "refined" not in result:  # the views were subsets of a pool
            result["refined"] = self._forward(points, settings.reduce, True)["refined"]
        channels = channel_sum / settings.passes
        if groups is not None:  # one shape feature per group
            _, inverse = np.unique(np.asarray(groups).reshape(-1), return_inverse=True)
            per_group = np.zeros((inverse.max() + 1, g_sum.shape[-1]))
            np.add.at(per_group, inverse, g_sum)
            g_sum = per_group[inverse]
        g = unit_rows(g_sum)
        result["g"] = g
        if has_spatial:
            result["spatial_weights"] = channels[..., 1].astype(np.float32)
        if clusters is None and self.clustering is not None:
            clusters = nearest_centroid(g, self.clustering.centroids)
        if clusters is not None:
            result["clusters"] = np.asarray(clusters, dtype=np.int64)
        if per_cluster:
            toward = channels[..., channels.shape[-1] - len(self.clustering.centroids):]
            if settings.temperature > 0:
                weights = softmax(g @ self.clustering.centroids.T / settings.temperature,
                                  axis=1)
                raw_network = np.einsum("snc,sc->sn", toward, weights).astype(np.float32)
            else:
                raw_network = np.take_along_axis(toward, result["clusters"][:, None, None],
                                                 axis=-1)[..., 0].astype(np.float32)
        else:
            raw_network = channels[..., 0].astype(np.float32)
        result["raw_network"] = raw_network
        # the settings' rule, and the other rules that need no further network pass
        rules = [settings.rule] + [r for r in D_RULES if r != settings.rule and (
            r == "network" or (all_rules and self.clustering is not None
                               and self.clustering.has_reference))]
        for rule in rules:
            if rule == "geometric_contrast":
                c = self.clustering
                raw = geometric_contrast(points, result["clusters"], c.reference_points,
                                         c.reference_clusters, exclude)
            else:
                raw = raw_network
            raw = smooth_scores(points, raw, settings.smooth_k).astype(np.float32)
            result[f"d_{rule}"] = normalize_d(raw).astype(np.float32)
            if rule == settings.rule:
                result.update(raw=raw, d=result[f"d_{rule}"])
        return result

    @torch.no_grad()
    def score_shape(self, clouds: np.ndarray, seed: int = 0, cover: np.ndarray | None = None,
                    size: int | None = None, vertices: np.ndarray | None = None,
                    samples: Sequence[np.ndarray] | None = None, neighbors: int = 8,
                    radii: Sequence[float | None] | None = None,
                    **overrides) -> dict[str, np.ndarray]:
        """d of one shape scored as the (K, N, 3) ``clouds`` (training frame), which share its
        cluster (:meth:`score` with one group).

        ``cover`` (K, N): each cloud point's index into the shape's ``size`` points (a point
        cloud covered by random subsets); a point's raw score is its mean over the clouds
        holding it. Without ``cover`` the shape's points are the clouds' points, concatenated.
        ``vertices`` (V, 3) with ``samples`` (the clouds in the vertices' frame): each vertex
        gets the mean over clouds of the raw score of the ``neighbors`` samples nearest it, or
        of those within ``radii[k]`` (:func:`~distinct.projection.project_to_vertices`).

        Returns ``raw``, ``d`` (P,), ``g`` (M,) (the clouds' mean, unit) and with
        ``vertices`` ``vertex_raw``, ``vertex_d`` (V,)."""
        out = self.score(clouds, seed=seed, groups=np.zeros(len(clouds), int), **overrides)
        if cover is not None:
            raw, _ = mean_over_clouds(out["raw"], cover, int(size or 0))
        else:
            raw = out["raw"].reshape(-1)
        g = out["g"].mean(axis=0)
        result = {"raw": raw.astype(np.float32), "d": normalize_d(raw).astype(np.float32),
                  "g": unit_rows(g)}
        if vertices is not None:
            if samples is None:
                raise ValueError("score_shape: vertices need the samples they are projected from")
            vertex_raw = np.mean([
                project_to_vertices(samples[k], out["raw"][k], vertices, neighbors=neighbors,
                                    radius=None if radii is None else radii[k])
                for k in range(len(clouds))], axis=0)
            result.update(vertex_raw=vertex_raw.astype(np.float32),
                          vertex_d=normalize_d(vertex_raw).astype(np.float32))
        return result

    @torch.no_grad()
    def score_reductions(self, points: np.ndarray, keep_refined: bool = False
                         ) -> dict[str, np.ndarray]:
        """The network's single-pass d of every channel reduction from one forward pass
        (``d_<reduce>``, ``reduce=contrast`` only with centroids), with the single pass's
        ``d``, ``spatial_weights`` and (``keep_refined``) ``refined``."""
        single = self.score(points, rule="network", passes=1, smooth_k=1, view_points=None,
                            keep_refined=True)
        refined = torch.from_numpy(single["refined"])
        centroids = None if self.clustering is None else torch.as_tensor(
            self.clustering.centroids)
        result = {"d": single["d"]}
        for name in RULES:
            if name == "contrast" and centroids is None:
                continue
            raw = raw_distinctiveness(refined, name, centroids)
            result[f"d_{name}"] = normalize_d(raw).numpy().astype(np.float32)
        for key in ("spatial_weights", *(("refined",) if keep_refined else ())):
            if key in single:
                result[key] = single[key]
        return result
