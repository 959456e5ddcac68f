"""Training callbacks: re-clustering of the memory bank, epoch summaries, TensorBoard renders."""

from __future__ import annotations

import logging
import random
import time
from collections.abc import Callable
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint
from lightning.pytorch.loggers import TensorBoardLogger

from distinct.cluster_evidence import (
    consensus,
    null_silhouette_test,
    types_verdict,
    view_agreement,
)
from distinct.clustering import bank_silhouette, cluster_sizes, unit_centroids
from distinct.data.triplets import FixedSampleDataset
from distinct.distinctiveness import predict_distinctiveness
from distinct.evaluation.metrics import cluster_metrics
from distinct.rendering import render_embedding, render_point_views
from distinct.scoring import Clustering, Scorer, ScoreSettings
from distinct.viewer import add_point_clouds

log = logging.getLogger(__name__)


SEPARATED = 0.25
"""Silhouette of the final bank clustering from which a run counts as clustered."""
STABLE = 0.9
"""NMI between the last two clusterings from which a run counts as clustered, and the
consensus of the final clustering with those of the last :data:`CONSENSUS_EPOCHS` epochs."""
CONSENSUS_EPOCHS = 5
NULL_P_VALUE = 0.05
"""First clusters are trusted only when at most this share of Gaussian references (with the
descriptor's principal variances) separate as well (:func:`~distinct.cluster_evidence.null_silhouette_test`)."""
CLUSTER_FIGURES = ("cluster_silhouette", "cluster_stability", "cluster_consensus",
                   "cluster_view_agreement")
"""The figures ``callbacks.recluster.clustered_thresholds`` can name."""
"""Earlier clusterings the final one is compared with (:func:`~distinct.cluster_evidence.consensus`)."""


def _tensorboard(trainer: L.Trainer):
    if not trainer.is_global_zero:  # other DDP ranks would render figures nobody writes
        return None
    for logger in trainer.loggers:
        if isinstance(logger, TensorBoardLogger):
            return logger.experiment
    return None


def _distributed(trainer: L.Trainer | None) -> bool:
    return (trainer is not None and trainer.world_size > 1
            and torch.distributed.is_available() and torch.distributed.is_initialized())


def shard_indices(num_shapes: int, world_size: int, rank: int) -> np.ndarray:
    """The contiguous block of shape indices whose bank rows ``rank`` computes."""
    return np.array_split(np.arange(num_shapes), world_size)[rank]


