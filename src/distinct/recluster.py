"""The memory bank of shape features and its re-clustering: :class:`ReclusterCallback`."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback

from distinct.bank import compute_bank, random_bank
from distinct.bank_tensorboard import log_bank_embedding, log_bank_epoch
from distinct.cluster_evidence import agreement
from distinct.cluster_quality import (
    CONSENSUS_EPOCHS,
    cluster_summary,
    resolve_thresholds,
    separation_figures,
)
from distinct.clustering import bank_silhouette, unit_centroids
from distinct.data.triplets import FixedSampleDataset
from distinct.ddp import distributed, rank_zero_result, tensorboard
from distinct.first_clusters import (
    HOLD,
    RELEASE,
    HoldRule,
    descriptor_clusters,
    first_clustering_figures,
    keeps_handed_over,
    log_first_clustering,
    log_hold_decision,
    place_uncertain,
    trusted,
    uncertain_shapes,
)

log = logging.getLogger(__name__)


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
        descriptor_null: the first clusters' test against data without types, ``null(embedding,
            C, cluster=, labels=, seed=) -> {"statistic", "p_value", ...}`` (default:
            :func:`~distinct.cluster_evidence.null_silhouette_test`).
        trusted_silhouette: with ``init_bank="descriptor"``, first clusters that separate
            the descriptor at least this well (Euclidean silhouette) and pass
            ``descriptor_null`` are trusted: held (:meth:`hold_decision`) until the bank's
            own clusters reproduce them or, with ``release_silhouette``, are other clear
            types; a run that ends while they are held reports them. Untrusted first
            clusters are only reported and the run starts from the random bank.
        release_silhouette: :class:`~distinct.first_clusters.HoldRule`'s (None: never).
        core_silhouette: held first clusters give no cluster target to the shapes
            :func:`~distinct.first_clusters.uncertain_shapes` finds with it and place them by
            g every epoch (:func:`~distinct.first_clusters.place_uncertain`; None: none).
        guard_hand_over: a margin: keep handed-over first clusters against a re-clustering
            the descriptor supports more than this less (:meth:`keep_supported`; None: never).
        bank_batch_size: clouds per forward pass during the bank refresh.
        embedding_every_n_epochs: period of the bank PCA image in TensorBoard (0 = never).
        seed: seeds the random bank and the clustering.
        clustered_thresholds: the figures of :meth:`separation` a run must reach to count
            as clustered, ``{figure: threshold}`` (one of
            :data:`~distinct.cluster_quality.CLUSTER_FIGURES`; default: silhouette
            :data:`~distinct.cluster_quality.SEPARATED`, stability
            :data:`~distinct.cluster_quality.STABLE`).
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
        descriptor_null: Callable[..., dict] | None = None,
        trusted_silhouette: float = 1.0,
        release_silhouette: float | None = None,
        core_silhouette: float | None = None,
        guard_hand_over: float | None = None,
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
        self.descriptor_null = descriptor_null
        self.hold_epochs = 0  # epochs the first clusters are trained (trusted: the run's)
        self.hold_rule = HoldRule(release_silhouette)
        self.guard_hand_over = guard_hand_over
        self.core_silhouette = core_silhouette
        self.uncertain: np.ndarray | None = None  # held shapes without a cluster target
        self.trusted_silhouette = float(trusted_silhouette)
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
        self.clustered_thresholds = resolve_thresholds(clustered_thresholds)
        self.bank: np.ndarray | None = None
        self.assignments: np.ndarray | None = None
        self.centroids: np.ndarray | None = None
        self.history: list[dict[str, float]] = []
        self.assignment_history: list[np.ndarray] = []
        self.view_assignments: np.ndarray | None = None
        self.descriptor_embedding: np.ndarray | None = None  # init_bank=descriptor's

    # ---------------------------------------------------------------- helpers
    def check_num_clusters(self, num_shapes: int) -> None:
        """Clear error before training when C is impossible for the data."""
        if self.num_clusters < 2:
            raise ValueError(f"num_clusters must be >= 2, got {self.num_clusters}")
        if self.num_clusters > num_shapes:
            raise ValueError(f"num_clusters={self.num_clusters} is larger than the "
                             f"number of training shapes ({num_shapes})")

    def compute_bank(self, trainer: L.Trainer, pl_module: L.LightningModule,
                     clouds: FixedSampleDataset | None = None) -> np.ndarray:
        """:func:`~distinct.bank.compute_bank` with ``bank_batch_size`` (a collective)."""
        return compute_bank(trainer, pl_module, clouds, self.bank_batch_size)

    def recluster(self, pl_module: L.LightningModule | None = None,
                  trainer: L.Trainer | None = None) -> None:
        """Cluster the current bank and publish assignments + centroids.

        Under DDP only rank 0 clusters; the result is broadcast to the other ranks.
        """
        assert self.bank is not None

        def clustered() -> tuple[np.ndarray, np.ndarray]:
            assignments = self.keep_supported(self.method(self.bank, self.num_clusters,
                                                          seed=self.seed))
            return assignments, unit_centroids(self.bank, assignments, self.num_clusters)
        result = rank_zero_result(trainer, clustered)
        self.previous_assignments = self.assignments
        if self.assignments is not None:
            self.assignment_history = [*self.assignment_history,
                                       self.assignments][-CONSENSUS_EPOCHS:]
        self.assignments, self.centroids = result
        if pl_module is not None:
            pl_module.set_clusters(self.centroids, self.assignments)

    def keep_supported(self, assignments: np.ndarray) -> np.ndarray:
        """``assignments``, or with ``guard_hand_over`` after a hand-over the current clusters
        where :func:`~distinct.first_clusters.keeps_handed_over` keeps them."""
        guarded = (self.guard_hand_over is not None and self.assignments is not None
                   and self.first_clustering.get("first_clustering_released") == 0.0)
        if guarded and keeps_handed_over(assignments, self.assignments, self.descriptor_reference(),
                                         float(self.guard_hand_over), self.seed):
            return self.assignments
        return assignments

    def cluster_descriptor(self, collection, feature_dim: int, trainer: L.Trainer) -> None:
        """First clusters from the training-free descriptor of the training pools
        (:func:`~distinct.first_clusters.descriptor_clusters`), held until the bank reproduces
        them (at most the run) when :func:`~distinct.first_clusters.trusted`.

        The centroids the cluster loss pulls each cluster's g towards are orthonormal random
        directions of the g space; the bank holds the descriptor until the first refresh
        replaces it with g.
        """
        self.bank, self.assignments, self.centroids, null = rank_zero_result(
            trainer, lambda: descriptor_clusters(self.descriptor, self.descriptor_method,
                                                 collection.points, self.num_clusters,
                                                 feature_dim, self.seed, self.descriptor_null))
        self.descriptor_embedding = self.bank  # the bank until its first refresh
        self.first_clustering = first_clustering_figures(
            cluster_summary(self.assignments, self.num_clusters, collection.labels), null)
        # trusted only when they also beat the null of a collection without types
        if trusted(null, self.trusted_silhouette):
            # clear types: the network is given time to learn them rather than losing
            # them to the clustering of a bank that has not (docs/RESULTS.md)
            self.hold_epochs = trainer.max_epochs
            if self.core_silhouette is not None:
                self.uncertain = uncertain_shapes(self.bank, self.assignments,
                                                  self.core_silhouette)
                self.first_clustering["first_clustering_uncertain"] = float(self.uncertain.sum())
        log_first_clustering(self.first_clustering, self.hold_epochs, self.trusted_silhouette)
        if self.hold_epochs:  # held: 1 once the network's own clear types release them
            self.first_clustering["first_clustering_released"] = 0.0

    def hold_decision(self, trainer: L.Trainer | None = None) -> str:
        """Whether held first clusters are handed over to the bank, released or still held
        (:meth:`~distinct.first_clusters.HoldRule.decide` on the bank's own clusters)."""
        def decide() -> str:
            own = np.asarray(self.method(self.bank, self.num_clusters, seed=self.seed))
            decision, figures = self.hold_rule.decide(self.bank, own, self.assignments,
                                                      self.num_clusters, self.seed)
            log_hold_decision(trainer.current_epoch if trainer else -1, decision, figures)
            return decision
        return rank_zero_result(trainer, decide)

    def held_to_the_end(self, trainer: L.Trainer | None = None) -> None:
        """First clusters held to the end are reported; their stability is the NMI with the
        final bank's own clustering: whether the network has learnt them."""
        own = rank_zero_result(trainer, lambda: np.asarray(
            self.method(self.bank, self.num_clusters, seed=self.seed)))
        self.previous_assignments = own
        log.info("first clusters held to the end: the final bank's own clusters reproduce "
                 "them at NMI %.3f (cluster_stability)", agreement(own, self.assignments))

    def _dump(self, trainer: L.Trainer, tag: str) -> None:
        if not self.dump_rank_state:
            return
        folder = Path(trainer.default_root_dir) / "rank_state"
        folder.mkdir(parents=True, exist_ok=True)
        np.savez(folder / f"rank{trainer.global_rank}_{tag}.npz", bank=self.bank,
                 assignments=self.assignments, centroids=self.centroids)

    def metrics(self, labels: np.ndarray | None) -> dict[str, float]:
        """Cluster sizes and, when labels exist, NMI / ARI / Hungarian accuracy
        (:func:`~distinct.cluster_quality.cluster_summary`); without labels, the bank's
        silhouette and, after the first, the NMI with the clustering before."""
        out = cluster_summary(self.assignments, self.num_clusters, labels)
        out["cluster/silhouette"] = bank_silhouette(self.bank, self.assignments, seed=self.seed)
        if self.previous_assignments is not None:
            out["cluster/stability"] = agreement(self.previous_assignments, self.assignments)
        return out

    def separation(self) -> dict:
        """Whether the clusters are types, without labels
        (:func:`~distinct.cluster_quality.separation_figures`): stability against the
        clustering before this one, consensus with those of the last
        :data:`~distinct.cluster_quality.CONSENSUS_EPOCHS` epochs, view agreement with the
        clustering of a bank from other point samples (computed when training ends), and
        the verdict ``clustered`` on ``clustered_thresholds``."""
        return separation_figures(self.bank, self.assignments, self.num_clusters,
                                  self.clustered_thresholds, self.previous_assignments,
                                  self.assignment_history, self.view_assignments, self.seed,
                                  self.descriptor_reference())

    def descriptor_reference(self) -> tuple[np.ndarray, float] | None:
        """The descriptor embedding of the first clusters and their silhouette in it, which
        the descriptor support is measured against (None without ``init_bank=descriptor``)."""
        if self.descriptor_embedding is None:
            return None
        return self.descriptor_embedding, self.first_clustering["first_clustering_silhouette"]

    def check_types(self, trainer: L.Trainer | None = None,
                    thresholds: dict[str, float] | None = None) -> dict:
        """The verdict on the clusters of the current bank as the next re-clustering would make
        them (:meth:`separation` of that clustering, against this epoch's and the earlier
        ones, on ``thresholds``, default ``clustered_thresholds``), with that clustering as
        ``assignments``; the bank is unchanged. Rank 0 decides and broadcasts under DDP."""
        def verdict() -> dict:
            assignments = self.method(self.bank, self.num_clusters, seed=self.seed)
            history = [*self.assignment_history, *([] if self.assignments is None else
                                                   [self.assignments])][-CONSENSUS_EPOCHS:]
            result = separation_figures(self.bank, assignments, self.num_clusters,
                                        thresholds or self.clustered_thresholds,
                                        self.assignments, history, seed=self.seed,
                                        descriptor=self.descriptor_reference())
            return {**result, "assignments": np.asarray(assignments)}
        return rank_zero_result(trainer, verdict)

    # ---------------------------------------------------------------- hooks
    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        dm = trainer.datamodule
        self.check_num_clusters(dm.num_shapes)
        dm.with_negative = "negative" in pl_module.clouds
        if self.bank is None:  # fresh run (a resumed one restored its bank)
            if self.init_bank == "descriptor":
                self.cluster_descriptor(dm.train_collection, pl_module.net.feature_dim,
                                        trainer)
            if self.init_bank == "network":
                self.bank = self.compute_bank(trainer, pl_module)
            elif self.hold_epochs == 0:  # random, or first clusters only reported
                self.bank = random_bank(dm.num_shapes, pl_module.net.feature_dim, self.seed)
        elif len(self.bank) != dm.num_shapes:
            raise ValueError(f"the checkpoint's memory bank has {len(self.bank)} shapes but the "
                             f"data has {dm.num_shapes}: resume with the same data config")
        if self.assignments is not None:
            pl_module.set_clusters(self.centroids, self.assignments, self.uncertain)
            dm.train_set.set_assignments(self.assignments)

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        dm = trainer.datamodule
        dm.train_set.set_epoch(trainer.current_epoch)
        held = trainer.current_epoch < self.hold_epochs and self.assignments is not None
        decision = self.hold_decision(trainer) if held and trainer.current_epoch > 0 else HOLD
        if decision != HOLD:
            self.hold_epochs, held = trainer.current_epoch, False
            self.first_clustering["first_clustering_released"] = float(decision == RELEASE)
            self.uncertain = None
        elif held and self.uncertain is not None and trainer.current_epoch > 0:
            self.assignments = place_uncertain(self.bank, self.centroids, self.assignments,
                                               self.uncertain)
            pl_module.set_clusters(self.centroids, self.assignments, self.uncertain)
            dm.train_set.set_assignments(self.assignments)
        if self.assignments is None or (not held and
                                        trainer.current_epoch % self.every_n_epochs == 0):
            self.recluster(pl_module, trainer)
            dm.train_set.set_assignments(self.assignments)
        metrics = self.metrics(dm.train_collection.labels)
        self.history.append({"epoch": trainer.current_epoch, **metrics})
        for name, value in metrics.items():
            pl_module.log(name, value, on_step=False, on_epoch=True, batch_size=1,
                          sync_dist=True)  # identical on every rank under DDP
        tb = tensorboard(trainer)
        if tb is not None:
            log_bank_epoch(tb, trainer.current_epoch, self.bank, self.assignments,
                           self.num_clusters, dm.train_collection.labels,
                           self.embedding_every_n_epochs)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.bank = self.compute_bank(trainer, pl_module)
        self._dump(trainer, f"epoch{trainer.current_epoch}")

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.current_epoch > self.hold_epochs or self.assignments is None:
            self.recluster(pl_module, trainer)  # the clustering of the final bank is reported
        else:
            self.held_to_the_end(trainer)
        dm = trainer.datamodule
        view = FixedSampleDataset(dm.train_collection, dm.num_points, seed=self.seed + 1)
        view_bank = self.compute_bank(trainer, pl_module, view)  # a collective under DDP
        if not distributed(trainer) or trainer.is_global_zero:
            self.view_assignments = self.method(view_bank, self.num_clusters, seed=self.seed)
        self._dump(trainer, "final")
        tb = tensorboard(trainer)
        if tb is not None:
            log_bank_embedding(tb, trainer.current_epoch, self.bank, self.assignments,
                               dm.train_collection.names, dm.train_collection.labels)

    # ---------------------------------------------------------------- checkpointing
    def state_dict(self) -> dict:
        def as_t(a):
            return (None if a is None else torch.from_numpy(np.asarray(a)))
        return {"bank": as_t(self.bank), "assignments": as_t(self.assignments),
                "centroids": as_t(self.centroids), "num_clusters": self.num_clusters,
                "previous_assignments": as_t(self.previous_assignments),
                "hold_epochs": self.hold_epochs,
                "assignment_history": [as_t(h) for h in self.assignment_history],
                "own_history": [as_t(h) for h in self.hold_rule.own_history],
                "descriptor_embedding": as_t(self.descriptor_embedding),
                "uncertain": as_t(self.uncertain),
                "first_clustering": {k: float(v) for k, v in self.first_clustering.items()}}

    def load_state_dict(self, state_dict: dict) -> None:
        def as_np(t):
            return (None if t is None else t.cpu().numpy())
        if state_dict.get("num_clusters", self.num_clusters) != self.num_clusters:
            raise ValueError(f"checkpoint was trained with num_clusters="
                             f"{state_dict['num_clusters']}, config asks {self.num_clusters}")
        self.bank = as_np(state_dict["bank"])
        self.assignments = as_np(state_dict["assignments"])
        self.centroids = as_np(state_dict["centroids"])
        # a resumed run keeps the hand-over point and reports the same first clustering
        self.previous_assignments = as_np(state_dict.get("previous_assignments"))
        self.hold_epochs = int(state_dict.get("hold_epochs", self.hold_epochs))
        self.first_clustering = dict(state_dict.get("first_clustering", {}))
        self.assignment_history = [as_np(h) for h in state_dict.get("assignment_history", [])]
        self.hold_rule.own_history = [as_np(h) for h in state_dict.get("own_history", [])]
        self.descriptor_embedding = as_np(state_dict.get("descriptor_embedding"))
        self.uncertain = as_np(state_dict.get("uncertain"))

