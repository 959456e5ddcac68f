"""Distinctiveness-guided shape retrieval (paper section 5.1).

Every indexed shape S_j gets three descriptors:

- ``g``: the network's per-shape feature (mean of the refined per-point features, unit length);
- ``h``: the mean of the refined per-point features over the points with d > Delta_d
  (``retrieval.threshold``), Eq. 7, L2-normalised by default so it is comparable with g;
- ``d2``: the classical D2 shape distribution (Osada et al. 2002), a histogram of distances
  between random point pairs, as the conventional baseline.

A query (an index shape or a shape file) is answered by Euclidean distance in the chosen
descriptor. With class labels, :func:`retrieval_metrics` scores each descriptor by
leave-one-out precision@k and mAP.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig
from scipy.spatial.distance import cdist

from distinct.apps.io import (
    Predictor,
    fit_points,
    load_predictor,
    load_shapes,
    read_shape_points,
    save_image_row,
)
from distinct.data.sources import ShapeCollection, resolve_path
from distinct.data.unit_sphere import normalize_unit_sphere
from distinct.outputs import to_jsonable, write_csv, write_json
from distinct.rendering import figure_to_array, render_point_views

log = logging.getLogger(__name__)

DESCRIPTORS = ("h", "g", "d2")


def distinctive_features(refined: np.ndarray, d: np.ndarray, threshold: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 7: mean refined feature over the points with d > threshold.

    Args:
        refined: (S, N, M) refined per-point features.
        d: (S, N) normalised distinctiveness.
        threshold: Delta_d.
    Returns:
        h (S, M) (zeros where no point passes) and the (S,) bool mask of shapes where none did.
    """
    mask = (d > threshold).astype(refined.dtype)
    counts = mask.sum(axis=1)
    h = np.einsum("sn,snm->sm", mask, refined) / np.maximum(counts, 1)[:, None]
    return h, counts == 0


def guided_descriptors(refined: np.ndarray, d: np.ndarray, g: np.ndarray, threshold: float,
                       normalize: bool = True, names: Sequence[str] | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """h for every shape; falls back to g (with a warning) where no point has d > threshold.

    Returns h (S, M) and the (S,) bool fallback mask.
    """
    h, none_pass = distinctive_features(refined, d, threshold)
    return finish_guided(h, none_pass, g, threshold, normalize, names), none_pass


def finish_guided(h: np.ndarray, none_pass: np.ndarray, g: np.ndarray, threshold: float,
                  normalize: bool = True, names: Sequence[str] | None = None) -> np.ndarray:
    """Normalise h (optionally) and replace it by g, with one warning, where no point passed."""
    if normalize:
        h = h / np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-12)
    if none_pass.any():
        shown = [names[i] for i in np.flatnonzero(none_pass)[:5]] if names else []
        warnings.warn(f"retrieval.threshold={threshold}: no point has d > threshold on "
                      f"{int(none_pass.sum())} of {len(none_pass)} shape(s) {shown}; "
                      "h falls back to g for them", stacklevel=3)
        h = h.copy()
        h[none_pass] = g[none_pass]
    return h.astype(np.float32)


def d2_histogram(points: np.ndarray, bins: int = 64, num_pairs: int = 8192, seed: int = 0,
                 max_distance: float = 2.0) -> np.ndarray:
    """D2 shape distribution: normalised histogram of distances between random point pairs.

    Args:
        points: (S, N, 3) clouds inside the unit sphere (so distances are <= ``max_distance``).
    Returns:
        (S, bins) float32, each row summing to 1.
    """
    points = np.asarray(points, dtype=np.float32)
    s, n, _ = points.shape
    rng = np.random.default_rng(seed)
    i, j = rng.integers(0, n, size=(2, s, num_pairs))
    rows = np.arange(s)[:, None]
    dist = np.linalg.norm(points[rows, i] - points[rows, j], axis=-1)
    bin_idx = np.clip((dist / max_distance * bins).astype(np.int64), 0, bins - 1)
    hist = np.zeros((s, bins), dtype=np.float64)
    np.add.at(hist, (np.broadcast_to(rows, bin_idx.shape), bin_idx), 1.0)
    return (hist / num_pairs).astype(np.float32)


def retrieval_metrics(descriptors: np.ndarray, labels: np.ndarray,
                      ks: Sequence[int] = (1, 5, 10)) -> dict[str, float]:
    """Leave-one-out retrieval scores of a descriptor against class labels.

    Every shape queries all the others by Euclidean distance. ``precision@k`` = mean fraction
    of the k nearest with the query's label; ``mAP`` = mean over queries of the average
    precision of the full ranking (queries whose class has no other member are left out).
    """
    labels = np.asarray(labels)
    dist = cdist(descriptors, descriptors)
    np.fill_diagonal(dist, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :-1]  # the query itself sorts last
    relevant = labels[order] == labels[:, None]
    out = {f"precision@{k}": float(relevant[:, :k].mean()) for k in ks}
    hits = np.cumsum(relevant, axis=1)
    precision_at_rank = hits / np.arange(1, relevant.shape[1] + 1)
    num_relevant = relevant.sum(axis=1)
    with np.errstate(invalid="ignore"):
        ap = (precision_at_rank * relevant).sum(axis=1) / num_relevant
    out["mAP"] = float(np.nanmean(ap))
    return out