class ReclusterCallback(Callback):
    """Owns the memory bank (one g per training shape) and the clusters derived from it.

    At the start of every ``every_n_epochs``-th epoch it clusters the bank into
    ``num_clusters`` clusters with ``method(bank, num_clusters, seed)``, computes unit
    centroids and hands assignments + centroids to the module (``set_clusters``) and to the
    triplet dataset (negatives come from other clusters). At the end of every epoch it
    recomputes the whole bank with an eval-mode pass over one fixed cloud per shape.

    Under DDP every rank embeds only its shard of the shapes and the rows are all-gathered,
    so every rank holds the same complete bank; rank 0 clusters it and broadcasts
    assignments + centroids, so every rank trains against the same clusters and draws
    negatives from the whole dataset.

    Args:
        num_clusters: C.
        method: a clustering function from :mod:`distinct.clustering` (partial).
        every_n_epochs: re-clustering period.
        init_bank: where the first clustering comes from: ``"descriptor"`` (``descriptor``
            embeds the training pools without any training, ``descriptor_method`` clusters
            them, :mod:`distinct.descriptors`), ``"random"`` (random unit vectors, the
            authors' code) or ``"network"`` (g of the untrained network).
        descriptor: ``descriptor(points (S, P, 3), seed=...) -> (S, D)`` for
            ``init_bank="descriptor"``.
        descriptor_method: the clustering of the descriptor (default: ``method``).
        hold_epochs: with ``init_bank="descriptor"``, at most this many epochs the
            descriptor's clusters are trained before the bank of g is clustered; the hand-over
            comes earlier once clustering the bank reproduces them (:meth:`network_agrees`),
            so a partition the network has learnt is not lost to a half-trained bank. 0: they
            are only reported and the run starts from the random bank, as ``"random"``.
        trusted_silhouette, trusted_hold_epochs: first clusters that separate the
            descriptor at least this well (Euclidean silhouette in the descriptor space)
            and better than Gaussian references (:data:`NULL_P_VALUE`) are trusted: held until the bank reproduces them, at most
            ``trusted_hold_epochs`` (instead of ``hold_epochs``); a run that ends while
            they are held reports them.
        bank_batch_size: clouds per forward pass during the bank refresh.
        embedding_every_n_epochs: period of the bank PCA image in TensorBoard (0 = never).
        seed: seeds the random bank and the clustering.
        clustered_thresholds: the figures of :meth:`separation` a run must reach to count
            as clustered, ``{figure: threshold}`` (default: silhouette :data:`SEPARATED`,
            stability :data:`STABLE`).
        dump_rank_state: write ``rank_state/rank<r>_epoch<e>.npz`` (bank, assignments,
            centroids) under the run folder on every rank after every epoch, and
            ``rank<r>_final.npz`` at the end: shows that DDP ranks agree.
    """

    INIT_BANKS = ("descriptor", "random", "network")

    def __init__(
        self,
        num_clusters: int,
        method: Callable[..., np.ndarray],
        every_n_epochs: int = 1,
        init_bank: str = "random",
        descriptor: Callable[..., np.ndarray] | None = None,
        descriptor_method: Callable[..., np.ndarray] | None = None,
        hold_epochs: int = 0,
        trusted_silhouette: float = 1.0,
        trusted_hold_epochs: int = 0,
        bank_batch_size: int = 64,
        embedding_every_n_epochs: int = 5,
        seed: int = 0,
        dump_rank_state: bool = False,
        clustered_thresholds: dict[str, float] | None = None,
    ) -> None:
        if init_bank not in self.INIT_BANKS:
            raise ValueError(f"callbacks.recluster.init_bank must be one of {self.INIT_BANKS}, "
                             f"got {init_bank!r}")
        if init_bank == "descriptor" and descriptor is None:
            raise ValueError("callbacks.recluster.init_bank=descriptor needs "
                             "callbacks.recluster.descriptor")
        self.descriptor = descriptor
        self.descriptor_method = descriptor_method or method
        self.hold_epochs = max(0, int(hold_epochs)) if init_bank == "descriptor" else 0
        self.trusted_silhouette = float(trusted_silhouette)
        self.trusted_hold_epochs = max(self.hold_epochs, int(trusted_hold_epochs))
        self.first_clustering: dict[str, float] = {}
        self.previous_assignments: np.ndarray | None = None
        self.num_clusters = int(num_clusters)
        self.method = method
        self.every_n_epochs = max(1, int(every_n_epochs))
        self.init_bank = init_bank
        self.bank_batch_size = int(bank_batch_size)
        self.embedding_every_n_epochs = int(embedding_every_n_epochs)
        self.seed = int(seed)
        self.dump_rank_state = bool(dump_rank_state)
        self.clustered_thresholds = {k: float(v) for k, v in (clustered_thresholds or {
            "cluster_silhouette": SEPARATED, "cluster_stability": STABLE}).items()}
        unknown = set(self.clustered_thresholds) - set(CLUSTER_FIGURES)
        if unknown:
            raise ValueError(f"callbacks.recluster.clustered_thresholds: unknown figure(s) "
                             f"{sorted(unknown)}; valid: {list(CLUSTER_FIGURES)}")
        self.bank: np.ndarray | None = None
        self.assignments: np.ndarray | None = None
        self.centroids: np.ndarray | None = None
        self.history: list[dict[str, float]] = []
        self.assignment_history: list[np.ndarray] = []
        self.view_assignments: np.ndarray | None = None

    # ---------------------------------------------------------------- helpers
    def check_num_clusters(self, num_shapes: int) -> None:
        """Clear error before training when C is impossible for the data."""
        if self.num_clusters < 2:
            raise ValueError(f"data.num_clusters must be >= 2, got {self.num_clusters}")
        if self.num_clusters > num_shapes:
            raise ValueError(f"data.num_clusters={self.num_clusters} is larger than the "
                             f"number of training shapes ({num_shapes})")

    @torch.no_grad()
    def compute_bank(self, trainer: L.Trainer, pl_module: L.LightningModule,
                     clouds: FixedSampleDataset | None = None) -> np.ndarray:
        """g of every training shape from an eval-mode pass over the fixed clouds (``clouds``:
        other fixed clouds of the same shapes), (S, M).

        Under DDP each rank embeds its shard and the shards are all-gathered (a collective:
        every rank must call this). BatchNorm statistics are first taken from rank 0, so the
        bank is what one process computes from the checkpointed weights. The pass runs in
        the trainer's precision (``bf16-mixed``: under bf16 autocast, as the training
        steps; 1.3x faster on an AMX CPU), which Lightning does not apply to callbacks.
        """
        dm = trainer.datamodule
        world, rank = (trainer.world_size, trainer.global_rank) if _distributed(trainer) else (1, 0)
        if world > 1:
            for buffer in pl_module.net.buffers():  # DDP syncs weights, not BN running stats
                torch.distributed.broadcast(buffer.data, src=0)
        mine = shard_indices(dm.num_shapes, world, rank)
        dim = pl_module.net.feature_dim
        clouds = clouds or dm.bank_set
        g = np.zeros((0, dim), np.float32)
        if len(mine):
            with trainer.precision_plugin.forward_context():
                g = predict_distinctiveness(pl_module.net, clouds.points(mine),
                                            batch_size=self.bank_batch_size,
                                            device=pl_module.device)["g"].astype(np.float32)
        if world == 1:
            return g
        rows = max(len(shard_indices(dm.num_shapes, world, r)) for r in range(world))
        padded = torch.zeros(rows, dim, device=pl_module.device)
        padded[: len(g)] = torch.from_numpy(g)
        gathered = pl_module.all_gather(padded).cpu().numpy()  # (world, rows, M)
        return np.concatenate([gathered[r][: len(shard_indices(dm.num_shapes, world, r))]
                               for r in range(world)]).astype(np.float32)

    def recluster(self, pl_module: L.LightningModule | None = None,
                  trainer: L.Trainer | None = None) -> None:
        """Cluster the current bank and publish assignments + centroids.

        Under DDP only rank 0 clusters; the result is broadcast to the other ranks.
        """
        assert self.bank is not None
        result = None
        if not _distributed(trainer) or trainer.is_global_zero:
            assignments = self.method(self.bank, self.num_clusters, seed=self.seed)
            result = (assignments, unit_centroids(self.bank, assignments, self.num_clusters))
        if _distributed(trainer):
            result = trainer.strategy.broadcast(result, src=0)
        self.previous_assignments = self.assignments
        if self.assignments is not None:
            self.assignment_history = [*self.assignment_history,
                                       self.assignments][-CONSENSUS_EPOCHS:]
        self.assignments, self.centroids = result
        if pl_module is not None:
            pl_module.set_clusters(self.centroids, self.assignments)

    def random_bank(self, num_shapes: int, feature_dim: int) -> np.ndarray:
        """(S, M) random unit vectors drawn with ``seed``: the authors' initial bank."""
        bank = np.random.default_rng(self.seed).normal(size=(num_shapes, feature_dim))
        return (bank / np.linalg.norm(bank, axis=1, keepdims=True)).astype(np.float32)

    def cluster_descriptor(self, collection, feature_dim: int,
                           trainer: L.Trainer | None = None) -> None:
        """First clusters from the training-free descriptor of the training pools.

        The centroids the cluster loss pulls each cluster's g towards are orthonormal random
        directions of the g space (as the means of a random bank are, nearly); the bank
        holds the descriptor until the first refresh replaces it with g.
        """
        result = None
        if not _distributed(trainer) or trainer.is_global_zero:
            embedding = self.descriptor(collection.points, seed=self.seed)
            assignments = np.asarray(self.descriptor_method(embedding, self.num_clusters,
                                                            seed=self.seed), dtype=np.int64)
            rng = np.random.default_rng(self.seed)
            basis = rng.normal(size=(feature_dim, max(feature_dim, self.num_clusters)))
            q, _ = np.linalg.qr(basis) if feature_dim >= self.num_clusters else (basis, None)
            centroids = q[:, : self.num_clusters].T
            centroids /= np.linalg.norm(centroids, axis=1, keepdims=True)
            null = null_silhouette_test(embedding, self.num_clusters, self.descriptor_method,
                                        labels=assignments, seed=self.seed)
            result = (embedding.astype(np.float32), assignments, centroids.astype(np.float32),
                      null)
        if _distributed(trainer):
            result = trainer.strategy.broadcast(result, src=0)
        self.bank, self.assignments, self.centroids, null = result
        separation = null["statistic"]
        self.first_clustering = {k.replace("cluster/", "first_clustering_"): v
                                 for k, v in self.metrics(collection.labels).items()}
        self.first_clustering["first_clustering_silhouette"] = float(separation)
        self.first_clustering["first_clustering_null_q95"] = null["null_q95"]
        self.first_clustering["first_clustering_p_value"] = null["p_value"]
        # trusted only when they also beat the null of a collection without types
        trusted = separation >= self.trusted_silhouette and null["p_value"] <= NULL_P_VALUE
        if trusted:
            # clear types: the network is given time to learn them rather than losing
            # them to the clustering of a bank that has not (docs/RESULTS.md)
            self.hold_epochs = self.trusted_hold_epochs
        use = (f"held for at most {self.hold_epochs} epochs" if self.hold_epochs else
               "not used: the run starts from a random bank")
        log.info("first clustering (training-free descriptor): %s; %s (trusted: silhouette "
                 ">= trusted_silhouette %.2f and p_value <= %.2f against Gaussian references)",
                 ", ".join(f"{k.removeprefix('first_clustering_')} {v:.3f}"
                           for k, v in self.first_clustering.items()),
                 use, self.trusted_silhouette, NULL_P_VALUE)

    def network_agrees(self, trainer: L.Trainer | None = None) -> bool:
        """Whether clustering the bank of g reproduces the held clusters (NMI >= :data:`STABLE`):
        the network has learnt them, so handing over to the bank keeps them."""
        agrees = False
        if not _distributed(trainer) or trainer.is_global_zero:
            from sklearn.metrics import normalized_mutual_info_score

            own = self.method(self.bank, self.num_clusters, seed=self.seed)
            agrees = bool(normalized_mutual_info_score(self.assignments, own) >= STABLE)
        if _distributed(trainer):
            agrees = trainer.strategy.broadcast(agrees, src=0)
        return agrees

    def _dump(self, trainer: L.Trainer, tag: str) -> None:
        if not self.dump_rank_state:
            return
        folder = Path(trainer.default_root_dir) / "rank_state"
        folder.mkdir(parents=True, exist_ok=True)
        np.savez(folder / f"rank{trainer.global_rank}_{tag}.npz", bank=self.bank,
                 assignments=self.assignments, centroids=self.centroids)

    def metrics(self, labels: np.ndarray | None) -> dict[str, float]:
        """Cluster sizes and, when labels exist, NMI / ARI / Hungarian accuracy."""
        sizes = cluster_sizes(self.assignments, self.num_clusters)
        out = {"cluster/min_size": float(sizes.min()), "cluster/max_size": float(sizes.max()),
               "cluster/empty": float((sizes == 0).sum())}
        if labels is not None and (labels >= 0).all():
            out.update({f"cluster/{k}": v for k, v in
                        cluster_metrics(labels, self.assignments).items()})
        return out

    def separation(self) -> dict:
        """Whether the clusters are types, without labels (:mod:`distinct.cluster_evidence`):
        ``cluster_sizes``, the bank's cosine ``cluster_silhouette``, ``cluster_stability``
        (NMI between this clustering and the one before it), ``cluster_consensus`` (mean NMI
        with the clusterings of the last :data:`CONSENSUS_EPOCHS` epochs),
        ``cluster_view_agreement`` (NMI with the clustering of a bank from other point
        samples, computed when training ends), and ``clustered``: every figure named in
        ``clustered_thresholds`` at or above its threshold and no empty cluster;
        ``types_test`` names the test that decided (``all`` when every one passed)."""
        sizes = cluster_sizes(self.assignments, self.num_clusters)
        history = self.assignment_history
        figures = {
            "cluster_silhouette": bank_silhouette(self.bank, self.assignments, seed=self.seed),
            "cluster_stability": (float("nan") if self.previous_assignments is None else
                                  view_agreement(self.previous_assignments, self.assignments)),
            "cluster_consensus": consensus(self.assignments, history),
            "cluster_view_agreement": (float("nan") if self.view_assignments is None else
                                       view_agreement(self.assignments, self.view_assignments)),
        }
        verdict = types_verdict(figures, self.clustered_thresholds,
                                empty_clusters=int((sizes == 0).sum()))
        return {"cluster_sizes": sizes.tolist(), **figures, "clustered": verdict.has_types,
                "types_test": verdict.test, "types_figures": verdict.summary()}

    # ---------------------------------------------------------------- hooks
    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        dm = trainer.datamodule
        self.check_num_clusters(dm.num_shapes)
        dm.with_negative = "negative" in pl_module.clouds
        if self.bank is None:  # fresh run (a resumed one restored its bank)
            if self.init_bank == "descriptor":
                self.cluster_descriptor(dm.train_collection, pl_module.net.feature_dim,
                                        trainer)
                if self.hold_epochs == 0:  # not held: only reported; the run starts as
                    self.bank = self.random_bank(dm.num_shapes, pl_module.net.feature_dim)
            elif self.init_bank == "network":
                self.bank = self.compute_bank(trainer, pl_module)
            else:
                self.bank = self.random_bank(dm.num_shapes, pl_module.net.feature_dim)
        elif len(self.bank) != dm.num_shapes:
            raise ValueError(f"the checkpoint's memory bank has {len(self.bank)} shapes but the "
                             f"data has {dm.num_shapes}: resume with the same data config")
        if self.assignments is not None:
            pl_module.set_clusters(self.centroids, self.assignments)
            dm.train_set.set_assignments(self.assignments)

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        dm = trainer.datamodule
        dm.train_set.set_epoch(trainer.current_epoch)
        held = trainer.current_epoch < self.hold_epochs and self.assignments is not None
        if held and trainer.current_epoch > 0 and self.network_agrees(trainer):
            log.info("epoch %d: the bank's own clusters reproduce the first clustering: "
                     "re-clustering from g from now on", trainer.current_epoch)
            self.hold_epochs, held = trainer.current_epoch, False
        if self.assignments is None or (not held and
                                        trainer.current_epoch % self.every_n_epochs == 0):
            self.recluster(pl_module, trainer)
            dm.train_set.set_assignments(self.assignments)
        metrics = self.metrics(dm.train_collection.labels)
        self.history.append({"epoch": trainer.current_epoch, **metrics})
        for name, value in metrics.items():
            pl_module.log(name, value, on_step=False, on_epoch=True, batch_size=1,
                          sync_dist=True)  # identical on every rank under DDP
        tb = _tensorboard(trainer)
        if tb is not None:
            sizes = cluster_sizes(self.assignments, self.num_clusters)
            tb.add_histogram("cluster/sizes", np.repeat(np.arange(len(sizes)), sizes),
                             trainer.current_epoch)
            if self.embedding_every_n_epochs and \
                    trainer.current_epoch % self.embedding_every_n_epochs == 0:
                tb.add_figure("bank/pca", render_embedding(self.bank, self.assignments,
                                                           dm.train_collection.labels),
                              trainer.current_epoch)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.bank = self.compute_bank(trainer, pl_module)
        self._dump(trainer, f"epoch{trainer.current_epoch}")

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.current_epoch > self.hold_epochs or self.assignments is None:
            self.recluster(pl_module, trainer)  # the clustering of the final bank is reported
        dm = trainer.datamodule
        view = FixedSampleDataset(dm.train_collection, dm.num_points, seed=self.seed + 1)
        view_bank = self.compute_bank(trainer, pl_module, view)  # a collective under DDP
        if not _distributed(trainer) or trainer.is_global_zero:
            self.view_assignments = self.method(view_bank, self.num_clusters, seed=self.seed)
        self._dump(trainer, "final")
        tb = _tensorboard(trainer)
        if tb is not None:
            labels = trainer.datamodule.train_collection.labels
            names = trainer.datamodule.train_collection.names
            meta = [[n, str(c), str(labels[i]) if labels is not None else "-"]
                    for i, (n, c) in enumerate(zip(names, self.assignments, strict=True))]
            tb.add_embedding(torch.from_numpy(self.bank), metadata=meta,
                             metadata_header=["name", "cluster", "label"],
                             global_step=trainer.current_epoch, tag="memory_bank")

    # ---------------------------------------------------------------- checkpointing
    def state_dict(self) -> dict:
        def as_t(a):
            return (None if a is None else torch.from_numpy(np.asarray(a)))
        return {"bank": as_t(self.bank), "assignments": as_t(self.assignments),
                "centroids": as_t(self.centroids), "num_clusters": self.num_clusters,
                "previous_assignments": as_t(self.previous_assignments),
                "hold_epochs": self.hold_epochs,
                "assignment_history": [as_t(h) for h in self.assignment_history],
                "first_clustering": {k: float(v) for k, v in self.first_clustering.items()}}

    def load_state_dict(self, state_dict: dict) -> None:
        def as_np(t):
            return (None if t is None else t.cpu().numpy())
        if state_dict.get("num_clusters", self.num_clusters) != self.num_clusters:
            raise ValueError(f"checkpoint was trained with data.num_clusters="
                             f"{state_dict['num_clusters']}, config asks {self.num_clusters}")
        self.bank = as_np(state_dict["bank"])
        self.assignments = as_np(state_dict["assignments"])
        self.centroids = as_np(state_dict["centroids"])
        # a resumed run keeps the hand-over point and reports the same first clustering
        self.previous_assignments = as_np(state_dict.get("previous_assignments"))
        self.hold_epochs = int(state_dict.get("hold_epochs", self.hold_epochs))
        self.first_clustering = dict(state_dict.get("first_clustering", {}))
        self.assignment_history = [as_np(h) for h in state_dict.get("assignment_history", [])]


