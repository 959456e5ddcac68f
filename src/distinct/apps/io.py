"""Inputs and outputs shared by the applications: shapes in, PLY/PNG out (JSON/CSV:
:mod:`distinct.outputs`).

Input handling is deliberately thin (h5 and mesh folders go through
:mod:`distinct.data.sources`; single files through trimesh / numpy) so it can be switched to
shared readers without touching the applications.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from omegaconf import DictConfig

from distinct.checkpointing import CheckpointError
from distinct.data.readers import H5_EXTENSIONS, TEXT_EXTENSIONS
from distinct.data.sources import (
    MESH_EXTENSIONS,
    ShapeCollection,
    load_h5,
    load_mesh_folder,
    resolve_path,
)
from distinct.data.triplets import random_subset
from distinct.data.unit_sphere import normalize_unit_sphere
from distinct.detector import Detector
from distinct.rendering import CMAP

POINT_EXTENSIONS = (".npy", *TEXT_EXTENSIONS)


class Predictor(Protocol):
    """What the applications need from :class:`distinct.detector.Detector`."""

    num_points: int

    def predict_batch(self, points: np.ndarray, reduce: str | None = None,
                      batch_size: int | None = None, keep_refined: bool = False,
                      ) -> dict[str, np.ndarray]: ...

    def predict(self, shape: np.ndarray, reduce: str | None = None, seed: int = 0,
                batch_size: int = 32) -> Any: ...


def load_predictor(cfg: DictConfig) -> Predictor:
    """The :class:`~distinct.detector.Detector` of ``cfg.checkpoint``."""
    if cfg.get("checkpoint") in (None, ""):
        raise CheckpointError("checkpoint=<path to last.ckpt> is required (train one with "
                              "`python train.py`)")
    return Detector.from_checkpoint(resolve_path(cfg.checkpoint), device=cfg.get("device"))


def read_shape_points(path: str | Path, num_points: int, seed: int = 0) -> np.ndarray:
    """Points of one shape file in its own coordinates (not normalised).

    A mesh (OFF/OBJ/PLY/STL/GLB) is sampled uniformly by area (``num_points`` points); a point
    cloud (PLY without faces, ``.npy`` (N, 3), or ``.xyz``/``.txt``/``.pts`` text with x y z in
    the first three columns) is returned as stored.
    """
    import trimesh

    path = resolve_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"shape file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        points = np.load(path)
    elif suffix in POINT_EXTENSIONS:
        points = np.loadtxt(path, ndmin=2)[:, :3]
    elif suffix in MESH_EXTENSIONS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            geom = trimesh.load(path, process=False)
        if isinstance(geom, trimesh.Scene):
            geom = geom.to_geometry()
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces) and geom.area > 0:
            points, _ = trimesh.sample.sample_surface(geom, int(num_points), seed=seed)
        elif hasattr(geom, "vertices") and len(geom.vertices):
            points = np.asarray(geom.vertices)
        else:
            raise ValueError(f"{path}: neither a mesh with area nor a point cloud")
    else:
        raise ValueError(f"{path}: unsupported shape file type {suffix!r} (meshes "
                         f"{', '.join(MESH_EXTENSIONS)}; points {', '.join(POINT_EXTENSIONS)})")
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"{path}: need (N, 3) points, got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError(f"{path}: points contain NaN or inf")
    return points


def fit_points(points: np.ndarray, num_points: int, seed: int = 0) -> np.ndarray:
    """Exactly ``num_points`` points in file order: a random subset, or all plus random
    repeats (:func:`~distinct.data.triplets.random_subset`)."""
    return points[np.sort(random_subset(len(points), num_points, np.random.default_rng(seed)))]


def load_point_folder(root: Path, pool_size: int = 2048, seed: int = 0,
                      max_shapes: int | None = None) -> ShapeCollection:
    """Every point file (``.npy``, ``.xyz``, ``.txt``, ``.pts``) under ``root``, any depth; the
    class of a file is its first folder below ``root``, as in :func:`load_mesh_folder`."""
    files = sorted(p for p in root.rglob("*") if p.suffix.lower() in POINT_EXTENSIONS)
    files = files[:max_shapes] if max_shapes else files
    if not files:
        raise FileNotFoundError(f"no mesh or point files under {root}")
    clouds = [normalize_unit_sphere(fit_points(read_shape_points(f, pool_size), pool_size, seed))
              for f in files]
    rel = [f.relative_to(root).parts for f in files]
    classes = [r[0] if len(r) > 1 else None for r in rel]
    class_names = sorted({c for c in classes if c})
    labels = (np.array([class_names.index(c) if c else -1 for c in classes], dtype=np.int64)
              if class_names else None)
    return ShapeCollection(points=np.stack(clouds).astype(np.float32),
                           names=[str(Path(*r).with_suffix("")).replace("/", "__") for r in rel],
                           labels=labels, class_names=class_names, sources=[str(f) for f in files])


def load_shapes(source: str | Path, pool_size: int = 2048, seed: int = 0,
                max_shapes: int | None = None) -> ShapeCollection:
    """A collection from an HDF5 file, a folder of meshes or of point files (any depth), or
    one shape file."""
    path = resolve_path(source)
    if path.is_dir():
        if any(p.suffix.lower() in MESH_EXTENSIONS for p in path.rglob("*")):
            return load_mesh_folder(path, pool_size=pool_size, seed=seed, max_shapes=max_shapes)
        return load_point_folder(path, pool_size, seed, max_shapes)
    if path.suffix.lower() in H5_EXTENSIONS:
        return load_h5(path, max_shapes=max_shapes, unit_sphere=False)
    points = fit_points(read_shape_points(path, pool_size, seed), pool_size, seed)
    return ShapeCollection(points=normalize_unit_sphere(points).astype(np.float32)[None],
                           names=[path.stem], sources=[str(path)])


def predict_points(predictor: Predictor, points: np.ndarray, reduce: str | None = None,
                   seed: int = 0, batch_size: int = 16) -> np.ndarray:
    """Per-point d for any number of (N, 3) points, as ``predict.py`` scores a point cloud
    (:meth:`distinct.detector.Detector.predict`: covering clouds of the checkpoint's size,
    raw scores averaged per point, then normalised over the shape)."""
    return predictor.predict(np.asarray(points, dtype=np.float32), reduce=reduce, seed=seed,
                             batch_size=batch_size).d


def write_point_ply(path: Path, points: np.ndarray, values: np.ndarray) -> Path:
    """A PLY point cloud coloured by ``values`` in [0, 1] (red = most distinctive)."""
    import matplotlib
    import trimesh

    colors = (matplotlib.colormaps[CMAP](np.clip(values, 0, 1)) * 255).astype(np.uint8)
    trimesh.PointCloud(np.asarray(points, dtype=np.float64), colors=colors).export(path)
    return path


def save_image_row(images: Sequence[np.ndarray], path: Path) -> Path:
    """Concatenate (H, W, 3) renders left to right (padded to one height) into a PNG."""
    import matplotlib.pyplot as plt

    height = max(img.shape[0] for img in images)
    padded = [np.pad(img, ((0, height - img.shape[0]), (0, 0), (0, 0)), constant_values=255)
              for img in images]
    plt.imsave(path, np.concatenate(padded, axis=1))
    return path
