"""Every option of every config group composes, and trains one step on tiny data."""

from __future__ import annotations

import json
import math

import pytest
from conftest import CONF, ROOT, TINY, TINY_SYNTHETIC, compose_config
from hydra.utils import instantiate

from distinct.train import train

FIXTURES = ROOT / "tests" / "data"


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


DATA_OVERRIDES = {
    "airplanes": TINY_SYNTHETIC,
    "airplanes_two": TINY_SYNTHETIC,
    "tails": TINY_SYNTHETIC,
    "synthetic_mix": TINY_SYNTHETIC,
    # the tiny fixtures of tests/data (tests/data/make_fixtures.py): no real data needed
    "modelnet10": [f"paths.data_dir={FIXTURES}", "data.max_shapes=10", "num_clusters=3"],
    "h5": [f"data.path={FIXTURES}/modelnet10/test.h5", "num_clusters=4"],
    "meshes": [f"data.root={FIXTURES}/meshes", "data.pool_size=256", "num_clusters=3"],
    "shapenet_airplanes": [f"data.path={FIXTURES}/modelnet10/train.h5",
                           f"data.eval_path={FIXTURES}/modelnet10/test.h5"],
}


def test_every_group_has_the_expected_options():
    # subset checks: a new config file in a group must not break this test
    assert set(DATA_OVERRIDES) <= set(options("data"))
    assert {"pointnet", "pointnet2", "pointnet2_msg", "pointcnn", "dgcnn"} <= set(
        options("backbone"))
    assert {"cbam", "none"} <= set(options("attention"))
    assert {"mean", "max", "gem"} <= set(options("pooling"))
    assert {"joint", "no_contrastive", "center", "supervised"} <= set(options("loss"))
    assert {"spectral", "spectral_rbf", "kmeans", "agglomerative"} <= set(options("cluster"))
    assert {"cpu", "gpu", "ddp", "default"} <= set(options("trainer"))
    assert {"code"} <= set(options("bn_schedule"))
    assert {"geometric_contrast", "paper", "network_contrast"} <= set(options("scoring"))
    assert {"tensorboard", "csv"} <= set(options("logger"))
    assert {"occupancy", "aligned_parts"} <= set(options("first_clusters"))
    assert {"paper", "wo_atten", "wo_cont", "center_cont", "hier_b", "weak_sup",
            "classifier"} <= set(options("experiment"))


def test_every_data_option_has_tiny_overrides():
    # a new data config trains in test_data_options_train only once it has tiny settings here
    missing = set(options("data")) - set(DATA_OVERRIDES)
    if missing:
        pytest.skip(f"no tiny overrides in DATA_OVERRIDES for data={sorted(missing)}")


def run_one_step(tmp_path, overrides):
    cfg = compose_config([*TINY, *overrides], tmp_path)
    metrics = train(cfg)
    assert (tmp_path / "metrics.json").is_file()
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()
    assert math.isfinite(metrics["loss"])
    return cfg, metrics


@pytest.mark.parametrize("name", sorted(DATA_OVERRIDES))
def test_data_options_train(tmp_path, name, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))  # mesh cache under a throwaway home
    cfg, metrics = run_one_step(tmp_path, [f"data={name}", *DATA_OVERRIDES[name]])
    if name in ("airplanes", "tails", "synthetic_mix", "airplanes_two"):
        assert 0.0 <= metrics["gt_auroc"] <= 1.0
        assert 0.0 <= metrics["curvature_auroc"] <= 1.0
    if name in ("modelnet10", "meshes", "airplanes"):
        assert 0.0 <= metrics["nmi"] <= 1.0


@pytest.mark.parametrize("group,name", [
    *[("backbone", b) for b in options("backbone")],
    *[("attention", a) for a in options("attention")],
    *[("pooling", p) for p in options("pooling")],
    *[("loss", x) for x in options("loss")],
    *[("cluster", c) for c in options("cluster")],
    *[("logger", lg) for lg in options("logger")],
    *[("scoring", s) for s in options("scoring")],
    *[("first_clusters", f) for f in options("first_clusters")],
    ("bn_schedule", "code"),
    ("trainer", "cpu"),
    ("trainer", "cpu_bf16"),
    ("trainer", "default"),
])
def test_group_options_train(tmp_path, group, name):
    run_one_step(tmp_path, [f"{group}={name}", *TINY_SYNTHETIC])


