"""Detector: a training checkpoint rebuilds the same network and scores clouds safely."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import TINY, TINY_SYNTHETIC, compose_config

from distinct.checkpointing import CheckpointError
from distinct.detector import Detector
from distinct.distinctiveness import predict_distinctiveness
from distinct.train import train


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    # a random first bank: after one step the descriptor's run has near-identical centroids
    # (every g of a barely trained net points the same way), whose ties the swap test breaks
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "callbacks.recluster.init_bank=random"], out)
    train(cfg)
    return out / "checkpoints" / "last.ckpt"


def test_checkpoint_rebuilds_network_and_matches_direct_prediction(trained):
    det = Detector.from_checkpoint(trained, device="cpu")
    assert det.num_points == 128
    assert det.centroids is not None and det.centroids.shape[0] == 2
    clouds = np.random.default_rng(0).normal(size=(3, 128, 3)).astype(np.float32)
    out = det.predict_batch(clouds, keep_refined=True)
    assert out["d"].shape == (3, 128) and out["g"].shape[0] == 3
    assert out["refined"].shape[:2] == (3, 128)
    np.testing.assert_allclose(out["d"].min(1), 0) and np.testing.assert_allclose(out["d"].max(1), 1)
    # the paper's single pass with the same weights used directly gives the same scores
    single = det.predict_batch(clouds, rule="network", passes=1, smooth_k=1)
    ref = predict_distinctiveness(det.net, clouds)
    np.testing.assert_allclose(single["raw"], ref["raw"], rtol=1e-5, atol=1e-6)
    one = det.predict_batch(clouds[0], rule="network", passes=1, smooth_k=1)
    np.testing.assert_allclose(one["raw"], single["raw"][0], rtol=1e-4, atol=1e-5)


def test_checkpoint_carries_the_runs_score_settings(trained):
    from distinct.checkpointing import read_checkpoint
    from distinct.scoring import ScoreSettings

    det = Detector.from_checkpoint(trained, device="cpu")
    stored = read_checkpoint(trained)["distinct"]
    assert ScoreSettings.from_dict(stored["scoring"]) == det.settings
    assert det.settings.rule == "geometric_contrast" and det.settings.passes == 8
    clustering = stored["clustering"]
    assert len(clustering["reference_clusters"]) == len(clustering["reference_points"])
    assert set(clustering["reference_clusters"].tolist()) <= set(
        clustering["assignments"].tolist())
    assert clustering["centroids"].shape[0] == 2


def test_bf16_precision_agrees_with_float32(trained):
    """precision="bf16" runs the forward under bfloat16 autocast: float32 arrays out, d and g
    close to the float32 ones; an unknown precision is refused by name."""
    from distinct.data.sources import load_synthetic
    from distinct.models.attention import CBAMAttention
    from distinct.models.backbones import PointNet2SSGBackbone
    from distinct.models.network import DistinctNet

    torch.manual_seed(0)
    backbone = PointNet2SSGBackbone()
    net = DistinctNet(backbone, CBAMAttention(backbone.out_channels))
    clouds = load_synthetic("airplanes", 6, pool_size=256, seed=0).points
    net.train()
    for _ in range(3):  # running statistics of real clouds (the tiny run's d is constant)
        net(torch.from_numpy(clouds))
    ref = Detector(net, device="cpu").predict_batch(clouds)
    low = Detector(net, device="cpu", precision="bf16").predict_batch(clouds)
    assert low["d"].dtype == np.float32 and low["g"].dtype == np.float32
    assert not np.array_equal(low["raw"], ref["raw"])  # the forward did run in bf16
    assert np.corrcoef(ref["d"].ravel(), low["d"].ravel())[0, 1] > 0.98
    cos = (ref["g"] * low["g"]).sum(1) / np.linalg.norm(ref["g"], axis=1) / np.linalg.norm(
        low["g"], axis=1)
    assert cos.min() > 0.99
    with pytest.raises(ValueError, match="precision='fp16'"):
        Detector.from_checkpoint(trained, device="cpu", precision="fp16")


def test_bad_checkpoints_name_the_file(tmp_path, trained):
    with pytest.raises(CheckpointError, match="not found"):
        Detector.from_checkpoint(tmp_path / "missing.ckpt")
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="junk.ckpt"):
        Detector.from_checkpoint(junk)
    foreign = tmp_path / "foreign.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(2)}}, foreign)
    with pytest.raises(CheckpointError, match="foreign.ckpt.*not a distinct checkpoint"):
        Detector.from_checkpoint(foreign)
    with pytest.raises(ValueError, match=r"\(B, N, 3\)"):
        Detector.from_checkpoint(trained).predict_batch(np.zeros((2, 5)))


def test_inference_export_is_small_and_predicts_the_same(tmp_path, trained):
    """export_inference_checkpoint drops the resume state; the Detector output is unchanged."""
    from distinct.checkpointing import export_inference_checkpoint, read_checkpoint
    from distinct.detector import Detector

    trained_checkpoint = trained
    slim = export_inference_checkpoint(trained_checkpoint, tmp_path / "slim.ckpt",
                                       {"epochs": 2, "note": "test"})
    full, small = read_checkpoint(trained_checkpoint), read_checkpoint(slim)
    assert "optimizer_states" in full and "optimizer_states" not in small
    assert "bank" not in small.get("callbacks", {}).get("ReclusterCallback", {})
    assert "clustering" in small["distinct"]
    assert small["distinct"]["model_card"] == {"epochs": 2, "note": "test"}
    assert slim.stat().st_size < trained_checkpoint.stat().st_size
    pts = np.random.default_rng(0).normal(size=(2, 128, 3)).astype(np.float32)
    a = Detector.from_checkpoint(trained_checkpoint, device="cpu").predict_batch(pts)
    b = Detector.from_checkpoint(slim, device="cpu").predict_batch(pts)
    np.testing.assert_array_equal(a["d"], b["d"])
    np.testing.assert_array_equal(Detector.from_checkpoint(slim, device="cpu").centroids,
                                  Detector.from_checkpoint(trained_checkpoint,
                                                           device="cpu").centroids)


def test_geometric_contrast_rule_uses_the_stored_reference(tmp_path, trained):
    from distinct.checkpointing import export_inference_checkpoint
    from distinct.distinctiveness import geometric_contrast

    det = Detector.from_checkpoint(trained, device="cpu")
    # train.py stored the clustered training pools it compared with, and its rule
    clustering = det.clustering
    ref_points, ref_clusters = clustering.reference_points, clustering.reference_clusters
    assert ref_points.ndim == 3 and ref_points.shape[-1] == 3
    assert len(ref_clusters) == len(ref_points) and len(np.unique(ref_clusters)) >= 2
    assert det.default_rule == "geometric_contrast"
    clouds = ref_points[:3, :128]
    out = det.predict_batch(clouds, rule="geometric_contrast", smooth_k=1)
    clusters = np.argmax(out["g"] @ det.centroids.T, axis=1)
    np.testing.assert_array_equal(out["clusters"], clusters)
    np.testing.assert_allclose(out["raw"], geometric_contrast(clouds, clusters, ref_points,
                                                              ref_clusters), rtol=1e-6)
    np.testing.assert_allclose(out["d"].min(1), 0) and np.testing.assert_allclose(out["d"].max(1), 1)
    net = det.predict_batch(clouds, rule="network", smooth_k=1)
    np.testing.assert_allclose(out["d_network"], net["d"], rtol=1e-6)
    # predict() on an array takes the checkpoint's rule; rule="network" gives the network's d
    pred = det.predict(clouds[0])
    assert pred.rule == "geometric_contrast"
    assert det.predict(clouds[0], rule="network").rule == "network"
    # the small inference export keeps the clustering and the settings
    slim = export_inference_checkpoint(trained, tmp_path / "slim.ckpt")
    assert Detector.from_checkpoint(slim, device="cpu").settings == det.settings
    # the contrast must not depend on the numbering of the clusters (a swap of the
    # reference's labels and centroids gives the same d)
    from distinct.checkpointing import attach_final_clustering
    from distinct.scoring import Clustering

    swapped = tmp_path / "swapped.ckpt"
    swapped.write_bytes(trained.read_bytes())
    attach_final_clustering(swapped, Clustering(
        centroids=det.centroids[::-1], assignments=1 - clustering.assignments,
        reference_points=ref_points, reference_clusters=1 - ref_clusters), det.settings)
    other = Detector.from_checkpoint(swapped, device="cpu")
    np.testing.assert_allclose(other.predict_batch(clouds, rule="geometric_contrast")["d"],
                               det.predict_batch(clouds, rule="geometric_contrast")["d"],
                               rtol=1e-6)
    # without a reference the rule is refused with a message saying what to do
    bare = Detector(det.net, num_points=128, clustering=Clustering(centroids=det.centroids))
    assert bare.default_rule == "network"
    with pytest.raises(ValueError, match="rule=network"):
        bare.predict_batch(clouds, rule="geometric_contrast")
    with pytest.raises(ValueError, match="choose one of"):
        det.predict_batch(clouds, rule="no_such_rule")
