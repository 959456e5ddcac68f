"""Untrusted inputs: a checkpoint cannot choose what runs, no file name crashes a run, no
result is overwritten, nonsensical settings fail first, and every error is one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from conftest import CONF, ROOT, TINY, TINY_SYNTHETIC, compose_config
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from distinct.checkpointing import (
    AtomicCheckpointIO,
    CheckpointError,
    build_network,
    check_resume_checkpoint,
    register_block,
)
from distinct.classifier import load_classifier
from distinct.config_schema import PREDICT_SCHEMA, TRAIN_SCHEMA, ConfigError, validate_config
from distinct.data.readers import check_points, read_shapes
from distinct.data.sources import display_name, load_mesh_folder
from distinct.detector import Detector
from distinct.predict import OutputExistsError, check_out_dir, run_prediction
from distinct.train import train

NON_UTF8 = [b"bad\xff\xfe", b"caf\xe9"]  # invalid UTF-8; latin-1 "café"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A tiny finished training run (its last.ckpt is resumable and scores shapes)."""
    out = tmp_path_factory.mktemp("run")
    train(compose_config([*TINY, *TINY_SYNTHETIC], out))
    return out


@pytest.fixture(scope="module")
def ckpt(run):
    return run / "checkpoints" / "last.ckpt"


def crafted(path: Path, backbone, attention=None, key="distinct", pooling=None) -> Path:
    """A tensors-only checkpoint (passes ``weights_only``) whose config names ``backbone``."""
    config = {"backbone": backbone,
              "attention": attention or {"_target_": "distinct.models.attention.NoAttention"},
              "num_points": 128}
    if pooling is not None:
        config["pooling"] = pooling
    body = {"format": 1, "config": config if key == "distinct" else {"net": backbone}}
    torch.save({"state_dict": {"net.w": torch.zeros(1)}, key: body}, path)
    return path


def mesh_bytes(kind: int) -> bytes:
    mesh = [trimesh.creation.box(), trimesh.creation.icosphere(subdivisions=1),
            trimesh.creation.cylinder(radius=0.5, height=2.0, sections=12),
            trimesh.creation.cone(radius=1.0, height=1.5, sections=12)][kind % 4]
    return mesh.export(file_type="off").encode()


def write_file(folder: Path, name: bytes, data: bytes) -> bytes:
    """A file named with raw bytes (not necessarily UTF-8); returns its full byte path."""
    os.makedirs(os.fsencode(folder), exist_ok=True)
    path = os.path.join(os.fsencode(folder), name)
    with open(path, "wb") as f:
        f.write(data)
    return path


# ------------------------------------------------------ 1. a checkpoint names no callable
def test_a_checkpoint_cannot_call_write_text(tmp_path):
    victim = tmp_path / "written_by_checkpoint.txt"
    path = crafted(tmp_path / "evil.ckpt",
                   {"_target_": "pathlib.Path.write_text", "_args_": [str(victim), "pwned"]})
    with pytest.raises(CheckpointError, match=r"evil\.ckpt: config\.backbone\._target_="
                                              r"'pathlib\.Path\.write_text' is not a "
                                              r"registered network block"):
        Detector.from_checkpoint(path, device="cpu")
    assert not victim.exists()


@pytest.mark.parametrize("case", ["nested", "args", "in_distinct", "attention", "pooling",
                                  "classifier"])
def test_only_registered_blocks_anywhere_in_the_tree(tmp_path, ckpt, case):
    victim = tmp_path / "copy.ckpt"
    write = {"_target_": "shutil.copyfile", "_args_": [str(ckpt), str(victim)]}
    good = {"_target_": "distinct.models.backbones.PointNetBackbone", "out_channels": 16}
    backbone, attention, named = good, None, "shutil.copyfile"
    if case == "nested":
        backbone = {**good, "local_mlp": [write]}
    elif case == "args":
        backbone = {**good, "_args_": [write]}
    elif case == "in_distinct":  # our own package, but not a model class
        backbone = {"_target_": "distinct.checkpointing.export_inference_checkpoint",
                    "_args_": [str(ckpt), str(victim)]}
        named = "distinct.checkpointing.export_inference_checkpoint"
    elif case == "attention":
        attention = write
    if case == "pooling":
        path = crafted(tmp_path / "p.ckpt", backbone, pooling=write)
        with pytest.raises(CheckpointError, match=r"config\.pooling\._target_='shutil"):
            Detector.from_checkpoint(path, device="cpu")
    elif case == "classifier":
        path = crafted(tmp_path / "c.ckpt", write, key="distinct_classifier")
        with pytest.raises(CheckpointError, match=named):
            load_classifier(path)
    else:
        path = crafted(tmp_path / "x.ckpt", backbone, attention)
        with pytest.raises(CheckpointError, match=named):
            Detector.from_checkpoint(path, device="cpu")
    assert not victim.exists()


