"""Load a trained checkpoint and score point clouds: the prediction API.

    det = Detector.from_checkpoint("outputs/train/<run>/checkpoints/last.ckpt")
    out = det.predict_batch(clouds)        # (B, N, 3) unit-sphere clouds -> d, raw, g
    pred = det.predict("chair.off")        # any mesh / point-cloud file, array or trimesh
    pred.points, pred.d, pred.raw, pred.g, pred.vertex_d   # in the input's coordinates

Checkpoints are read with ``torch.load(weights_only=True)``, so a file cannot execute code
when loaded; a file that is not a distinct checkpoint raises :class:`CheckpointError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from distinct.checkpoint_keys import CHECKPOINT_KEY
from distinct.checkpointing import (
    CheckpointError,
    build_network,
    load_net_weights,
    read_checkpoint,
    read_clustering,
    read_score_settings,
)
from distinct.data.readers import InputError, InputShape, check_points, read_shapes
from distinct.data.sources import sample_mesh_surface
from distinct.data.unit_sphere import scale_axes_to_extent, unit_sphere_transform
from distinct.data.up_axis import UP_AXIS_TO_Z, check_up_axis
from distinct.runtime import check_bf16_speed
from distinct.scoring import PRECISIONS, Clustering, Scorer, ScoreSettings

__all__ = ["CheckpointError", "Detector", "Prediction", "PRECISIONS", "cover_indices"]


@dataclass
class Prediction:
    """Distinctiveness of one shape, in the coordinates of the input.

    Attributes:
        name: the shape's name (file stem for a file).
        points: (P, 3) the scored points: the input cloud itself, or for a mesh the
            ``samplings x num_points`` surface samples of all passes.
        d: (P,) distinctiveness: ``raw`` min-max normalised over the shape to [0, 1].
        raw: (P,) the unnormalised score, the network's channel reduction or the geometric
            contrast (for an input point: the mean over every cloud it was scored in).
        g: (M,) the unit shape feature (mean over clouds, renormalised).
        vertex_d: (V,) per mesh vertex: ``vertex_raw`` min-max normalised (``None`` for a
            point cloud).
        vertex_raw: (V,) per mesh vertex: mean over passes of the raw score averaged over
            the samples near it.
        mesh: the ``trimesh.Trimesh`` scored (``None`` for a point cloud).
        source: the file read ("" for an array or mesh object).
        reduce, samplings, num_points, rule: the settings used.
    """

    name: str
    points: np.ndarray
    d: np.ndarray
    raw: np.ndarray
    g: np.ndarray
    vertex_d: np.ndarray | None = None
    vertex_raw: np.ndarray | None = None
    mesh: object | None = None
    source: str = ""
    reduce: str = "max"
    rule: str = "network"
    samplings: int = 1
    num_points: int = 1024

    @property
    def is_mesh(self) -> bool:
        return self.mesh is not None


def cover_indices(num_input: int, num_points: int, rng: np.random.Generator) -> np.ndarray:
    """(C, num_points) index sets that together contain every one of ``num_input`` points.

    A random permutation is cut into ``C = ceil(num_input / num_points)`` clouds, the last
    one filled up with other random points; a cloud smaller than ``num_points`` is padded by
    repeating random points of it, so the network always sees its training size.
    """
    order = rng.permutation(num_input)
    chunks = -(-num_input // num_points)
    missing = chunks * num_points - num_input
    fill = rng.choice(num_input, size=missing, replace=missing > num_input)
    return np.concatenate([order, fill]).reshape(chunks, num_points)


class Detector:
    """A trained distinctiveness network ready for inference.

    Scoring goes through :class:`~distinct.scoring.Scorer`, the one path every tool shares.

    Args:
        net: the :class:`DistinctNet` (put in eval mode here).
        num_points: points per cloud the network was trained with.
        clustering: the run's final :class:`~distinct.scoring.Clustering` (centroids that
            assign a new shape; the clustered training clouds the geometric contrast compares
            with), in the training frame.
        settings: the default :class:`~distinct.scoring.ScoreSettings` (the checkpoint's).
        config: the settings stored in the checkpoint.
        device: where the network runs.
        precision: ``"fp32"``, or ``"bf16"``: the forward under bfloat16 autocast (faster on
            CPUs with AVX512-BF16 / AMX and on GPUs; ``benchmarks/bench_precision.py``).
    """

    def __init__(self, net: torch.nn.Module, num_points: int = 1024,
                 clustering: Clustering | None = None, settings: ScoreSettings | None = None,
                 config: dict | None = None, device: str | torch.device = "cpu",
                 precision: str = "fp32") -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision={precision!r}: choose one of {', '.join(PRECISIONS)}")
        self.device = torch.device(device)
        if precision == "bf16":
            check_bf16_speed(self.device, "precision=bf16")
        self.net = net.to(self.device).eval()
        self.num_points = int(num_points)
        self.config = config or {}
        # the frame of the model's training files: inputs of predict() come in it and are
        # scored in the z-up frame the network was trained in
        self.up_axis = check_up_axis(self.config.get("up_axis") or "z", "checkpoint up_axis")
        self._to_z_up = UP_AXIS_TO_Z[self.up_axis].astype(np.float32)
        # data.scale_axes of the training run: every input is scaled so too
        self.scale_axes = self.config.get("scale_axes", False)
        if not isinstance(self.scale_axes, bool):
            raise ValueError(f"checkpoint scale_axes must be true or false, got "
                             f"{self.scale_axes!r}")
        self.scorer = Scorer(self.net, settings, clustering, self.device, precision)

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str | torch.device | None = None,
                        precision: str = "fp32") -> Detector:
        """Rebuild the network of a ``train.py`` checkpoint (``last.ckpt``) with its final
        clustering and d settings."""
        checkpoint = read_checkpoint(path)
        config = checkpoint[CHECKPOINT_KEY]["config"]
        net = build_network(config, path)  # registered blocks only: it names no callable
        load_net_weights(net, checkpoint, path)
        device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        return cls(net, num_points=config.get("num_points") or 1024,
                   clustering=read_clustering(checkpoint),
                   settings=read_score_settings(checkpoint), config=config, device=device,
                   precision=precision)

    @property
    def precision(self) -> str:
        """``fp32`` or ``bf16`` (settable)."""
        return self.scorer.precision

    @precision.setter
    def precision(self, value: str) -> None:
        if value not in PRECISIONS:
            raise ValueError(f"precision={value!r}: choose one of {', '.join(PRECISIONS)}")
        if value == "bf16":
            check_bf16_speed(self.device, "precision=bf16")
        self.scorer.precision = value

    @property
    def settings(self) -> ScoreSettings:
        """The default d settings (the checkpoint's)."""
        return self.scorer.settings

    @property
    def clustering(self) -> Clustering | None:
        return self.scorer.clustering

    @property
    def centroids(self) -> np.ndarray | None:
        """(C, M) centroids of the final clustering (``None`` when not stored)."""
        return None if self.clustering is None else self.clustering.centroids

    @property
    def default_rule(self) -> str:
        return self.settings.rule

    def check_rule(self, rule: str) -> None:
        """Raise ValueError unless ``rule`` is known and usable with this checkpoint."""
        self.scorer.resolve(rule=rule)

    def predict_batch(self, points: np.ndarray, reduce: str | None = None,
                      batch_size: int | None = None, keep_refined: bool = False,
                      rule: str | None = None, seed: int = 0, pools: np.ndarray | None = None,
                      groups: np.ndarray | None = None, **overrides) -> dict[str, np.ndarray]:
        """Score (B, N, 3) clouds (or one (N, 3) cloud) in the z-up unit sphere (each cloud is
        scaled per axis here, with its ``pools``, when the checkpoint was trained with
        ``data.scale_axes``), with the
        checkpoint's settings (``rule``, ``reduce`` and other
        :class:`~distinct.scoring.ScoreSettings` fields override them); ``pools`` (B, P, 3)
        are the points the views are drawn from (default: ``points``); clouds with the same
        ``groups`` id are one shape and share its cluster.

        Returns what :meth:`~distinct.scoring.Scorer.score` returns: ``d`` (B, N), ``raw``,
        ``g`` (B, M), ``d_network`` / ``raw_network``, ``clusters`` when the checkpoint has
        its clustering, ``spatial_weights`` with attention, ``refined`` (B, N, M) when
        ``keep_refined``. A single (N, 3) cloud gives arrays without the batch axis.
        """
        points = np.asarray(points, dtype=np.float32)
        single = points.ndim == 2
        if single:
            points = points[None]
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3) or (N, 3), got {points.shape}")
        if batch_size is not None:
            self.scorer.batch_size = int(batch_size)
        points = self.training_frame(points)
        out = self.scorer.score(points, pools=None if pools is None else self.training_frame(
                                    np.asarray(pools, np.float32).reshape(len(points), -1, 3)),
                                seed=seed, keep_refined=keep_refined, rule=rule, reduce=reduce,
                                groups=groups, **overrides)
        return {k: v[0] for k, v in out.items()} if single else out

    @property
    def default_reduce(self) -> str:
        """The channel reduction of the checkpoint's settings."""
        return self.settings.reduce

    def predict(self, shape: str | Path | np.ndarray | object, reduce: str | None = None,
                samplings: int = 1, num_points: int | None = None, seed: int = 0,
                neighbors: int = 8, radius: float | None = None, batch_size: int = 32,
                name: str | None = None, rule: str | None = None,
                **overrides) -> Prediction:
        """Score one shape: a file path, an (N, 3) array, a ``trimesh.Trimesh`` or an
        :class:`~distinct.data.readers.InputShape`.

        The shape is put into the unit sphere as in training (centre on the mean, farthest
        point at 1), rotated from the training files' frame (the checkpoint's ``up_axis``)
        into the z-up frame the network was trained in, and scored in clouds of
        ``num_points`` (default: the checkpoint's); the returned points stay in the input's
        frame.
        A mesh is sampled uniformly by area ``samplings`` times (seeds ``seed, seed + 1,
        ...``); each vertex gets the mean over passes of the average raw score of the
        ``neighbors`` nearest samples (or of those within ``radius``, in unit-sphere units). A point
        cloud is covered by random clouds of ``num_points`` ``samplings`` times; each input
        point gets the mean raw score over every cloud it was in. ``d`` and ``vertex_d``
        are those averages min-max normalised over the shape, so they span [0, 1].

        Each cloud is scored by :meth:`predict_batch` (the checkpoint's
        :class:`~distinct.scoring.ScoreSettings`; ``overrides`` such as ``passes`` or
        ``smooth_k`` change them). ``rule`` (default: :attr:`default_rule`) picks the
        network's read-out or the
        geometric contrast against the checkpoint's clustered training clouds (meaningful
        for shapes aligned like the training data; the unit-sphere frame matches training on
        files, HDF5 sets and ModelNet, not the synthetic families' shared-part frame).

        Raises :class:`~distinct.data.readers.InputError` for an unusable input (a file
        holding several shapes, e.g. an HDF5 set, needs :meth:`predict_file`).
        """
        item = self._as_input(shape, name)
        settings = self.scorer.resolve(rule=rule, reduce=reduce, **overrides)
        rule, reduce = settings.rule, settings.reduce
        num_points = int(num_points or self.num_points)
        if samplings < 1 or num_points < 1:
            raise ValueError(f"samplings and num_points must be >= 1, got {samplings}, "
                             f"{num_points}")
        run = dict(batch_size=batch_size, seed=seed, **settings.to_dict())
        if item.is_mesh:
            pred = self._predict_mesh(item, samplings, num_points, seed, neighbors, radius, run)
        else:
            pred = self._predict_cloud(item, samplings, num_points, seed, run)
        pred.reduce, pred.samplings, pred.num_points = reduce, samplings, num_points
        pred.rule = rule
        return pred

    def predict_file(self, path: str | Path, **kwargs) -> list[Prediction]:
        """:meth:`predict` for every shape in a file (an HDF5 set holds many)."""
        return [self.predict(item, **kwargs) for item in read_shapes(path)]

    @staticmethod
    def _as_input(shape: object, name: str | None) -> InputShape:
        import trimesh

        if isinstance(shape, InputShape):
            return shape
        if isinstance(shape, str | Path):
            items = read_shapes(shape, name=name)
            if len(items) != 1:
                raise InputError(f"{shape}: holds {len(items)} shapes; use "
                                 "Detector.predict_file() to score them all")
            return items[0]
        if isinstance(shape, trimesh.Trimesh):
            if len(shape.faces) == 0 or not shape.area > 0:
                raise InputError(f"mesh {name or ''}: empty mesh (no faces or zero area)")
            return InputShape(name=name or "mesh", mesh=shape)
        return InputShape(name=name or "points", points=check_points(shape, name or "points"))

    def _predict_mesh(self, item: InputShape, samplings: int, num_points: int, seed: int,
                      neighbors: int, radius: float | None, run: dict) -> Prediction:
        samples, clouds, scales = [], [], []
        for k in range(samplings):
            pts, _ = sample_mesh_surface(item.mesh, num_points, seed + k)
            centre, scale = unit_sphere_transform(pts)
            samples.append(pts)
            clouds.append(((pts - centre) / scale) @ self._to_z_up.T)  # framed when scored
            scales.append(scale)
        out = self._score_shape(np.stack(clouds), run, samples=samples,
                                vertices=np.asarray(item.mesh.vertices, dtype=np.float64),
                                neighbors=neighbors,
                                radii=[None if radius is None else radius * s for s in scales])
        return Prediction(name=item.name, points=np.concatenate(samples), d=out["d"],
                          raw=out["raw"], g=out["g"], vertex_d=out["vertex_d"],
                          vertex_raw=out["vertex_raw"], mesh=item.mesh, source=item.source)

    def _predict_cloud(self, item: InputShape, samplings: int, num_points: int, seed: int,
                       run: dict) -> Prediction:
        points = item.points
        centre, scale = unit_sphere_transform(points)
        unit = (((points - centre) / scale) @ self._to_z_up.T).astype(np.float32)
        rng = np.random.default_rng(seed)
        idx = np.concatenate([cover_indices(len(points), num_points, rng)
                              for _ in range(samplings)])
        out = self._score_shape(unit[idx], run, cover=idx, size=len(points))
        return Prediction(name=item.name, points=points, d=out["d"], raw=out["raw"],
                          g=out["g"], source=item.source)

    def _score_shape(self, clouds: np.ndarray, run: dict, **merge) -> dict[str, np.ndarray]:
        """:meth:`~distinct.scoring.Scorer.score_shape` with a call's settings ``run``."""
        run = dict(run)
        batch_size = run.pop("batch_size", None)
        if batch_size is not None:
            self.scorer.batch_size = int(batch_size)
        return self.scorer.score_shape(self.training_frame(clouds), **merge, **run)

    def training_frame(self, clouds: np.ndarray) -> np.ndarray:
        """z-up unit-sphere clouds as the network was trained on them (``data.scale_axes``)."""
        return scale_axes_to_extent(clouds) if self.scale_axes else clouds
