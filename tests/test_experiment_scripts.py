"""The results scripts of experiments/: regenerate-all plan, metrics collection, gallery,
comparison figures. The long runs themselves are not run here; their commands must compose."""

from __future__ import annotations

import csv
import json
import shlex
import subprocess
import sys

import pytest
from conftest import CONF, MODELNET, ROOT, TINY, TINY_SYNTHETIC, load_script
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

PRETRAINED = ROOT / "pretrained" / "modelnet10_pointcnn_c10.ckpt"


def script(name: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "experiments" / name), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)


def command_lines(step) -> list[str]:
    return [c if isinstance(c, str) else c[0] for c in step.commands]


# the train.py overrides an experiment script adds before a plan line's --extra / --overrides
SCRIPT_TRAIN_BASE = {
    "experiments/core_acceptance.py": ["data=airplanes"],
    "experiments/own_collection.py": ["preset=meshes", "data.root=x", "num_clusters=2"],
    "experiments/type_benchmark.py": ["preset=meshes", "data.root=x", "num_clusters=2"],
    "experiments/shapenet_airplanes.py": ["preset=shapenet_airplanes"],
}


def script_overrides(argv: list[str]) -> list[str]:
    """The Hydra overrides a plan line hands an experiment script (--extra / --overrides)."""
    out, take = [], False
    for a in argv[2:]:
        if a.startswith("--"):
            take = a in ("--extra", "--overrides")
        elif take:
            out.append(a)
    return out


def test_regenerate_plan_composes_every_command(tmp_path):
    regen = load_script("regenerate_results")
    steps = regen.steps()
    names = [s.name for s in steps]
    assert len(set(names)) == len(names)
    for step in steps:
        assert set(step.needs) <= set(names[: names.index(step.name)]), step.name  # in order
        for line in command_lines(step):
            argv = shlex.split(line)
            if argv[0] == "cp":
                continue
            assert argv[0] == "python", line
            target = ROOT / argv[1]
            assert target.is_file(), f"{step.name}: {argv[1]} does not exist"
            if argv[1] in SCRIPT_TRAIN_BASE and script_overrides(argv):
                argv = ["python", "train.py", *SCRIPT_TRAIN_BASE[argv[1]], *script_overrides(argv)]
            if argv[1] in ("train.py", "evaluate.py"):
                overrides = [a for a in argv[2:] if not a.startswith("hydra.")]
                GlobalHydra.instance().clear()
                with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
                    cfg = compose(argv[1][:-3], overrides=[
                        *overrides, f"paths.output_dir={tmp_path}"])
                if step.name == "ablations" and argv[1] == "train.py":
                    # one budget for the full pipeline and every ablation (a fair Table 1)
                    assert cfg.data.max_shapes == 1000 and cfg.trainer.max_epochs == 7
                    assert cfg.num_clusters == 10
    ablations = next(s for s in steps if s.name == "ablations")
    lines = " ".join(command_lines(ablations))
    for exp in ("wo_atten", "wo_cont", "center_cont", "hier_b", "weak_sup"):
        assert f"experiment={exp} " in lines


def test_every_experiment_script_is_called_by_a_regenerate_step():
    regen = load_script("regenerate_results")
    called = {shlex.split(line)[1] for step in regen.steps() for line in command_lines(step)
              if shlex.split(line)[0] == "python"}
    scripts = {f"experiments/{p.name}" for p in (ROOT / "experiments").glob("*.py")}
    assert scripts - called == {"experiments/regenerate_results.py"}


def test_regenerate_cli_lists_and_rejects_unknown_steps():
    proc = script("regenerate_results.py", "--list")
    assert proc.returncode == 0, proc.stderr
    assert "## ablations" in proc.stdout and "experiment=weak_sup" in proc.stdout
    proc = script("regenerate_results.py", "--only", "nonsense")
    assert proc.returncode != 0 and "unknown step(s) ['nonsense']" in proc.stderr