PRESET_OVERRIDES = {
    "meshes": DATA_OVERRIDES["meshes"],
    "modelnet10": DATA_OVERRIDES["modelnet10"],
    "h5": DATA_OVERRIDES["h5"],
    "synthetic_mix": TINY_SYNTHETIC,
    "shapenet_airplanes": DATA_OVERRIDES["shapenet_airplanes"],
}


def test_every_preset_is_covered():
    assert sorted(PRESET_OVERRIDES) == options("preset")


@pytest.mark.parametrize("name", sorted(PRESET_OVERRIDES))
def test_presets_train(tmp_path, name, monkeypatch):
    """A preset is data plus the settings measured for it; a data config alone is data only."""
    monkeypatch.setenv("HOME", str(tmp_path))
    preset = compose_config([f"preset={name}", *PRESET_OVERRIDES[name]], tmp_path)
    data_only = [o for o in PRESET_OVERRIDES[name] if not o.startswith("num_clusters=")]
    plain = compose_config([f"data={name}", *data_only], tmp_path / "plain")
    assert plain.num_clusters == 2 and plain.trainer.max_epochs == 50
    assert plain.backbone._target_.endswith("PointCNNBackbone")
    assert preset.data == plain.data  # the preset chooses the data config and changes none of it
    run_one_step(tmp_path, [f"preset={name}", *PRESET_OVERRIDES[name]])


@pytest.mark.parametrize("name", options("experiment"))
def test_experiments_train(tmp_path, name):
    # experiments set their own sizes (paper: 2,048 points, batch 50): shrink them back
    cfg = compose_config([f"experiment={name}"], tmp_path)
    assert cfg.task_name == name
    run_one_step(tmp_path, [f"experiment={name}", *TINY_SYNTHETIC])


def test_experiment_contents(tmp_path):
    paper = compose_config(["experiment=paper"], tmp_path)
    assert paper.data.num_points == 2048 and paper.data.batch_size == 50
    assert paper.trainer.max_epochs == 200 and paper.optim.lr == 0.01
    assert paper.cluster._target_.endswith("spectral_rbf")
    assert paper.data.augmentation.rotation == "so3"
    hb = compose_config(["experiment=hier_b"], tmp_path)
    assert hb.attention._target_.endswith("NoAttention")
    assert hb.loss._target_.endswith("ClusterOnlyLoss")
    assert compose_config(["experiment=weak_sup"], tmp_path).loss._target_.endswith(
        "SupervisedLoss")


def test_real_data_defaults(tmp_path):
    """A user's folder scores with the channel mean (the read-out measured best on folders
    with known differing parts); ModelNet10 keeps the cluster contrast (docs/RESULTS.md)."""
    meshes = compose_config(["preset=meshes", "data.root=/nowhere"], tmp_path)
    assert (meshes.scoring.rule, meshes.scoring.reduce) == ("network", "mean")
    assert (meshes.scoring.passes, meshes.scoring.smooth_k) == (8, 64)
    assert meshes.backbone._target_.endswith("PointNet2SSGBackbone") and not meshes.backbone.global_mlp
    # first clusters from aligned parts, trusted only past their spectral-gap test
    assert meshes.callbacks.recluster.init_bank == "descriptor"
    assert meshes.callbacks.recluster.descriptor._target_.endswith("aligned_part_embedding")
    assert meshes.callbacks.recluster.descriptor_null._target_.endswith(
        "null_spectral_gap_test")
    assert meshes.data.scale_axes is False  # proportions kept: d marks the parts better
    assert list(meshes.callbacks.recluster.clustered_thresholds) == [
        "cluster_silhouette", "cluster_stability", "cluster_consensus",
        "cluster_descriptor_support"]  # the network's types are parts the descriptor sees
    modelnet = compose_config(["preset=modelnet10"], tmp_path)
    assert (modelnet.scoring.reduce, modelnet.scoring.temperature) == ("contrast", 0.07)
    assert modelnet.data.get("scale_axes", False) is False  # proportions kept


@pytest.mark.parametrize("name", ["gpu", "ddp"])
def test_accelerator_trainers_compose(tmp_path, name):
    cfg = compose_config([f"trainer={name}"], tmp_path)
    assert cfg.trainer.accelerator == "gpu"
    if name == "ddp":
        assert cfg.trainer.strategy == "ddp"


def test_hparams_search_composes(tmp_path):
    cfg = compose_config(["hparams_search=optuna"], tmp_path, return_hydra_config=True)
    assert cfg.hydra.sweeper.direction == "maximize"
    assert set(cfg.hydra.sweeper.params) == {"loss.alpha", "optim.weight_decay"}
    assert cfg.optimized_metric == "gt_auroc"


