"""ReclusterCallback: bank life cycle, hand-over of clusters, checkpoint state."""

from __future__ import annotations

import functools

import lightning as L
import numpy as np
import pytest
import torch
from sklearn.metrics import normalized_mutual_info_score

from distinct.cluster_quality import CONSENSUS_EPOCHS, descriptor_support
from distinct.clustering import agglomerative, kmeans
from distinct.data.augment import NoAugmentation
from distinct.data.datamodule import ShapeDataModule
from distinct.data.sources import load_synthetic
from distinct.descriptors import occupancy_embedding
from distinct.evaluation.metrics import hungarian_accuracy
from distinct.first_clusters import (
    HAND_OVER,
    HOLD,
    RELEASE,
    HoldRule,
    place_uncertain,
    uncertain_shapes,
)
from distinct.losses import JointLoss
from distinct.models.attention import CBAMAttention
from distinct.models.backbones import PointNetBackbone
from distinct.models.network import DistinctNet
from distinct.module import DistinctModule
from distinct.recluster import ReclusterCallback


class Recorder(L.Callback):
    """Records what the module and dataset saw during each epoch."""

    def __init__(self, recluster):
        self.recluster = recluster
        self.seen = []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        ds = trainer.datamodule.train_set
        self.seen.append({
            "epoch": trainer.current_epoch,
            "module_assign": pl_module.assignments.cpu().numpy().copy(),
            "callback_assign": self.recluster.assignments.copy(),
            "dataset_assign": ds.negatives.assignments.copy(),
            "batch_index": batch["index"].numpy(),
            "neg_index": batch["neg_index"].numpy(),
            "bank": self.recluster.bank.copy(),
            "centroids": pl_module.centroids.cpu().numpy(),
        })


def make(tmp_path, epochs=2, init_bank="random", precision="32-true", num_clusters=3,
         **recluster_kwargs):
    col = load_synthetic("airplanes", num_shapes=12, pool_size=256, seed=0)
    dm = ShapeDataModule(col, num_points=128, batch_size=4, augmentation=NoAugmentation())
    net = DistinctNet(PointNetBackbone(out_channels=16, local_mlp=[16], global_mlp=[32],
                                       seg_mlp=[32]), CBAMAttention(16))
    module = DistinctModule(net, JointLoss(), functools.partial(torch.optim.Adam, lr=1e-3))
    rc = ReclusterCallback(num_clusters=num_clusters,
                           method=functools.partial(kmeans, n_init=2), init_bank=init_bank,
                           **recluster_kwargs)
    rec = Recorder(rc)
    trainer = L.Trainer(max_epochs=epochs, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False,
                        accelerator="cpu", precision=precision, default_root_dir=tmp_path,
                        callbacks=[rc, rec])
    return trainer, module, dm, rc, rec


def test_bank_clusters_are_handed_over_and_refreshed(tmp_path):
    trainer, module, dm, rc, rec = make(tmp_path)
    trainer.fit(module, datamodule=dm)
    for s in rec.seen:
        # module, dataset and callback agree on the clusters in every batch
        assert np.array_equal(s["module_assign"], s["callback_assign"])
        assert np.array_equal(s["dataset_assign"], s["callback_assign"])
        # negatives come from another cluster
        a = s["callback_assign"]
        assert (a[s["neg_index"]] != a[s["batch_index"]]).all()
        assert np.allclose(np.linalg.norm(s["centroids"], axis=1), 1, atol=1e-5)
    first = [s for s in rec.seen if s["epoch"] == 0][0]
    second = [s for s in rec.seen if s["epoch"] == 1][0]
    # epoch 0 starts from random unit vectors, epoch 1 from the network's refreshed bank
    assert np.allclose(np.linalg.norm(first["bank"], axis=1), 1, atol=1e-5)
    assert not np.allclose(first["bank"], second["bank"])
    expected = module.net.eval()(torch.from_numpy(dm.bank_set.all_points()))["g"]
    assert np.allclose(rc.bank, expected.detach().numpy(), atol=1e-4)  # final bank = eval pass