def test_collect_metrics(tmp_path):
    for name, metrics in (("a", {"gt_auroc": 0.7, "nmi": 1.0}),
                          ("b", {"gt_auroc": 0.6, "epochs": 30, "note": "text"})):
        run = tmp_path / name
        (run / ".hydra").mkdir(parents=True)
        (run / "metrics.json").write_text(json.dumps(metrics))
        (run / ".hydra" / "overrides.yaml").write_text(f"- num_clusters={len(name)}\n")
    out = tmp_path / "all.csv"
    proc = script("collect_metrics.py", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(out.open()))
    assert [r["run"] for r in rows] == ["a", "b"]
    assert list(rows[0]) == ["run", "overrides", "gt_auroc", "nmi", "epochs"]  # union, no text
    assert rows[0]["overrides"] == "num_clusters=1"
    assert float(rows[1]["gt_auroc"]) == 0.6 and rows[0]["epochs"] == ""
    (tmp_path / "c").mkdir()
    proc = script("collect_metrics.py", str(tmp_path / "c"), "--out", str(out))
    assert proc.returncode != 0 and "c: no metrics.json" in proc.stderr


@pytest.mark.usefixtures("modelnet10")  # skips when ../shared/data is absent
def test_gallery_on_real_meshes(tmp_path):
    proc = script("gallery.py", "--limit", "1", "--samplings", "1", "--figures",
                  str(tmp_path / "fig"), "--page", str(tmp_path / "gallery.md"),
                  "--json", str(tmp_path / "gallery.json"), "--checkpoint", str(PRETRAINED))
    assert proc.returncode == 0, proc.stderr[-3000:]
    classes = sorted(p.name for p in (MODELNET / "meshes").iterdir() if p.is_dir())
    assert sorted(p.stem for p in (tmp_path / "fig").glob("*.png")) == classes
    records = json.loads((tmp_path / "gallery.json").read_text())["meshes"]
    assert [r["class"] for r in records] == classes
    import trimesh

    first = records[0]
    mesh = trimesh.load(MODELNET / "meshes" / first["class"] / first["split"] / f"{first['name']}.off",
                        process=False)
    assert first["faces"] == len(mesh.faces)
    assert all(0.0 <= r["mean_vertex_d"] <= 1.0 for r in records)
    page = (tmp_path / "gallery.md").read_text()
    assert page.count("![") == len(classes) and f"| {first['name']} |" in page
    proc = script("gallery.py", "--meshes", str(tmp_path / "nothing"))
    assert proc.returncode != 0 and "no <class>/<split>/*.off folders" in proc.stderr