def test_special_keys_and_non_data_values_are_refused():
    backbone = {"_target_": "distinct.models.backbones.PointNetBackbone"}
    attention = {"_target_": "distinct.models.attention.NoAttention"}
    for bad in ({**backbone, "_partial_": True}, {**backbone, "head": torch.zeros(1)},
                {**backbone, "local_mlp": {"_args_": [1]}}, "distinct.models.backbones"):
        with pytest.raises(CheckpointError):
            build_network({"backbone": bad, "attention": attention})
    net = build_network({"backbone": {**backbone, "out_channels": 16}, "attention": attention})
    assert net.feature_dim == 16


def test_a_registered_own_block_builds(tmp_path):
    class Tiny(torch.nn.Module):
        out_channels = 4

        def forward(self, x):
            return x.repeat(1, 1, 2)[..., :4]

    register_block("backbone", Tiny, target="my.Tiny")
    net = build_network({"backbone": {"_target_": "my.Tiny"},
                         "attention": {"_target_": "distinct.models.attention.NoAttention"}})
    assert isinstance(net.backbone, Tiny)


# ------------------------------------------------------ 2. file names that are not UTF-8
def test_non_utf8_names_train_and_list_exactly(tmp_path):
    root = tmp_path / "meshes"
    for i, name in enumerate([*NON_UTF8, b"plain", b"other"]):
        write_file(root / ("a" if i % 2 else "b"), name + b".off", mesh_bytes(i))
    broken = write_file(root / "a", b"broken\xff.off", b"OFF\n3 1 0\n0 0\nbroken")
    run_dir = tmp_path / "run"
    cfg = compose_config([*TINY, "preset=meshes", f"data.root={root}", "data.pool_size=256",
                          f"data.cache_dir={tmp_path / 'cache'}", "num_clusters=2"],
                         run_dir)
    with pytest.warns(UserWarning, match=r"skipping mesh .*broken\\xff\.off"):
        metrics = train(cfg)
    assert metrics["skipped_inputs"] == 1 and metrics["epochs"] == 1
    listed = (run_dir / "skipped_inputs.txt").read_bytes()
    assert listed.startswith(broken + b"\t") and listed.count(b"\n") == 1
    # the cache is keyed by content: a second read uses it for every file, names included
    cached = sorted((tmp_path / "cache").glob("*.npy"))
    assert len(cached) == 4
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        collection = load_mesh_folder(root, pool_size=256, cache_dir=tmp_path / "cache")
    assert sorted((tmp_path / "cache").glob("*.npy")) == cached
    assert sorted(os.fsencode(s) for s in collection.sources) == sorted(
        os.path.join(os.fsencode(root), d, n + b".off")
        for d, n in ((b"b", NON_UTF8[0]), (b"a", NON_UTF8[1]), (b"b", b"plain"), (b"a", b"other")))
    assert "b__bad\\xff\\xfe" in collection.names  # printable labels
    assert all(n.encode("utf-8") for n in collection.names)


def predict_cfg(*overrides):
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("predict", overrides=[*overrides, "progress=false"])