def test_user_keys_reach_their_objects(tmp_path):
    cfg = compose_config(["seed=5", "data.num_points=256", "loss.alpha=0.5", "loss.tau=0.1",
                          "loss.margin=1.5", "optim.lr=0.002", "optim.weight_decay=1e-4",
                          "num_clusters=3", "trainer.max_epochs=7"], tmp_path)
    loss = instantiate(cfg.loss)
    assert (loss.alpha, loss.tau, loss.margin) == (0.5, 0.1, 1.5)
    assert instantiate(cfg.callbacks.recluster).num_clusters == 3
    opt = instantiate(cfg.optim)
    assert opt.keywords == {"lr": 0.002, "weight_decay": 1e-4}
    assert cfg.data.train.seed == 5 and cfg.trainer.max_epochs == 7


def test_bad_num_clusters_fails_before_training(tmp_path):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "num_clusters=50"], tmp_path)
    with pytest.raises(ValueError, match="num_clusters=50 is larger than the number of"):
        train(cfg)
    assert not (tmp_path / "checkpoints").exists()
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "num_clusters=1"], tmp_path)
    with pytest.raises(ValueError, match="num_clusters=1: must be null or an integer >= 2"):
        train(cfg)


def test_metrics_json_contents(tmp_path):
    run_one_step(tmp_path, TINY_SYNTHETIC)
    m = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("loss", "cluster", "contrastive", "nmi", "ari", "gt_auroc", "curvature_auroc",
                "rarity_auroc",
                "gt_auroc_spatial_attention", "num_parameters", "epochs",
                "gt_auroc_type_four_engine", "gt_auroc_type_tail_engine", "random_auroc"):
        assert key in m, key
    assert 0.4 < m["random_auroc"] < 0.6  # the chance reference is at chance


def test_last_checkpoint_is_written_every_epoch(tmp_path, monkeypatch):
    from distinct import callbacks

    seen = []

    class SummaryWithProbe(callbacks.EpochSummaryCallback):
        # Lightning runs ModelCheckpoint last, so look at the start of the next epoch
        def on_train_epoch_start(self, trainer, pl_module):
            super().on_train_epoch_start(trainer, pl_module)
            seen.append((tmp_path / "checkpoints" / "last.ckpt").is_file())

    monkeypatch.setattr(callbacks, "EpochSummaryCallback", SummaryWithProbe)
    train(compose_config([*TINY, *TINY_SYNTHETIC, "trainer.max_epochs=2"], tmp_path))
    assert seen == [False, True]


def test_keep_all_keeps_every_epoch(tmp_path):
    train(compose_config([*TINY, *TINY_SYNTHETIC, "trainer.max_epochs=2",
                          "callbacks.checkpoint.keep_all=true"], tmp_path))
    names = sorted(p.name for p in (tmp_path / "checkpoints").glob("*.ckpt"))
    assert names == ["epoch000.ckpt", "epoch001.ckpt", "last.ckpt"]


def test_resume_from_last_checkpoint(tmp_path):
    first = tmp_path / "first"
    cfg = compose_config([*TINY, *TINY_SYNTHETIC], first)
    train(cfg)
    ckpt = first / "checkpoints" / "last.ckpt"
    import torch

    state = torch.load(ckpt, map_location="cpu", weights_only=False)
    bank_state = next(v for k, v in state["callbacks"].items() if "ReclusterCallback" in k)
    assert bank_state["bank"].shape == (8, 128) and bank_state["assignments"].shape == (8,)
    second = tmp_path / "second"
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "trainer.max_epochs=2",
                          f"ckpt_path={ckpt}"], second)
    metrics = train(cfg)
    assert metrics["epochs"] == 2


@pytest.mark.parametrize("name", options("data"))
def test_every_data_key_is_taken_or_read(tmp_path, name):
    """A datamodule takes its node's keys: each must be its parameter or read by its
    train / eval entries, so a misspelt key (here added with +) is an error, not ignored."""
    import inspect

    from hydra.utils import get_class

    from distinct.config_schema import ConfigError, check_read_keys

    cfg = compose_config([f"data={name}", *DATA_OVERRIDES[name]], tmp_path)
    params = set(inspect.signature(get_class(cfg.data._target_)).parameters)
    check_read_keys(cfg, "data", params)
    bad = compose_config([f"data={name}", *DATA_OVERRIDES[name], "+data.batchsize=3"],
                         tmp_path / "bad")
    with pytest.raises(ConfigError, match=r"^data.batchsize: not a setting of this data config"):
        check_read_keys(bad, "data", params)