def test_airplane_figures_compare_checkpoints(tmp_path):
    ckpts = []
    for c in (2, 3):
        run = tmp_path / f"c{c}"
        proc = subprocess.run([sys.executable, str(ROOT / "train.py"), *TINY, *TINY_SYNTHETIC,
                               f"num_clusters={c}", "logger=csv",
                               f"hydra.run.dir={run}"], cwd=ROOT, capture_output=True,
                              text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        ckpts.append(str(run / "checkpoints" / "last.ckpt"))
    out = tmp_path / "compare.png"
    proc = script("airplane_figures.py", "--checkpoint", *ckpts, "--labels", "C=2", "C=3",
                  "--per-type", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert out.stat().st_size > 10_000
    proc = script("airplane_figures.py", "--checkpoint", *ckpts, "--labels", "C=2",
                  "--out", str(out))
    assert proc.returncode != 0 and "1 given for 2 checkpoints" in proc.stderr


def test_network_free_baseline_clusters_and_scores(tmp_path):
    """Chamfer clustering + geometric contrast on a tiny tails set: the T-tail / low-tail
    split is large, so the clusters match the types and the contrast finds the stabiliser."""
    nfb = load_script("network_free_baseline")
    row = nfb.run("tails", 0, num_shapes=16, num_eval=6, num_points=256, pool_size=512)
    assert set(row) == {"pair", "seed", "nmi", "gt_auroc_geometric_contrast", "rarity_auroc",
                        "seconds"}
    assert row["nmi"] > 0.9
    assert row["gt_auroc_geometric_contrast"] > 0.9
    assert 0 <= row["rarity_auroc"] <= 1


# log parsing of readme_commands.py, learning_curve.py and d_by_part.py (no training)

@pytest.fixture(scope="module")
def readme():
    return load_script("readme_commands")


def test_training_progress_from_epoch_lines(readme, tmp_path):
    log = tmp_path / "run.log"
    log.write_text("[x][distinct.callbacks][INFO] - epoch 1/30 | nmi 0.01 | loss 7.5 | 420.0s\n"
                   "noise\n"
                   "[x][distinct.callbacks][INFO] - epoch 2/30 | nmi 0.32 | loss 3.9 | 410.0s\n")
    assert readme.training_progress(log) == {"epochs_done": 2, "epochs_total": 30,
                                             "epoch_s": 415.0}


def test_training_progress_inside_the_first_epoch(readme, tmp_path):
    # the rich progress bar rewrites one line with \r: elapsed 0:01:10, left 0:08:05
    log = tmp_path / "run.log"
    log.write_text("Epoch 0/29 ━━      10/246 0:00:20 • 0:09:00 0.4it/s\r"
                   "Epoch 0/29 ━━━━    30/246 0:01:10 • 0:08:05 0.4it/s loss: 7.1")
    progress = readme.training_progress(log)
    assert progress["epochs_done"] == 0 and progress["epochs_total"] == 30
    assert progress["epoch_s"] == 70 + 485
    assert readme.training_progress(tmp_path / "missing.log") == {}


def test_sweep_jobs(readme):
    assert readme.sweep_jobs(["-m", "loss.alpha=0.1,3,10", "optim.weight_decay=1e-4,1e-5,1e-6"]) == 9
    assert readme.sweep_jobs(["-m", "hydra/launcher=slurm", "seed=0,1,2",
                              "views.target=[-2,-1,0]", "hydra.launcher.x=a,b"]) == 3
    assert readme.sweep_jobs(["trainer.max_epochs=2"]) == 1


def test_predict_progress_from_the_tqdm_bar(readme, tmp_path):
    log = tmp_path / "predict.log"
    log.write_text("  1%|          | 9/899 [00:41<1:02:10,  4.2s/file]\r"
                   " 12%|█▏        | 110/899 [1:05:07<36:02,  2.7s/file]")
    assert readme.predict_progress(log) == {"files_done": 110, "files_total": 899,
                                            "elapsed_s": 3907}
    log.write_text("[x][distinct.predict][INFO] - checkpoint a.ckpt; 3 input file(s)\n")
    assert readme.predict_progress(log) == {}


def test_fill_leaves_where_a_run_writes_to_the_script(readme):
    from argparse import Namespace

    from test_readme_commands import Command

    args = Namespace(checkpoint="/runs/a/last.ckpt", classifier=None, modelnet_checkpoint=None)
    cmd = Command("python predict.py ckpt=$CKPT input=x out=outputs/gallery", "predict",
                  ["ckpt=outputs/train/quickstart/checkpoints/last.ckpt", "input=x",
                   "out=outputs/gallery", "hydra.run.dir=elsewhere"])
    assert readme.fill(cmd, args, {}) == (["ckpt=/runs/a/last.ckpt", "input=x"], None)
    # the same command with another out= is the same measurement
    plain = Command("python predict.py ckpt=$CKPT input=x", "predict",
                    ["ckpt=outputs/train/quickstart/checkpoints/last.ckpt", "input=x"])
    assert readme.command_key(cmd, readme.fill(cmd, args, {})[0]) == \
        readme.command_key(plain, readme.fill(plain, args, {})[0])
    # a training keeps an argument that happens to be called out=
    train = Command("python train.py out=1", "train", ["out=1"])
    assert readme.fill(train, args, {})[0] == ["out=1"]


def test_missing_hardware_names_what_is_needed(readme, monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(readme.shutil, "which", lambda name: None)
    assert "CUDA GPU" in readme.missing_hardware("python train.py trainer=gpu")
    assert "CUDA GPU" in readme.missing_hardware("python train.py trainer=ddp")
    assert readme.missing_hardware("python train.py trainer=ddp_cpu") is None
    assert "SLURM" in readme.missing_hardware("python train.py -m hydra/launcher=slurm seed=0,1")
    assert readme.missing_hardware("python train.py") is None


def test_learning_curve_reads_the_bank_nmi_of_each_epoch(tmp_path):
    curve = load_script("learning_curve")
    (tmp_path / "train.log").write_text(
        "[t][distinct.callbacks][INFO] - epoch 1/30 | cluster_acc 0.12 | min_size 328.0000 | "
        "nmi 0.0055 | loss 7.5 | 421.7s\n"
        "[t][distinct.callbacks][INFO] - epoch 2/30 | cluster_acc 0.39 | min_size 255.0000 | "
        "nmi 0.3257 | loss 3.9 | 412.0s\n")
    assert curve.epoch_nmi(tmp_path) == {1: 0.0055, 2: 0.3257}
    assert curve.epoch_nmi(tmp_path / "none") == {}


def test_d_by_part_means_and_auroc():
    from types import SimpleNamespace

    import numpy as np

    d_by_part = load_script("d_by_part").d_by_part
    # two shapes of two types, four points each: parts 0/1; the mask marks part 1
    held = SimpleNamespace(class_names=["a", "b"], part_names=["body", "engine"],
                           labels=np.array([0, 1]),
                           part_ids=np.array([[0, 0, 1, 1], [0, 0, 0, 1]]),
                           gt_mask=np.array([[0, 0, 1, 1], [0, 0, 0, 1]], dtype=bool))
    d = np.array([[0.1, 0.3, 0.9, 0.7], [0.8, 0.2, 0.2, 0.1]])
    rows = d_by_part(d, held)
    assert rows["a"] == {"auroc": 1.0, "mean_d": {"body": 0.2, "engine": 0.8}}
    assert rows["b"]["auroc"] == 0.0
    assert rows["b"]["mean_d"] == {"body": 0.4, "engine": 0.1}


def test_features_by_part_lengths_and_zero_shares():
    from types import SimpleNamespace

    import numpy as np
    import torch

    features_by_part = load_script("d_by_part").features_by_part
    # refined features: shape 0 has (3, 4) on its engine and zeros on its body; the body's
    # second point has one live channel (0, 1)
    refined = torch.tensor([[[0.0, 0.0], [0.0, 1.0], [3.0, 4.0]],
                            [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]])
    det = SimpleNamespace(num_points=3, device="cpu",
                          net=lambda x: {"refined": refined[: len(x)]})
    held = SimpleNamespace(class_names=["a", "b"], part_names=["body", "engine"],
                           labels=np.array([0, 1]), points=np.zeros((2, 5, 3)),
                           part_ids=np.array([[0, 0, 1, 0, 0], [0, 1, 1, 0, 0]]))
    rows = features_by_part(det, held)
    assert rows["a"] == {"body": {"feature_length": 0.5, "zero_share": 0.5},
                         "engine": {"feature_length": 5.0, "zero_share": 0.0}}
    assert rows["b"]["engine"] == {"feature_length": 0.0, "zero_share": 1.0}


def test_feature_contrast_is_the_cluster_contrast_of_unit_feature_distances():
    import numpy as np

    feature_contrast = load_script("d_by_part").feature_contrast
    rng = np.random.default_rng(0)
    points, reference = rng.normal(size=(2, 5, 3)), rng.normal(size=(3, 4, 3))

    def net(x):  # features = the points themselves
        return {"refined": x, "features": x}

    got = feature_contrast(net, points, np.array([0, 1]), reference, np.array([0, 1, 1]))
    unit = lambda a: a / np.linalg.norm(a, axis=-1, keepdims=True)  # noqa: E731
    q, r = unit(points), unit(reference)
    nearest = np.sqrt(((q[:, :, None, None] - r[None, None]) ** 2).sum(-1)).min(-1)  # S N R
    want = np.stack([nearest[0, :, 1:].mean(-1) - nearest[0, :, 0],
                     nearest[1, :, 0] - nearest[1, :, 1:].mean(-1)])
    assert got.shape == (2, 5) and got.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


def test_crop_evidence_log_probability_of_the_own_cluster():
    import numpy as np
    import torch

    crop_evidence = load_script("d_by_part").crop_evidence
    centroids = np.array([[1.0, 0, 0], [0, 1.0, 0]])

    def net(x):  # g of a crop: the unit mean of its points
        return {"g": torch.nn.functional.normalize(x.mean(dim=1), dim=-1)}

    points = np.array([[[1.0, 0, 0], [1.0, 0.1, 0], [0.9, 0, 0], [1.0, 0, 0.1]]])
    g = points[0].mean(0) / np.linalg.norm(points[0].mean(0))
    logits = centroids @ g / 0.07
    own = logits[1] - np.log(np.exp(logits).sum())  # about -12: p(cluster 1) is small
    # every crop is the whole cloud: every point gets log p(cluster 1)
    np.testing.assert_allclose(crop_evidence(net, points, np.array([1]), centroids, 1.0, 3),
                               np.full((1, 4), own), rtol=1e-4)
    # one crop of half the points: the points outside it get the shape's lowest score
    half = crop_evidence(net, points, np.array([1]), centroids, 0.5, 1)
    assert half.shape == (1, 4) and np.ptp(half) == 0


def test_train_run_launches_once_and_resumes(tmp_path):
    """train_run passes the overrides, the run folder and the no-progress-bar flag, logs the
    output, and does not train a run whose metrics.json exists."""
    from distinct.experiment_runs import train_run

    script = tmp_path / "train.py"
    script.write_text(
        "import json, pathlib, sys\n"
        "args = sys.argv[1:]\n"
        "run = pathlib.Path(next(a for a in args if a.startswith('hydra.run.dir='))[14:])\n"
        "run.mkdir(parents=True)\n"
        "(run / 'metrics.json').write_text(json.dumps({'args': args}))\n"
        "print('trained', pathlib.Path.cwd())\n")
    run_dir, log = tmp_path / "runs" / "a_s0", tmp_path / "runs" / "a_s0.log"
    first = train_run(script, ["seed=3", "x=1"], run_dir, log)
    assert first["rc"] == 0 and first["wall_s"] >= 0
    args = json.loads((run_dir / "metrics.json").read_text())["args"]
    assert args == ["seed=3", "x=1", f"hydra.run.dir={run_dir}",
                    "trainer.enable_progress_bar=false"]
    assert log.read_text().strip() == f"trained {tmp_path}"
    assert train_run(script, ["seed=3"], run_dir, log) == {}  # finished: not trained again


def test_shapenet_agreement_expands_run_folders(tmp_path):
    expand_starts = load_script("shapenet_airplanes").expand_starts
    run = tmp_path / "default_s2"
    run.mkdir()
    (run / "metrics.json").write_text(json.dumps({"restarts": [{"seed": 2}, {"seed": 1002}]}))
    assert expand_starts([str(run), "7=x.ckpt"]) == [
        f"2={run}/checkpoints/attempt0.ckpt", f"1002={run}/checkpoints/attempt1.ckpt",
        "7=x.ckpt"]