def test_network_initialised_bank(tmp_path):
    import copy

    trainer, module, dm, rc, rec = make(tmp_path, epochs=1, init_bank="network")
    initial = copy.deepcopy(module.net).eval()
    expected = initial(torch.from_numpy(dm.bank_set.all_points()))["g"].detach().numpy()
    trainer.fit(module, datamodule=dm)
    assert np.allclose(rec.seen[0]["bank"], expected, atol=1e-4)


def trust_every_first_clustering(monkeypatch):
    import distinct.first_clusters as first_clusters

    monkeypatch.setattr(first_clusters, "NULL_P_VALUE", 1.0)
    return {"trusted_silhouette": -1.0}


def test_descriptor_first_clustering_is_held_then_the_bank_takes_over(tmp_path, monkeypatch):
    """init_bank=descriptor with trusted first clusters: they are the descriptor's (here the
    two airplane types, which its occupancy grids separate), trained with orthonormal
    centroids until the bank reproduces them; then the bank of g is clustered as usual."""
    descriptor = functools.partial(occupancy_embedding, resolution=8, sigma=0.5, dims=4)
    trainer, module, dm, rc, rec = make(tmp_path, epochs=4, init_bank="descriptor",
                                        num_clusters=2, descriptor=descriptor,
                                        descriptor_method=agglomerative,
                                        **trust_every_first_clustering(monkeypatch))
    asked = []
    rc.hold_decision = lambda trainer: asked.append(trainer.current_epoch) or \
        (HAND_OVER if trainer.current_epoch == 2 else HOLD)
    trainer.fit(module, datamodule=dm)
    assert asked == [1, 2]  # asked at every held epoch after the first
    assert rc.hold_epochs == 2
    labels = dm.train_collection.labels
    first = [s for s in rec.seen if s["epoch"] == 0][0]
    held = [s for s in rec.seen if s["epoch"] == 1][0]
    after = [s for s in rec.seen if s["epoch"] == 2][0]
    assert hungarian_accuracy(labels, first["callback_assign"]) == 1.0
    assert rc.first_clustering["first_clustering_nmi"] == pytest.approx(1.0)
    assert rc.first_clustering["first_clustering_released"] == 0.0  # handed over
    np.testing.assert_allclose(first["centroids"] @ first["centroids"].T, np.eye(2), atol=1e-5)
    assert np.array_equal(held["callback_assign"], first["callback_assign"])  # held
    assert np.array_equal(held["centroids"], first["centroids"])
    expected = functools.partial(kmeans, n_init=2)(after["bank"], 2, seed=0)  # epoch 1 g
    assert np.array_equal(after["callback_assign"], expected)
    sep = rc.separation()
    assert sep["cluster_sizes"] == np.bincount(rc.assignments, minlength=2).tolist()
    assert -1.0 <= sep["cluster_silhouette"] <= 1.0 and 0.0 <= sep["cluster_stability"] <= 1.0


def test_uncertain_shapes_have_a_negative_silhouette_and_every_cluster_keeps_one():
    # 1-D: cluster 0 at 0, 0.1, 0.2; cluster 1 at 1.0, 1.1 and a stray at 0.25.
    # the stray: a = mean(0.75, 0.85) = 0.8, b = mean(0.25, 0.15, 0.05) = 0.15 -> s < 0
    embedding = np.array([[0.0], [0.1], [0.2], [1.0], [1.1], [0.25]])
    assignments = np.array([0, 0, 0, 1, 1, 1])
    assert uncertain_shapes(embedding, assignments, 0.0).tolist() == [False] * 5 + [True]
    # a threshold above every silhouette: each cluster keeps its most certain shape, 0.1
    # (a = 0.1, b = mean(0.9, 1.0, 0.15)) and 1.0 (a = mean(0.1, 0.75), b = 0.9; 1.1: 0.525)
    everything = uncertain_shapes(embedding, assignments, 1.0)
    assert everything.tolist() == [True, False, True, False, True, True]
    assert not uncertain_shapes(embedding, np.zeros(6, dtype=int), 0.0).any()


def test_uncertain_shapes_join_the_centroid_their_g_is_nearest():
    bank = np.array([[1.0, 0.0], [0.0, 1.0], [0.6, 0.8], [0.8, 0.6]])
    centroids = np.array([[1.0, 0.0], [0.0, 1.0]])
    uncertain = np.array([False, False, True, True])
    placed = place_uncertain(bank, centroids, np.array([1, 0, 0, 1]), uncertain)
    assert placed.tolist() == [1, 0, 1, 0]  # certain shapes keep their first cluster


