"""The entry scripts end to end, as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

FAST = ["data.num_shapes=24", "data.num_eval_shapes=6", "data.num_points=256",
        "data.pool_size=512", "data.batch_size=8", "trainer.max_epochs=2",
        "trainer.enable_progress_bar=false", "callbacks.render.every_n_epochs=1"]


def run(args, tmp_path):
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)


def test_train_cli_writes_everything(tmp_path):
    (tmp_path / "conf_dummy").mkdir()  # a run launched from another folder still works
    proc = run([*FAST, "hydra.run.dir=outputs/run"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "outputs" / "run"
    assert (run_dir / "checkpoints" / "last.ckpt").is_file()
    assert (run_dir / ".hydra" / "config.yaml").is_file()
    assert list((run_dir / "tensorboard").glob("events.out.tfevents.*"))
    assert (run_dir / "distinctiveness.npz").is_file()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["epochs"] == 2 and 0 <= metrics["gt_auroc"] <= 1 and "nmi" in metrics
    # d is the configured rule's; both rules are reported and kept
    rule = metrics["d_rule"]
    assert rule in ("geometric_contrast", "network")
    assert metrics["gt_auroc"] == metrics[f"gt_auroc_{rule}"]
    assert 0 <= metrics["gt_auroc_network"] <= 1
    for npz in ("distinctiveness.npz", "distinctiveness_eval.npz"):  # training / held-out
        with np.load(run_dir / npz) as arrays:
            np.testing.assert_array_equal(arrays["d"], arrays[f"d_{rule}"])
            assert arrays["d_network"].shape == arrays["d"].shape == arrays["points"].shape[:2]
    with np.load(run_dir / "distinctiveness_eval.npz") as held:
        assert held["gt_mask"].shape == held["d"].shape and len(held["names"]) == 6
    out = proc.stdout + proc.stderr
    assert f"tensorboard --logdir {run_dir}" in out
    assert "epoch 2/2" in out  # one summary line per epoch
    check_tensorboard(run_dir / "tensorboard")


def check_tensorboard(tb):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tb), size_guidance={"images": 0, "scalars": 0})
    acc.Reload()
    tags = acc.Tags()
    assert {"train/loss", "train/cluster", "train/contrastive", "cluster/nmi", "cluster/ari",
            "lr-Adam", "final/gt_auroc"} <= set(tags["scalars"])
    assert any(t.startswith("distinctiveness/") for t in tags["images"])
    assert any(t.startswith("final_d/") for t in tags["images"])  # the report's d
    assert "bank/pca" in tags["images"]
    assert (tb / "projector_config.pbtxt").is_file()  # the memory-bank embedding


def test_multirun_two_jobs(tmp_path):
    proc = run(["-m", *FAST, "trainer.max_epochs=1", "loss.alpha=0.1,3",
                "scoring.rule=network", "hydra.sweep.dir=outputs/sweep"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for job in ("0", "1"):
        metrics = json.loads((tmp_path / "outputs" / "sweep" / job / "metrics.json").read_text())
        # the paper's read-out as d: gt_auroc is the network's
        assert metrics["d_rule"] == "network"
        assert metrics["gt_auroc"] == metrics["gt_auroc_network"]
    overrides = [(tmp_path / "outputs" / "sweep" / j / ".hydra" / "overrides.yaml").read_text()
                 for j in ("0", "1")]
    assert "loss.alpha=0.1" in overrides[0] and "loss.alpha=3" in overrides[1]


def test_unknown_key_is_hydras_error(tmp_path):
    proc = run(["data.no_such_key=1"], tmp_path)
    assert proc.returncode != 0
    assert "no_such_key" in proc.stderr


def test_a_group_set_to_null_means_its_none_option_or_no_entry(tmp_path):
    proc = run(["attention=null", "bn_schedule=null", "--cfg", "job"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "NoAttention" in proc.stdout
    assert "bn_schedule" not in proc.stdout
    proc = run(["backbone=null"], tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        "error: backbone=null: the config group 'backbone' needs one of its options: dgcnn, "
        "pointcnn, pointnet, pointnet2, pointnet2_lite, pointnet2_local, pointnet2_msg"]
    assert not (tmp_path / "outputs").exists()


def test_normalize_group_nulls_rewrites_only_group_nulls(tmp_path):
    from distinct.config import normalize_group_nulls

    (tmp_path / "app.yaml").write_text("defaults:\n  - _self_\n  - a: x\n  - b: null\n"
                                       "  - override c: null\n")
    for group, options in {"a": ["x", "none"], "b": ["y"], "c": ["z"], "d": ["w"]}.items():
        (tmp_path / group).mkdir()
        for option in options:
            (tmp_path / group / f"{option}.yaml").write_text("k: 1\n")
    argv = ["app.py", "a=null", "b=None", "c=null", "a.k=null", "e=null", "a=x", "-m"]
    assert normalize_group_nulls(argv, "app", tmp_path) == [
        "app.py", "a=none", "~b", "~c", "a.k=null", "e=null", "a=x", "-m"]
    with pytest.raises(SystemExit, match=r"^error: d=null: the config group 'd' needs one of "
                                         r"its options: w$"):
        normalize_group_nulls(["app.py", "d=null"], "app", tmp_path)


def test_optuna_search_runs_and_reports_best(tmp_path):
    tiny = ["data.num_shapes=8", "data.num_eval_shapes=4", "data.num_points=128",
            "data.pool_size=256", "data.batch_size=4", "trainer.max_epochs=1",
            "trainer.enable_progress_bar=false", "callbacks.render.every_n_epochs=0"]
    proc = run(["hparams_search=optuna", "hydra.sweeper.n_trials=2", *tiny,
                "hydra.sweep.dir=outputs/optuna"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    best = (tmp_path / "outputs" / "optuna" / "optimization_results.yaml").read_text()
    assert "loss.alpha" in best and "best_value" in best


def test_cpu_bf16_run_says_whether_this_cpu_has_native_bf16(tmp_path):
    """trainer=cpu_bf16 trains (bf16-mixed) and, exactly on CPUs that only emulate bf16,
    warns at the start that it is slower than float32."""
    from distinct.runtime import native_cpu_bf16

    fast = [a for a in FAST if not a.startswith("trainer.max_epochs")]
    proc = run([*fast, "trainer=cpu_bf16", "trainer.max_epochs=1",
                "hydra.run.dir=outputs/run"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout + proc.stderr
    warned = "trainer.precision=bf16-mixed: this CPU has no native bfloat16" in out
    assert warned == (not native_cpu_bf16())
    assert (tmp_path / "outputs" / "run" / "checkpoints" / "last.ckpt").is_file()