def test_non_utf8_names_round_trip_through_predict(ckpt, tmp_path):
    folder = tmp_path / "in"
    sources = [write_file(folder, n + b".off", mesh_bytes(i)) for i, n in enumerate(NON_UTF8)]
    write_file(folder, b"junk\xfe.off", b"OFF\n")  # skipped, and named in the outputs
    out = tmp_path / "out"
    with pytest.warns(UserWarning, match="skipping"):
        run_prediction(predict_cfg(f"ckpt={ckpt}", f"input={folder}", f"out={out}",
                                   "predict.num_points=128"))
    written = set(os.listdir(os.fsencode(out)))
    for name in NON_UTF8:
        assert {name + s for s in (b".npz", b".txt", b"_colored.ply", b".png")} <= written
    summary = json.loads((out / "summary.json").read_text(encoding="ascii"))
    assert sorted(os.fsencode(s["source"]) for s in summary["shapes"]) == sorted(sources)
    assert [os.fsencode(s["name"]) for s in summary["shapes"]] == NON_UTF8
    assert os.fsencode(summary["skipped"][0]["source"]).endswith(b"junk\xfe.off")
    page = (out / "index.html").read_bytes().decode("utf-8")  # valid UTF-8
    assert 'src="bad%FF%FE.png"' in page and 'src="caf%E9.png"' in page
    assert "<figcaption>bad\\xff\\xfe" in page and "junk\\xfe.off" in page


def test_display_name_keeps_utf8_and_escapes_the_rest():
    assert display_name("café") == "café"
    assert display_name(os.fsdecode(b"caf\xe9")) == "caf\\xe9"


# ------------------------------------------------------ 3. no result is overwritten
def test_a_second_run_into_the_same_out_is_refused(ckpt, tmp_path):
    first, second = tmp_path / "first.xyz", tmp_path / "second.xyz"
    rng = np.random.default_rng(0)
    np.savetxt(first, rng.normal(size=(200, 3)))
    np.savetxt(second, rng.normal(size=(200, 3)))
    out = tmp_path / "out"
    run_prediction(predict_cfg(f"ckpt={ckpt}", f"input={first}", f"out={out}",
                               "export.outputs=[npz]"))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(OutputExistsError, match=r"out=.*out already holds 2 files of another "
                                                r"run \(first\.npz, summary\.json\).*"
                                                r"overwrite=true"):
        run_prediction(predict_cfg(f"ckpt={ckpt}", f"input={second}", f"out={out}",
                                   "export.outputs=[npz]"))
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing touched
    run_prediction(predict_cfg(f"ckpt={ckpt}", f"input={second}", f"out={out}",
                               "export.outputs=[npz]", "overwrite=true"))
    assert json.loads((out / "summary.json").read_text())["input"] == str(second)
    assert (out / "first.npz").read_bytes() == before["first.npz"]  # other files kept


def test_hydra_run_folder_counts_as_empty(tmp_path):
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text("x: 1\n")
    (tmp_path / "predict.log").write_text("")
    check_out_dir(tmp_path)  # Hydra's own files only: accepted
    check_out_dir(tmp_path / "missing")


# ------------------------------------------------------ 4. nonsensical values
@pytest.mark.parametrize(("override", "message"), [
    ("data.num_points=-3", "data.num_points=-3: must be an integer >= 1"),
    ("data.num_points=0", "data.num_points=0: must be an integer >= 1"),
    ("data.num_points=2.5", "data.num_points=2.5: must be an integer >= 1"),
    ("loss.alpha=-1", "loss.alpha=-1: must be a number >= 0"),
    ("loss.dropout=1", r"loss.dropout=1: must be a number in \[0, 1\)"),
    ("optim.lr=0", "optim.lr=0: must be a number > 0"),
    ("callbacks.recluster.bank_batch_size=0",
     "callbacks.recluster.bank_batch_size=0: must be an integer >= 1"),
    ("callbacks.recluster.release_silhouette=2",
     r"callbacks.recluster.release_silhouette=2: must be null or a number in \[-1, 1\]"),
    ("callbacks.checkpoint.every_n_epochs=0",
     "callbacks.checkpoint.every_n_epochs=0: must be an integer >= 1"),
])
def test_bad_values_fail_before_any_work(tmp_path, override, message):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, override], tmp_path)
    with pytest.raises(ConfigError, match=message):
        train(cfg)
    assert not (tmp_path / "checkpoints").exists()




def test_every_config_option_passes_the_schema(tmp_path):
    for group in ("data", "backbone", "attention", "pooling", "loss", "cluster", "callbacks",
                  "trainer", "experiment"):
        for option in sorted(p.stem for p in (CONF / group).glob("*.yaml")):
            validate_config(compose_config([f"{group}={option}"], tmp_path), TRAIN_SCHEMA)
    validate_config(predict_cfg("input=x"), PREDICT_SCHEMA)
    with pytest.raises(ConfigError, match="predict.samplings=0: must be an integer >= 1"):
        validate_config(predict_cfg("input=x", "predict.samplings=0"), PREDICT_SCHEMA)