def test_held_first_clusters_give_uncertain_shapes_no_cluster_target(tmp_path, monkeypatch):
    """core_silhouette: while held, the module's targets are -1 for the uncertain shapes and
    the callback's (and the negatives') clusters place them by g; after the hand-over every
    shape has a target again; the mask survives a checkpoint."""
    descriptor = functools.partial(occupancy_embedding, resolution=8, sigma=0.5, dims=4)
    trainer, module, dm, rc, rec = make(tmp_path, epochs=3, init_bank="descriptor",
                                        num_clusters=2, descriptor=descriptor,
                                        descriptor_method=agglomerative, core_silhouette=0.99,
                                        **trust_every_first_clustering(monkeypatch))
    rc.hold_decision = lambda trainer: HAND_OVER if trainer.current_epoch == 2 else HOLD
    trainer.fit(module, datamodule=dm)
    uncertain = uncertain_shapes(rc.descriptor_embedding,
                                 [s for s in rec.seen if s["epoch"] == 0][0]["callback_assign"],
                                 0.99)
    assert 0 < uncertain.sum() < len(uncertain) - 1
    assert rc.first_clustering["first_clustering_uncertain"] == uncertain.sum()
    for s in rec.seen:
        if s["epoch"] < 2:  # held
            assert (s["module_assign"][uncertain] == -1).all()
            assert np.array_equal(s["module_assign"][~uncertain],
                                  s["callback_assign"][~uncertain])
        else:
            assert np.array_equal(s["module_assign"], s["callback_assign"])
        assert np.array_equal(s["dataset_assign"], s["callback_assign"])
    held = [s for s in rec.seen if s["epoch"] == 1][0]
    expected = place_uncertain(held["bank"], held["centroids"],
                               [s for s in rec.seen if s["epoch"] == 0][0]["callback_assign"],
                               uncertain)
    assert np.array_equal(held["callback_assign"], expected)  # placed by the epoch-0 g
    assert rc.uncertain is None  # handed over
    restored = ReclusterCallback(num_clusters=2, method=kmeans)
    rc.uncertain = uncertain
    restored.load_state_dict(rc.state_dict())
    assert np.array_equal(restored.uncertain, uncertain)


def test_a_core_without_uncertain_shapes_trains_as_holding_every_first_cluster(tmp_path,
                                                                             monkeypatch):
    """core_silhouette below every silhouette marks no shape: the run is the run without a
    core, batch for batch (so runs whose first clusters have no uncertain shape stand for
    both settings)."""
    descriptor = functools.partial(occupancy_embedding, resolution=8, sigma=0.5, dims=4)
    seen = {}
    for core in (None, -2.0):
        torch.manual_seed(0)
        trainer, module, dm, rc, rec = make(tmp_path / str(core), epochs=3,
                                            init_bank="descriptor", num_clusters=2,
                                            descriptor=descriptor,
                                            descriptor_method=agglomerative,
                                            core_silhouette=core,
                                            **trust_every_first_clustering(monkeypatch))
        trainer.fit(module, datamodule=dm)
        seen[core] = rec.seen
    assert len(seen[None]) == len(seen[-2.0])
    for a, b in zip(seen[None], seen[-2.0], strict=True):
        for key in ("module_assign", "callback_assign", "neg_index", "bank", "centroids"):
            np.testing.assert_array_equal(a[key], b[key])


def test_descriptor_without_hold_starts_from_the_random_bank(tmp_path):
    """Untrusted first clusters are only reported; the first epoch trains on
    the clusters of the random bank, exactly as init_bank=random (the descriptor's
    embedding, of another width, must never be clustered as if it were g)."""
    descriptor = functools.partial(occupancy_embedding, resolution=8, sigma=0.5, dims=4)
    runs = {}
    for init_bank in ("descriptor", "random"):
        torch.manual_seed(0)
        trainer, module, dm, rc, rec = make(tmp_path / init_bank, epochs=1, init_bank=init_bank,
                                            num_clusters=2, descriptor=descriptor)
        trainer.fit(module, datamodule=dm)
        runs[init_bank] = (rec.seen[0], rc)
    first, rc = runs["descriptor"]
    random_first, _ = runs["random"]
    np.testing.assert_array_equal(first["bank"], random_first["bank"])
    np.testing.assert_array_equal(first["callback_assign"], random_first["callback_assign"])
    assert first["bank"].shape[1] == 16  # g's width, not the descriptor's
    assert "first_clustering_nmi" in rc.first_clustering  # still reported