def run_checkpoint(dirpath: str | Path, every_n_epochs: int = 1,
                   keep_all: bool = False) -> ModelCheckpoint:
    """The run's checkpointing: ``last.ckpt`` (re)written at the end of every
    ``every_n_epochs``-th epoch, so a killed run resumes from it, and when training ends;
    never on an exception, so a NaN state cannot overwrite the last good one.
    ``keep_all``: also keep ``epoch<NNN>.ckpt`` of every checkpointed epoch."""
    return ModelCheckpoint(dirpath=dirpath, filename="epoch{epoch:03d}" if keep_all else "last",
                           auto_insert_metric_name=False, enable_version_counter=False,
                           save_top_k=-1 if keep_all else 1, save_last=True,
                           every_n_epochs=int(every_n_epochs))


class RNGStateCallback(Callback):
    """Stores the Python, NumPy and torch (CPU + CUDA) RNG states in every checkpoint.

    Restoring them on resume makes a resumed run draw the same dropout masks (and any other
    global random numbers) as an uninterrupted one. Everything is a tensor or a plain
    number, so checkpoints stay loadable with ``torch.load(weights_only=True)``.
    """

    def state_dict(self) -> dict:
        kind, keys, pos, has_gauss, cached = np.random.get_state()
        version, internal, gauss = random.getstate()
        state = {"torch": torch.get_rng_state(),
                 "numpy": {"kind": kind, "keys": torch.from_numpy(keys.astype(np.int64)),
                           "pos": int(pos), "has_gauss": int(has_gauss), "cached": float(cached)},
                 "python": {"version": version, "internal": list(internal), "gauss": gauss}}
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            state["cuda"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state_dict: dict) -> None:
        torch.set_rng_state(state_dict["torch"])
        n = state_dict["numpy"]
        np.random.set_state((n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"],
                             n["has_gauss"], n["cached"]))
        p = state_dict["python"]
        random.setstate((p["version"], tuple(p["internal"]), p["gauss"]))
        if "cuda" in state_dict and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state_dict["cuda"])


