"""The types check: a run whose clusters are not types at ``at_epoch`` restarts from another
seed, the last attempt trained to the end; the seed-agreement check trains starts until two
agree and continues the first of them."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import TINY, TINY_SYNTHETIC, compose_config
from hydra.utils import instantiate
from sklearn.metrics import normalized_mutual_info_score

from distinct.callbacks import SeedAgreementCheck, TypesCheckCallback
from distinct.config_schema import ConfigError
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


AGREE = ["trainer.max_epochs=3", "callbacks/types_check=seed_agreement",
         "callbacks.types_check.at_epoch=2"]


def fake_attempts(*clusterings: list[int]) -> list[dict]:
    return [{"seed": 1000 * k, "types_figures": "-", "assignments": np.asarray(a)}
            for k, a in enumerate(clusterings)]


def test_seed_agreement_decisions():
    check = SeedAgreementCheck(at_epoch=20, max_seeds=3, min_agreement=0.3)
    types, other = [0, 0, 0, 1, 1, 1], [0, 1, 0, 1, 0, 1]
    swapped = [1, 1, 1, 0, 0, 0]  # the same clusters under other names: NMI 1
    first = check.next_attempt(fake_attempts(types), seed=7)
    assert first.resume is None and first.seed == 1007  # one start: nothing to compare
    disagree = check.next_attempt(fake_attempts(other, types), seed=7)
    assert disagree.resume is None and disagree.seed == 2007
    agreed = check.next_attempt(fake_attempts(other, types, swapped), seed=7)
    assert agreed.resume == 1 and agreed.seed == 1000  # the first of the agreeing pair
    assert agreed.figures["seeds_agree"] is True
    assert agreed.figures["seed_agreement"]["1000-2000"] == 1.0
    assert agreed.figures["seed_agreement"]["0-1000"] == pytest.approx(
        normalized_mutual_info_score(other, types), abs=1e-4)
    none = check.next_attempt(fake_attempts(other, types, [0, 1, 1, 0, 0, 1]), seed=7)
    assert none.resume == 0 and none.figures["seeds_agree"] is False  # starts used up


def test_seed_agreement_continues_the_agreeing_start(tmp_path):
    # min_agreement 1e-9: any two starts agree, so the first is continued from its checkpoint
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, *AGREE,
                          "callbacks.types_check.min_agreement=1e-9"], tmp_path)
    metrics = train(cfg)
    assert [a["seed"] for a in metrics["restarts"]] == [0, 1000]
    assert metrics["trained_seed"] == 0 and metrics["epochs"] == 3
    assert metrics["seeds_agree"] is True and set(metrics["seed_agreement"]) == {"0-1000"}
    assert metrics["types_check"] == metrics["restarts"][0]["types_figures"]
    ckpts = tmp_path / "checkpoints"
    first = torch.load(ckpts / "attempt0.ckpt", map_location="cpu", weights_only=False)
    last = torch.load(ckpts / "last.ckpt", map_location="cpu", weights_only=False)
    assert first["epoch"] == 1 and last["epoch"] == 2
    assert not (tmp_path / "tensorboard" / "attempt2").exists()  # no third start
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert "assignments" not in saved["restarts"][0]


def test_seed_agreement_continued_start_is_the_uninterrupted_run(tmp_path):
    # continuing attempt 0 from its checkpoint trains what one run of that seed trains
    agreed = train(compose_config([*TINY, *TINY_SYNTHETIC, *AGREE,
                                   "callbacks.types_check.min_agreement=1e-9"],
                                  tmp_path / "agreed"))
    plain = train(compose_config([*TINY, *TINY_SYNTHETIC, "trainer.max_epochs=3"],
                                 tmp_path / "plain"))
    assert agreed["loss"] == pytest.approx(plain["loss"], rel=1e-6)
    a, b = (torch.load(tmp_path / run / "checkpoints" / "last.ckpt", map_location="cpu",
                       weights_only=False)["state_dict"] for run in ("agreed", "plain"))
    assert all(torch.allclose(a[k], b[k]) for k in a)


def test_seed_agreement_needs_the_checkpoint_callback(tmp_path):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, *AGREE, "callbacks.checkpoint=null"],
                         tmp_path)
    with pytest.raises(ConfigError, match="callbacks.checkpoint"):
        train(cfg)
    with pytest.raises(ValueError, match="max_seeds"):
        SeedAgreementCheck(max_seeds=1)
    with pytest.raises(ValueError, match="min_agreement"):
        SeedAgreementCheck(min_agreement=0.0)


@pytest.mark.parametrize("name", ["thresholds", "silhouette_restart", "seed_agreement"])
def test_every_types_check_option_builds(tmp_path, name):
    cfg = compose_config([f"callbacks/types_check={name}"], tmp_path)
    check = instantiate(cfg.callbacks.types_check)
    assert isinstance(check, TypesCheckCallback)
    preset = compose_config(["preset=shapenet_airplanes", f"callbacks/types_check={name}"],
                            tmp_path / "preset")
    assert preset.callbacks.types_check == cfg.callbacks.types_check  # the preset adds nothing