@pytest.mark.parametrize("decision", [HAND_OVER, RELEASE])
def test_hold_ends_once_the_bank_reproduces_the_first_clusters_or_they_are_released(
        tmp_path, monkeypatch, decision):
    descriptor = functools.partial(occupancy_embedding, resolution=8, sigma=0.5, dims=4)
    trainer, module, dm, rc, rec = make(tmp_path, epochs=2, init_bank="descriptor",
                                        num_clusters=2, descriptor=descriptor,
                                        **trust_every_first_clustering(monkeypatch))
    rc.hold_decision = lambda trainer: decision
    trainer.fit(module, datamodule=dm)
    assert rc.hold_epochs == 1
    assert rc.first_clustering["first_clustering_released"] == float(decision == RELEASE)
    second = [s for s in rec.seen if s["epoch"] == 1][0]
    expected = functools.partial(kmeans, n_init=2)(second["bank"], 2, seed=0)
    assert np.array_equal(second["callback_assign"], expected)  # re-clustered from g


def test_handed_over_types_are_kept_against_a_re_clustering_the_descriptor_sees_less():
    from distinct.first_clusters import keeps_handed_over

    embedding = np.repeat([[0.0], [10.0]], 6, axis=0) + np.arange(12)[:, None] * 0.01
    types, across = np.repeat([0, 1], 6), np.tile([0, 1], 6)
    one_off = types.copy()
    one_off[0] = 1  # one shape on the other side: a little less support
    descriptor = (embedding, 0.99)
    assert keeps_handed_over(across, types, descriptor, 0.1)  # a drift away from the types
    assert not keeps_handed_over(types, across, descriptor, 0.1)  # towards them: adopted
    assert not keeps_handed_over(types, types, descriptor, 0.1)
    support = [descriptor_support(a, descriptor) for a in (one_off, types)]
    assert 0.0 < support[1] - support[0] < 0.5
    assert keeps_handed_over(one_off, types, descriptor, 0.0)
    assert not keeps_handed_over(one_off, types, descriptor, 0.5)  # within the margin
    assert not keeps_handed_over(across, types, None, 0.1)  # no descriptor


@pytest.mark.parametrize(("guard", "released", "kept"),
                         [(0.1, 0.0, True), (0.1, 1.0, False), (None, 0.0, False)])
def test_the_guard_keeps_only_clusters_handed_over_from_first_clusters(guard, released, kept):
    """``guard_hand_over``: a re-clustering after the hand-over that the descriptor supports
    less is not adopted; after a release (the network's other types) or unguarded it is."""
    rc = ReclusterCallback(2, lambda bank, c, seed=0: np.tile([0, 1], 6), guard_hand_over=guard)
    rc.bank = np.eye(12, 4, dtype=np.float32)
    rc.assignments = np.repeat([0, 1], 6)
    rc.descriptor_embedding = np.repeat([[0.0], [10.0]], 6, axis=0)
    rc.first_clustering = {"first_clustering_silhouette": 1.0,
                           "first_clustering_released": released}
    rc.recluster()
    expected = np.repeat([0, 1], 6) if kept else np.tile([0, 1], 6)
    assert np.array_equal(rc.assignments, expected)
    assert np.array_equal(rc.previous_assignments, np.repeat([0, 1], 6))


@pytest.mark.parametrize(("silhouette", "p_value", "trusted"),
                         [(-1.0, 1.0, True), (1.0, 1.0, False), (-1.0, 0.0, False)])