class EpochSummaryCallback(Callback):
    """One log line per epoch: losses, cluster metrics, time."""

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._t0 = time.perf_counter()

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        m = trainer.callback_metrics
        parts = [f"epoch {trainer.current_epoch + 1}/{trainer.max_epochs}"]
        for key in sorted(m):
            if key.startswith(("train/", "cluster/nmi", "cluster/cluster_acc", "cluster/min")):
                parts.append(f"{key.split('/')[-1]} {float(m[key]):.4f}")
        parts.append(f"{time.perf_counter() - getattr(self, '_t0', time.perf_counter()):.1f}s")
        if trainer.is_global_zero:
            log.info(" | ".join(parts))


class DistinctivenessRenderCallback(Callback):
    """Every few epochs, render a few fixed shapes coloured by the network's d into
    TensorBoard; :meth:`render_final` draws the final report's d (of its rule) at the end."""

    def __init__(self, every_n_epochs: int = 5, num_shapes: int = 4, reduce: str = "max"):
        self.every_n_epochs = int(every_n_epochs)
        self.num_shapes = int(num_shapes)
        self.reduce = reduce

    def _render(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        tb = _tensorboard(trainer)
        if tb is None or self.every_n_epochs <= 0:
            return
        dm = trainer.datamodule
        ds = dm.eval_set or dm.bank_set
        n = min(self.num_shapes, len(ds))
        # spread over the collection so several types appear
        idx = np.linspace(0, len(ds) - 1, n).round().astype(int)
        points = np.stack([ds[int(i)]["points"].numpy() for i in idx])
        # the network rule with this epoch's clusters (the final clustering does not exist yet)
        recluster = next((c for c in trainer.callbacks if isinstance(c, ReclusterCallback)
                          and c.centroids is not None), None)
        clustering = None if recluster is None else Clustering(centroids=recluster.centroids)
        reduce = self.reduce if clustering is not None or self.reduce != "contrast" else "max"
        res = Scorer(pl_module.net, ScoreSettings(reduce=reduce), clustering,
                     device=pl_module.device).score(points)
        for k, i in enumerate(idx):
            fig = render_point_views(points[k], res["d"][k], title=ds.collection.names[i])
            tb.add_figure(f"distinctiveness/{ds.collection.names[i]}", fig,
                          trainer.current_epoch)

    def render_final(self, trainer: L.Trainer, arrays: dict, rule: str) -> None:
        """Render the final report's d (``arrays``: ``points``, ``d``, ``names``) of a few
        shapes, spread over the collection, as ``final_d/<name>`` images and as coloured
        point clouds of TensorBoard's mesh plugin, ``final_d_3d/<name>``."""
        tb = _tensorboard(trainer)
        if tb is None or self.num_shapes <= 0:
            return
        n = min(self.num_shapes, len(arrays["points"]))
        for i in np.linspace(0, len(arrays["points"]) - 1, n).round().astype(int):
            name = str(arrays["names"][i])
            fig = render_point_views(arrays["points"][i], arrays["d"][i],
                                     title=f"{name}: d ({rule})")
            tb.add_figure(f"final_d/{name}", fig, trainer.current_epoch)
            add_point_clouds(tb, "final_d_3d", arrays["points"][i][None], arrays["d"][i][None],
                             [name], trainer.current_epoch)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        last = trainer.current_epoch + 1 == trainer.max_epochs
        if self.every_n_epochs > 0 and ((trainer.current_epoch + 1) % self.every_n_epochs == 0
                                        or last):
            self._render(trainer, pl_module)


class BatchNormMomentumScheduler(Callback):
    """The code's BatchNorm schedule: TF decay from ``initial_decay`` up to ``final_decay``.

    ``decay = min(final_decay, 1 - (1 - initial_decay) * decay_rate ** floor(samples /
    decay_samples))`` with ``samples = step * samples_per_step``; PyTorch momentum is
    ``1 - decay`` (0.5 at the start, 0.01 at the end). Applied to every BatchNorm of the net.
    """

    def __init__(
        self,
        samples_per_step: int,
        initial_decay: float = 0.5,
        final_decay: float = 0.99,
        decay_rate: float = 0.5,
        decay_samples: int = 200_000,
    ) -> None:
        self.samples_per_step = int(samples_per_step)
        self.initial_decay, self.final_decay = float(initial_decay), float(final_decay)
        self.decay_rate, self.decay_samples = float(decay_rate), int(decay_samples)

    def momentum(self, step: int) -> float:
        """PyTorch BatchNorm momentum at optimiser step ``step``."""
        k = (step * self.samples_per_step) // self.decay_samples
        decay = min(self.final_decay, 1.0 - (1.0 - self.initial_decay) * self.decay_rate**k)
        return 1.0 - decay

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule,
                             batch: object, batch_idx: int) -> None:
        m = self.momentum(trainer.global_step)
        for module in pl_module.modules():
            if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                module.momentum = m