@pytest.mark.parametrize(("override", "message"), [
    ("data.num_points=256", "data.num_points differs: the checkpoint has 128, this run 256"),
    ("backbone=pointnet", "backbone differs: the checkpoint has "
                          "'distinct.models.backbones.PointCNNBackbone', this run "
                          "'distinct.models.backbones.PointNetBackbone'"),
    ("backbone.out_channels=64", "backbone.out_channels differs: the checkpoint has 128"),
    ("pooling=max", "pooling differs: the checkpoint has "
                    "'distinct.models.pooling.MeanPooling', this run "
                    "'distinct.models.pooling.MaxPooling'"),
])
def test_resume_with_other_settings_names_the_option(ckpt, tmp_path, override, message):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, f"ckpt_path={ckpt}", override], tmp_path)
    with pytest.raises(CheckpointError, match=message):
        train(cfg)
    assert not (tmp_path / "checkpoints").exists()


# ------------------------------------------------------ 5. errors a person can read
def error_lines(proc):
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    return [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]


def test_evaluate_names_a_bad_checkpoint_in_one_line(tmp_path):
    path = crafted(tmp_path / "evil.ckpt", {"_target_": "builtins.print"})
    proc = subprocess.run([sys.executable, str(ROOT / "evaluate.py"), "task=gt",
                           f"task.checkpoints={{evil:{path}}}", "hydra.run.dir=out"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    (line,) = error_lines(proc)
    assert "evil.ckpt" in line and "builtins.print" in line


@pytest.mark.parametrize("case", ["all_bad", "empty"])
def test_unusable_data_folder_is_one_error_line(tmp_path, case):
    root = tmp_path / "data"
    root.mkdir()
    if case == "all_bad":
        (root / "a.off").write_bytes(b"OFF\n3 1 0\n0 0\nbroken")
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "preset=meshes",
                           f"data.root={root}", "data.cache_dir=null", "hydra.run.dir=out"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    (line,) = error_lines(proc)
    assert str(root) in line and ("none of the 1 mesh files" if case == "all_bad"
                                  else "no mesh files") in line


def test_transposed_arrays_are_read_as_columns(tmp_path):
    cloud = np.random.default_rng(0).normal(size=(50, 3))
    np.save(tmp_path / "cols.npy", cloud.T)
    with pytest.warns(UserWarning, match=r"\(3, 50\) array is read as 50 points"):
        (shape,) = read_shapes(tmp_path / "cols.npy")
    np.testing.assert_array_equal(shape.points, cloud)
    np.save(tmp_path / "stack.npy", np.stack([cloud.T, cloud.T]))  # (S, 3, N)
    with pytest.warns(UserWarning, match="points stored as columns"):
        assert [s.points.shape for s in read_shapes(tmp_path / "stack.npy")] == [(50, 3)] * 2


@pytest.mark.parametrize("points", [np.eye(3)[:2], np.ones((500, 3)),
                                    np.repeat(np.eye(3), 100, axis=0)])
def test_too_few_distinct_points_warn(points):
    with pytest.warns(UserWarning, match="distinct point"):
        check_points(points, "cloud")


def test_enough_distinct_points_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_points(np.random.default_rng(0).normal(size=(500, 3)), "cloud")


def test_stale_temp_files_of_dead_writers_are_removed_on_resume(ckpt, tmp_path):
    folder = tmp_path / "checkpoints"
    folder.mkdir()
    last = folder / "last.ckpt"
    last.write_bytes(ckpt.read_bytes())
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = folder / f".last.ckpt.{dead}.tmp"
    live = folder / f".last.ckpt.{os.getppid()}.tmp"  # a running process's save in flight
    for path in (stale, live):
        path.write_bytes(b"half a checkpoint")
    check_resume_checkpoint(last)
    assert not stale.exists() and live.exists()
    stale.write_bytes(b"half a checkpoint")
    AtomicCheckpointIO().save_checkpoint({"x": torch.ones(1)}, folder / "other.ckpt")
    assert not stale.exists() and live.exists()