def test_well_separated_first_clusters_are_held_until_the_bank_reproduces_them(
        tmp_path, monkeypatch, silhouette, p_value, trusted):
    """First clusters whose descriptor silhouette reaches trusted_silhouette and beats the
    Gaussian null (p <= NULL_P_VALUE) are held until the bank reproduces them (at most the
    run) and, still held at the end, are what the run reports; otherwise the run starts from
    the random bank's clusters."""
    from sklearn.metrics import silhouette_score

    import distinct.first_clusters as first_clusters

    monkeypatch.setattr(first_clusters, "NULL_P_VALUE", p_value)
    descriptor = functools.partial(occupancy_embedding, resolution=8, sigma=0.5, dims=4)
    trainer, module, dm, rc, rec = make(
        tmp_path, epochs=3, init_bank="descriptor", num_clusters=2, descriptor=descriptor,
        descriptor_method=agglomerative, trusted_silhouette=silhouette)
    rc.hold_decision = lambda trainer: HOLD
    trainer.fit(module, datamodule=dm)
    embedding = descriptor(dm.train_collection.points, seed=0)
    first_assign = agglomerative(embedding, 2, seed=0)
    assert rc.first_clustering["first_clustering_silhouette"] == pytest.approx(
        silhouette_score(embedding, first_assign))
    assert 0.0 < rc.first_clustering["first_clustering_p_value"] <= 1.0
    assert rc.hold_epochs == (3 if trusted else 0)
    assert rc.first_clustering.get("first_clustering_released") == (0.0 if trusted else None)
    seen = {s["epoch"]: s["callback_assign"] for s in rec.seen}
    if trusted:
        assert all(np.array_equal(a, first_assign) for a in seen.values())
        assert np.array_equal(rc.assignments, first_assign)  # reported as held
        # held to the end: stability is how well the final bank's own clusters reproduce them
        own = functools.partial(kmeans, n_init=2)(rc.bank, 2, seed=0)
        assert np.array_equal(rc.previous_assignments, own)
        stability = rc.separation()["cluster_stability"]
        assert stability == pytest.approx(normalized_mutual_info_score(own, first_assign))
    else:
        expected = functools.partial(kmeans, n_init=2)(rec.seen[-1]["bank"], 2, seed=0)
        assert np.array_equal(seen[2], expected)


def two_blobs(rng, spread=0.01, per=10):
    bank = np.r_[np.tile([1.0, 0.0], (per, 1)), np.tile([0.0, 1.0], (per, 1))]
    return bank + rng.normal(0, spread, bank.shape)


def test_hold_decision_compares_the_banks_own_clusters():
    rc = ReclusterCallback(2, functools.partial(kmeans, n_init=2))
    rc.bank = two_blobs(np.random.default_rng(0), per=5)
    rc.assignments = np.repeat([1, 0], 5)  # the same partition, other cluster ids
    assert rc.hold_decision() == HAND_OVER
    rc.assignments = np.tile([0, 1], 5)
    assert rc.hold_decision() == HOLD  # never released without release_silhouette


def test_first_clusters_are_released_after_five_epochs_of_other_clear_types():
    """Held clusters the bank's own clusters contradict: released once those have been clear
    types (silhouette >= release_silhouette, stable, consensus) for CONSENSUS_EPOCHS epochs;
    a bank without clear clusters (a continuum) keeps them held."""
    rng = np.random.default_rng(0)
    held = np.tile([0, 1], 10)  # not the blobs
    rule = HoldRule(release_silhouette=0.9)
    kmeans2 = functools.partial(kmeans, n_init=2)
    decisions = []
    for _ in range(CONSENSUS_EPOCHS + 1):
        bank = two_blobs(rng)
        decisions.append(rule.decide(bank, kmeans2(bank, 2), held, 2)[0])
    assert decisions == [HOLD] * CONSENSUS_EPOCHS + [RELEASE]
    _, figures = rule.decide(bank, kmeans2(bank, 2), held, 2)
    assert figures["nmi_with_first_clusters"] < 0.1
    assert figures["cluster_silhouette"] > 0.9 and figures["cluster_consensus"] == 1.0
    continuum = HoldRule(release_silhouette=0.9)
    line = np.c_[np.linspace(0, 1, 20), np.zeros(20)] + 1.0  # one cosine-separable
    for _ in range(CONSENSUS_EPOCHS + 3):  # continuum: silhouette well below 0.9
        bank = line + rng.normal(0, 0.05, line.shape)
        decision, figures = continuum.decide(bank, kmeans2(bank, 2), held, 2)
        assert decision == HOLD
    assert figures["cluster_silhouette"] < 0.9
    never = HoldRule(release_silhouette=None)
    for _ in range(CONSENSUS_EPOCHS + 1):
        bank = two_blobs(rng)
        assert never.decide(bank, kmeans2(bank, 2), held, 2)[0] == HOLD