@dataclass
class RetrievalIndex:
    """Descriptors (and what is needed to draw them) of the indexed shapes."""

    names: list[str]
    points: np.ndarray          # (S, N, 3) the clouds the network saw
    d: np.ndarray               # (S, N)
    descriptors: dict[str, np.ndarray]  # "h", "g", "d2" -> (S, D)
    fallback: np.ndarray        # (S,) bool: h is g because no point passed the threshold
    threshold: float
    labels: np.ndarray | None = None
    class_names: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.names)

    @property
    def has_labels(self) -> bool:
        return self.labels is not None and bool((self.labels >= 0).all())

    def save(self, path: Path) -> Path:
        np.savez_compressed(
            path, names=np.array(self.names), points=self.points, d=self.d,
            fallback=self.fallback, threshold=self.threshold,
            labels=self.labels if self.labels is not None else np.array([], dtype=np.int64),
            class_names=np.array(self.class_names, dtype=str),
            **{f"descriptor_{k}": v for k, v in self.descriptors.items()})
        return path

    @classmethod
    def load(cls, path: Path) -> RetrievalIndex:
        with np.load(path) as f:
            missing = [k for k in ("names", "points", "d", "descriptor_h") if k not in f]
            if missing:
                raise ValueError(f"retrieval.index={path}: not an index written by "
                                 f"app=retrieval (missing {missing})")
            labels = f["labels"] if len(f["labels"]) else None
            return cls(names=[str(n) for n in f["names"]], points=f["points"], d=f["d"],
                       descriptors={k: f[f"descriptor_{k}"] for k in DESCRIPTORS},
                       fallback=f["fallback"], threshold=float(f["threshold"]), labels=labels,
                       class_names=tuple(str(c) for c in f["class_names"]))


