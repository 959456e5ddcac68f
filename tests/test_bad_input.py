"""Bad input: one clear error naming the problem, skipped files listed, work never lost."""

from __future__ import annotations

import hashlib
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import MODELNET, ROOT, TINY, TINY_SYNTHETIC, compose_config

import distinct.data.sources as sources
from distinct.checkpointing import CheckpointError
from distinct.data.sources import ShapeLoadError, load_mesh_folder
from distinct.train import train

# every way a file inside a mesh folder can be broken, with the reason we expect
BROKEN = {
    "chair/corrupt.off": (b"OFF\n3 1 0\n0 0\nbroken", None),
    "chair/empty.obj": (b"", None),
    "chair/zero_area.obj": (b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "surface area"),
    "chair/nan_vertex.obj": (b"v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "NaN or inf"),
    "toilet/inf_vertex.off": (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 inf 0\n3 0 1 2\n", "NaN or inf"),
    "toilet/image.ply": (b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4, None),
    "toilet/junk.stl": (bytes(np.random.default_rng(0).integers(0, 256, 300, dtype=np.uint8)),
                        None),
    "toilet/bad_index.off": (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", None),
    "toilet/no_faces.off": (b"OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", "no faces"),
}
GOOD = [("chair", "chair_0002.off"), ("chair", "chair_0007.off"),
        ("toilet", "toilet_0004.off"), ("toilet", "toilet_0008.off")]


@pytest.fixture
def mesh_folder(tmp_path, modelnet10):
    root = tmp_path / "meshes"
    for cls, name in GOOD:
        (root / cls).mkdir(parents=True, exist_ok=True)
        shutil.copy(MODELNET / "meshes" / cls / "train" / name, root / cls / name)
    return root


def add_broken(root: Path) -> None:
    for rel, (data, _) in BROKEN.items():
        (root / rel).write_bytes(data)
    (root / "chair" / "unreadable.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")


@pytest.fixture
def unreadable(monkeypatch):
    """``unreadable.off`` raises PermissionError (chmod does not stop root, who runs CI)."""
    real = Path.read_bytes

    def read_bytes(self):
        if self.name == "unreadable.off":
            raise PermissionError(13, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", read_bytes)


def mesh_cfg(root, run_dir, *extra):
    return compose_config([*TINY, "preset=meshes", f"data.root={root}", "data.cache_dir=null",
                           "data.pool_size=256", "num_clusters=2", *extra], run_dir)


def test_broken_files_are_skipped_listed_and_the_rest_trains(mesh_folder, tmp_path, unreadable):
    add_broken(mesh_folder)
    run_dir = tmp_path / "run"
    with pytest.warns(UserWarning, match="skipping mesh"):
        metrics = train(mesh_cfg(mesh_folder, run_dir))
    assert metrics["skipped_inputs"] == len(BROKEN) + 1 and metrics["epochs"] == 1
    # a folder's first clusters come from aligned parts, with their test; a verdict on types
    assert 0.0 < metrics["first_clustering_p_value"] <= 1.0
    assert metrics["first_clustering_separated"] in (0.0, 1.0)
    assert metrics["types_test"] in ("all", "cluster_silhouette", "cluster_stability",
                                     "cluster_descriptor_support")
    assert np.isfinite(metrics["cluster_descriptor_support"])  # measured in the descriptor
    listed = dict(line.split("\t") for line in
                  (run_dir / "skipped_inputs.txt").read_text().splitlines())
    assert sorted(Path(p).name for p in listed) == sorted(
        [Path(r).name for r in BROKEN] + ["unreadable.off"])
    for rel, (_, reason) in BROKEN.items():
        if reason:
            assert reason in listed[str(mesh_folder / rel)], (rel, listed[str(mesh_folder / rel)])
    assert "PermissionError" in listed[str(mesh_folder / "chair" / "unreadable.off")]
    assert (run_dir / "checkpoints" / "last.ckpt").is_file()


def test_strict_turns_a_skip_into_an_error_before_training(mesh_folder, tmp_path):
    (mesh_folder / "chair" / "zero_area.obj").write_bytes(BROKEN["chair/zero_area.obj"][0])
    with pytest.raises(ShapeLoadError, match=r"zero_area\.obj: .*surface area.*data\.strict"):
        train(mesh_cfg(mesh_folder, tmp_path / "run", "data.strict=true"))
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_missing_path_is_one_clear_error_from_the_cli(tmp_path):
    missing = tmp_path / "no-such-folder"
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "preset=meshes",
                           f"data.root={missing}", "hydra.run.dir=outputs/run"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert f"FileNotFoundError: data.root: folder not found: {missing}" in proc.stderr


def test_empty_folder_and_missing_h5_name_the_path(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"no mesh files .* found under .*empty"):
        train(mesh_cfg(tmp_path / "empty", tmp_path / "run"))
    cfg = compose_config([*TINY, "data=h5", f"data.path={tmp_path}/nope.h5"], tmp_path / "run")
    with pytest.raises(FileNotFoundError, match="HDF5 file not found: .*nope.h5"):
        train(cfg)


def test_a_folder_of_only_broken_files_is_an_error(tmp_path):
    root = tmp_path / "broken"
    root.mkdir()
    (root / "a.obj").write_bytes(b"")
    (root / "b.off").write_bytes(b"OFF\n")
    with pytest.warns(UserWarning), pytest.raises(ShapeLoadError, match="none of the 2 mesh"):
        load_mesh_folder(root, cache_dir=None)


def test_one_triangle_still_samples_by_area(tmp_path):
    (tmp_path / "one_triangle.obj").write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    col = load_mesh_folder(tmp_path, pool_size=2048, cache_dir=None)
    assert col.points.shape == (1, 2048, 3)  # 3 vertices, 1 face, 2048 surface samples
    # the normalisation is a shift + scale: every sample stays in the triangle's plane
    pts = col.points[0]
    assert np.allclose(pts[:, 2], pts[0, 2], atol=1e-6)


def test_sampling_is_proportional_to_face_area(tmp_path):
    # two disjoint triangles with areas 1 : 3 (right triangles, legs 1x2 and 3x2)
    (tmp_path / "two.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 2 0\nv 10 0 0\nv 13 0 0\n"
                                      "v 10 2 0\nf 1 2 3\nf 4 5 6\n")
    pts = sources._sample_mesh_file(tmp_path / "two.obj", 8000, seed=0)
    # the normalisation maps the gap between the triangles to the middle: split on x
    right = (pts[:, 0] > (pts[:, 0].min() + pts[:, 0].max()) / 2).mean()
    assert right == pytest.approx(0.75, abs=0.02)


def test_pickled_cache_entry_is_never_unpickled(mesh_folder, tmp_path):
    cache = tmp_path / "cache"
    first = load_mesh_folder(mesh_folder, pool_size=64, cache_dir=cache)
    path = mesh_folder / "chair" / "chair_0002.off"
    key = hashlib.sha1(path.read_bytes() + b"|64|0").hexdigest()
    assert (cache / f"{key}.npy").is_file()
    np.save(cache / f"{key}.npy", np.array([Exploit()], dtype=object), allow_pickle=True)
    again = load_mesh_folder(mesh_folder, pool_size=64, cache_dir=cache)  # resamples it
    assert np.array_equal(first.points, again.points)
    assert not (tmp_path / "pwned").exists()


class Exploit:
    def __reduce__(self):
        return (Path.touch, (Path(__file__).parent / "pwned",))


def test_nan_loss_stops_names_the_step_and_keeps_the_last_good_checkpoint(tmp_path,
                                                                          monkeypatch):
    from distinct import checkpointing
    from distinct.losses import JointLoss

    calls, saved = [], []
    forward = JointLoss.forward

    def nan_from_the_fourth_step(self, *args, **kwargs):
        terms = forward(self, *args, **kwargs)
        calls.append(1)
        if len(calls) >= 4:  # 8 shapes / batch 4 = 2 steps per epoch: epoch 2, step 3
            terms["loss"] = terms["loss"] * float("nan")
        return terms

    save = checkpointing.AtomicCheckpointIO.save_checkpoint

    def recording_save(self, checkpoint, path, storage_options=None):
        saved.append(Path(path).name)
        return save(self, checkpoint, path, storage_options)

    monkeypatch.setattr(JointLoss, "forward", nan_from_the_fourth_step)
    monkeypatch.setattr(checkpointing.AtomicCheckpointIO, "save_checkpoint", recording_save)
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "trainer.max_epochs=3",
                          "trainer.limit_train_batches=null"], tmp_path)
    last = tmp_path / "checkpoints" / "last.ckpt"
    with pytest.raises(FloatingPointError, match=r"non-finite loss \(nan\) at epoch 2, step 3"
                       rf".*last good checkpoint is {last}"):
        train(cfg)
    assert set(saved) == {"last.ckpt"}  # at the end of epoch 1, through the atomic writer
    state = torch.load(last, weights_only=True)
    assert state["epoch"] == 0 and state["global_step"] == 2
    assert all(torch.isfinite(v).all() for v in state["state_dict"].values()
               if v.is_floating_point())
    assert not (tmp_path / "metrics.json").exists()


# ------------------------------------------------------------------ checkpoints (security)
class Payload:
    def __reduce__(self):
        return (Path.touch, (Path(__file__).parent / "pwned_ckpt",))


@pytest.mark.parametrize("kind", ["missing", "foreign", "pickle", "garbage", "inference"])
def test_resume_rejects_checkpoints_that_are_not_ours(tmp_path, kind):
    ckpt = tmp_path / "x.ckpt"
    if kind == "foreign":
        torch.save({"state_dict": {"w": torch.ones(2)}, "epoch": 3}, ckpt)
    elif kind == "pickle":
        ckpt.write_bytes(pickle.dumps(Payload()))
    elif kind == "garbage":
        ckpt.write_bytes(b"\x00not a checkpoint")
    elif kind == "inference":  # ours, but only what prediction needs: cannot continue
        torch.save({"state_dict": {}, "distinct": {"format": 1, "config": {}}}, ckpt)
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, f"ckpt_path={ckpt}"], tmp_path / "run")
    expected = {"missing": "checkpoint not found", "foreign": "not a distinct checkpoint",
                "pickle": "not a readable distinct checkpoint",
                "garbage": "not a readable distinct checkpoint",
                "inference": "cannot resume training from it, it lacks optimizer_states"}[kind]
    with pytest.raises(CheckpointError, match=expected):
        train(cfg)
    assert not (tmp_path / "pwned_ckpt").exists() and not Path(__file__).with_name(
        "pwned_ckpt").exists()
    assert not (tmp_path / "run" / "checkpoints").exists()  # nothing trained


def test_unknown_d_rule_fails_before_training(tmp_path):
    cfg = compose_config([*TINY, *TINY_SYNTHETIC, "scoring.rule=no_such_rule"], tmp_path)
    with pytest.raises(ValueError, match="scoring.rule='no_such_rule'"):
        train(cfg)
    assert not (tmp_path / "checkpoints").exists()  # nothing trained