def test_descriptor_init_needs_a_descriptor():
    with pytest.raises(ValueError, match="callbacks.recluster.descriptor"):
        ReclusterCallback(2, kmeans, init_bank="descriptor")


@pytest.mark.parametrize("precision", ["32-true", "bf16-mixed"])
def test_bank_refresh_runs_in_the_trainers_precision(tmp_path, precision):
    """The eval pass that refreshes the bank runs under the trainer's autocast (Lightning does
    not apply it to callbacks), and the bank stays float32 and matches that pass."""
    trainer, module, dm, rc, _ = make(tmp_path, epochs=1, precision=precision)
    net = module.net
    seen = []
    forward = net.forward

    def recording_forward(x):
        seen.append((net.training, torch.is_autocast_enabled("cpu")))
        return forward(x)

    net.forward = recording_forward
    trainer.fit(module, datamodule=dm)
    bf16 = precision == "bf16-mixed"
    refresh = [autocast for training, autocast in seen if not training]
    assert refresh and all(a == bf16 for a in refresh)
    assert all(a == bf16 for training, a in seen if training)  # as the training steps
    assert rc.bank.dtype == np.float32 and rc.bank.shape == (12, 16)
    net.eval()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        expected = forward(torch.from_numpy(dm.bank_set.all_points()))["g"].float()
    np.testing.assert_allclose(rc.bank, expected.detach().numpy(), atol=1e-6 if bf16 else 1e-4)


def test_state_round_trip_and_mismatch(tmp_path):
    trainer, module, dm, rc, _ = make(tmp_path, epochs=1)
    trainer.fit(module, datamodule=dm)
    rc.hold_rule.own_history = [np.arange(12) % 3, np.arange(12) // 4]
    assert rc.descriptor_reference() is None  # a random first bank
    rc.descriptor_embedding = np.arange(24, dtype=np.float32).reshape(12, 2)
    rc.first_clustering["first_clustering_silhouette"] = 0.4
    state = rc.state_dict()
    other = ReclusterCallback(num_clusters=3, method=kmeans)
    other.load_state_dict(state)
    embedding, silhouette = other.descriptor_reference()  # the resumed run's verdict: the same
    assert np.array_equal(embedding, rc.descriptor_embedding) and silhouette == 0.4
    assert np.array_equal(other.bank, rc.bank)
    assert np.array_equal(other.assignments, rc.assignments)
    for mine, theirs in zip(rc.hold_rule.own_history, other.hold_rule.own_history, strict=True):
        assert np.array_equal(mine, theirs)  # a resumed hold decides as the uninterrupted one
    with pytest.raises(ValueError, match="num_clusters=3"):
        ReclusterCallback(num_clusters=4, method=kmeans).load_state_dict(state)


def test_bad_init_bank_and_num_clusters():
    with pytest.raises(ValueError, match="init_bank"):
        ReclusterCallback(2, kmeans, init_bank="zeros")
    with pytest.raises(ValueError, match="larger than the number of training shapes"):
        ReclusterCallback(20, kmeans).check_num_clusters(10)


def test_batchnorm_momentum_schedule_hand_computed(tmp_path):
    from distinct.callbacks import BatchNormMomentumScheduler

    s = BatchNormMomentumScheduler(samples_per_step=50, decay_samples=1000)
    assert s.momentum(0) == pytest.approx(0.5)  # TF decay 0.5
    assert s.momentum(19) == pytest.approx(0.5)  # 950 samples: still the first stair
    assert s.momentum(20) == pytest.approx(0.25)  # 1 - (1 - 0.25)
    assert s.momentum(40) == pytest.approx(0.125)
    assert s.momentum(10_000) == pytest.approx(0.01)  # floored at decay 0.99
    trainer, module, dm, rc, _ = make(tmp_path, epochs=1)
    trainer.callbacks.append(BatchNormMomentumScheduler(samples_per_step=4))
    trainer.fit(module, datamodule=dm)
    bns = [m for m in module.modules() if isinstance(m, torch.nn.BatchNorm1d)]
    assert bns and all(m.momentum == pytest.approx(0.5) for m in bns)
