"""The types check: a run whose clusters are not types at ``at_epoch`` restarts from another
seed; the last attempt is trained to the end."""

from __future__ import annotations

import json

import pytest
import torch
from conftest import TINY, TINY_SYNTHETIC, compose_config

from distinct.callbacks import TypesCheckCallback
from distinct.train import train

FAIL = "callbacks.recluster.clustered_thresholds.cluster_silhouette=2.0"  # never reached
PASS = ["callbacks.recluster.clustered_thresholds.cluster_silhouette=-1.0",
        "callbacks.recluster.clustered_thresholds.cluster_stability=0.0",
        "callbacks.recluster.clustered_thresholds.cluster_consensus=0.0"]
CHECK = ["trainer.max_epochs=3", "callbacks.types_check.at_epoch=2"]


def test_failed_attempts_restart_and_the_last_is_finished(tmp_path):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, *CHECK, FAIL,
                          "callbacks.types_check.max_restarts=2"], tmp_path)
    metrics = train(cfg)
    restarts = metrics["restarts"]
    assert [a["seed"] for a in restarts] == [0, 1000]  # stopped; the third is not
    assert all(a["types_figures"].startswith("cluster_silhouette") for a in restarts)
    assert metrics["trained_seed"] == 2000 and metrics["epochs"] == 3
    assert metrics["clustered"] is False  # the last attempt fails the check, and says so
    ckpts = tmp_path / "checkpoints"
    first, second = (torch.load(ckpts / f"attempt{i}.ckpt", map_location="cpu",
                                weights_only=False) for i in (0, 1))
    assert first["epoch"] == second["epoch"] == 1  # both stopped after at_epoch = 2 epochs
    weights = [k for k in first["state_dict"] if k.endswith("weight")]
    assert any(not torch.equal(first["state_dict"][k], second["state_dict"][k])
               for k in weights)  # the second attempt drew its own network
    assert torch.load(ckpts / "last.ckpt", map_location="cpu", weights_only=False)["epoch"] == 2
    assert (tmp_path / "tensorboard" / "attempt1").is_dir()
    assert (tmp_path / "tensorboard" / "attempt2").is_dir()
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["restarts"] == restarts and saved["trained_seed"] == 2000
    assert "cluster_silhouette" in saved["types_check"]  # the last attempt's check


def test_restart_without_the_checkpoint_callback(tmp_path):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, *CHECK, FAIL, "callbacks.checkpoint=null",
                          "callbacks.types_check.max_restarts=1"], tmp_path)
    metrics = train(cfg)
    assert [a["seed"] for a in metrics["restarts"]] == [0] and metrics["epochs"] == 3
    assert not list(tmp_path.glob("**/attempt*.ckpt"))


def test_passing_check_trains_once(tmp_path):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, *CHECK, *PASS,
                          "callbacks.types_check.max_restarts=1"], tmp_path)
    metrics = train(cfg)
    assert "restarts" not in metrics and metrics["epochs"] == 3
    assert metrics["types_check"].startswith("cluster_silhouette")
    assert not (tmp_path / "checkpoints" / "attempt0.ckpt").exists()


def test_without_restarts_the_check_is_only_reported(tmp_path):
    metrics = train(compose_config([*TINY, *TINY_SYNTHETIC, *CHECK, FAIL], tmp_path))
    assert "restarts" not in metrics and metrics["epochs"] == 3
    assert "cluster_silhouette" in metrics["types_check"]


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="at_epoch"):
        TypesCheckCallback(at_epoch=1)
    with pytest.raises(ValueError, match="max_restarts"):
        TypesCheckCallback(max_restarts=-1)