def describe(predictor: Predictor, clouds: np.ndarray, threshold: float, normalize: bool = True,
             reduce: str | None = None, batch_size: int = 32, names: Sequence[str] | None = None,
             d2_bins: int = 64, d2_pairs: int = 8192, seed: int = 0
             ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """d, the three descriptors and the fallback mask of (S, N, 3) normalised clouds.

    The refined features are kept one batch at a time only (they are (N, M) per shape).
    """
    d_all, g_all, h_all, fb_all = [], [], [], []
    for start in range(0, len(clouds), batch_size):
        out = predictor.predict_batch(clouds[start:start + batch_size], reduce=reduce,
                                      batch_size=batch_size, keep_refined=True)
        h, none_pass = distinctive_features(out["refined"], out["d"], threshold)
        d_all.append(out["d"])
        g_all.append(out["g"].astype(np.float32))
        h_all.append(h)
        fb_all.append(none_pass)
    g, fallback = np.concatenate(g_all), np.concatenate(fb_all)
    h = finish_guided(np.concatenate(h_all), fallback, g, threshold, normalize, names)
    descriptors = {"h": h, "g": g, "d2": d2_histogram(clouds, d2_bins, d2_pairs, seed)}
    return np.concatenate(d_all), descriptors, fallback


def network_clouds(collection: ShapeCollection, num_points: int, seed: int = 0) -> np.ndarray:
    """(S, num_points, 3) clouds: a fixed random subset (or top-up) of each shape's pool."""
    if collection.pool_size == num_points:
        return collection.points
    return np.stack([fit_points(p, num_points, seed + i) for i, p in enumerate(collection.points)])


def build_index(collection: ShapeCollection, predictor: Predictor, threshold: float,
                num_points: int | None = None, **kwargs) -> RetrievalIndex:
    """Describe every shape of a collection (see :func:`describe` for ``kwargs``)."""
    clouds = network_clouds(collection, num_points or predictor.num_points,
                            kwargs.get("seed", 0))
    d, descriptors, fallback = describe(predictor, clouds, threshold, names=collection.names,
                                        **kwargs)
    return RetrievalIndex(names=list(collection.names), points=clouds, d=d,
                          descriptors=descriptors, fallback=fallback, threshold=threshold,
                          labels=collection.labels, class_names=tuple(collection.class_names))


def rank(index_descriptors: np.ndarray, query_descriptor: np.ndarray, k: int
         ) -> tuple[np.ndarray, np.ndarray]:
    """Indices and Euclidean distances of the k nearest index entries, nearest first."""
    dist = np.linalg.norm(index_descriptors - query_descriptor[None], axis=1)
    order = np.argsort(dist, kind="stable")[:k]
    return order, dist[order]


@dataclass
class Query:
    """A query shape: its cloud, d and descriptors."""

    name: str
    points: np.ndarray
    d: np.ndarray
    descriptors: dict[str, np.ndarray]


def make_query(query: str, index: RetrievalIndex, predictor_factory, cfg_retrieval,
               reduce: str | None = None, seed: int = 0) -> Query:
    """An index shape by name, else a shape file described like the index."""
    if query in index.names:
        i = index.names.index(query)
        return Query(query, index.points[i], index.d[i],
                     {k: v[i] for k, v in index.descriptors.items()})
    path = resolve_path(query)
    if not path.is_file():
        raise ValueError(f"retrieval.query={query!r}: neither a shape of the index nor a file")
    num_points = index.points.shape[1]
    cloud = normalize_unit_sphere(fit_points(read_shape_points(path, num_points, seed),
                                             num_points, seed)).astype(np.float32)
    d, desc, _ = describe(predictor_factory(), cloud[None], index.threshold,
                          normalize=cfg_retrieval.normalize, reduce=reduce, names=[path.stem],
                          d2_bins=cfg_retrieval.d2_bins, d2_pairs=cfg_retrieval.d2_pairs,
                          seed=seed)
    return Query(path.stem, cloud, d[0], {k: v[0] for k, v in desc.items()})


def render_strip(query: Query, index: RetrievalIndex, order: np.ndarray, dist: np.ndarray,
                 path: Path, view: tuple[float, float] = (20.0, -60.0)) -> Path:
    """Query and its top-k side by side, coloured by d."""
    panels = [figure_to_array(render_point_views(query.points, query.d, views=[view],
                                                 title=f"query: {query.name}"))]
    for r, (i, dd) in enumerate(zip(order, dist, strict=True), start=1):
        panels.append(figure_to_array(render_point_views(
            index.points[i], index.d[i], views=[view],
            title=f"#{r} {index.names[i]} ({dd:.3f})")))
    return save_image_row(panels, path)


def run(cfg: DictConfig, predictor: Predictor | None = None) -> dict:
    """``app=retrieval``: index, evaluate against labels, answer a query. Returns a summary."""
    rc = cfg.retrieval
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if rc.descriptor not in DESCRIPTORS:
        raise ValueError(f"retrieval.descriptor={rc.descriptor!r}: choose one of {DESCRIPTORS}")
    if rc.index in (None, ""):
        raise ValueError("retrieval.index is required: an HDF5 file, a mesh folder or an "
                         "index.npz written by an earlier run")

    def get_predictor() -> Predictor:
        nonlocal predictor
        predictor = predictor or load_predictor(cfg)
        return predictor

    t0 = time.perf_counter()
    index_path = resolve_path(rc.index)
    if index_path.suffix == ".npz":
        index = RetrievalIndex.load(index_path)
    else:
        collection = load_shapes(index_path, pool_size=rc.pool_size, seed=cfg.seed,
                                 max_shapes=rc.max_shapes)
        index = build_index(collection, get_predictor(), rc.threshold, rc.num_points,
                            normalize=rc.normalize, reduce=cfg.reduce,
                            batch_size=cfg.batch_size, d2_bins=rc.d2_bins,
                            d2_pairs=rc.d2_pairs, seed=cfg.seed)
        index.save(out_dir / "index.npz")
    summary: dict = {"app": "retrieval", "index": str(index_path), "num_shapes": len(index),
                     "threshold": index.threshold, "h_fallback_shapes": int(index.fallback.sum()),
                     "index_time_s": round(time.perf_counter() - t0, 2)}
    log.info("indexed %d shapes in %.1f s (h fell back to g on %d)", len(index),
             summary["index_time_s"], summary["h_fallback_shapes"])

    if rc.evaluate and index.has_labels:
        metrics = {k: retrieval_metrics(index.descriptors[k], index.labels, rc.eval_k)
                   for k in DESCRIPTORS}
        write_json(out_dir / "metrics.json", metrics)
        summary["metrics"] = metrics
        for k, m in metrics.items():
            log.info("%-3s %s", k, "  ".join(f"{name} {v:.3f}" for name, v in m.items()))

    if rc.query not in (None, ""):
        query = make_query(str(rc.query), index, get_predictor, rc, cfg.reduce, cfg.seed)
        order, dist = rank(index.descriptors[rc.descriptor], query.descriptors[rc.descriptor],
                           min(int(rc.k), len(index)))
        rows = [{"rank": r, "name": index.names[i], "distance": float(dd),
                 "class": (index.class_names[index.labels[i]] if index.has_labels
                           and index.class_names else None)}
                for r, (i, dd) in enumerate(zip(order, dist, strict=True), start=1)]
        write_json(out_dir / "ranking.json", {"query": query.name, "descriptor": rc.descriptor,
                                              "threshold": index.threshold, "results": rows})
        write_csv(out_dir / "ranking.csv", [to_jsonable(r) for r in rows])
        if rc.render:
            render_strip(query, index, order, dist, out_dir / "strip.png")
        summary["query"] = query.name
        summary["top"] = [r["name"] for r in rows]
        for r in rows:
            log.info("#%d %s  %.4f", r["rank"], r["name"], r["distance"])
    summary["wall_time_s"] = round(time.perf_counter() - t0, 2)
    write_json(out_dir / "summary.json", summary)
    log.info("results: %s", out_dir)
    return summary
