import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import MODELNET

import distinct.data.sources as sources
from distinct.data.sources import load_mesh_folder

MESHES = MODELNET / "meshes"


@pytest.fixture
def small_folder(tmp_path, modelnet10):
    """Two classes x two real ModelNet meshes, in root/<class>/<split>/ layout."""
    root = tmp_path / "meshes"
    for cls in ("chair", "toilet"):
        for split in ("train", "test"):
            files = sorted((MESHES / cls / split).glob("*.off"))[:1]
            (root / cls / split).mkdir(parents=True)
            for f in files:
                shutil.copy(f, root / cls / split / f.name)
    return root


def test_loads_classes_from_first_folder_and_split(small_folder, tmp_path):
    col = load_mesh_folder(small_folder, pool_size=256, split="train", cache_dir=tmp_path / "c")
    assert len(col) == 2 and col.class_names == ["chair", "toilet"]
    assert col.labels.tolist() == [0, 1]
    assert col.points.shape == (2, 256, 3)
    norms = np.linalg.norm(col.points, axis=2)
    assert np.allclose(norms.max(1), 1, atol=1e-5)
    assert np.allclose(col.points.mean(1), 0, atol=1e-5)
    everything = load_mesh_folder(small_folder, pool_size=256, cache_dir=tmp_path / "c")
    assert len(everything) == 4


def test_samples_lie_on_the_surface(small_folder, tmp_path):
    import trimesh

    path = sorted(small_folder.rglob("*.off"))[0]
    mesh = trimesh.load(path, force="mesh")
    pts = sources._sample_mesh_file(path, 200, seed=0)
    # undo the normalisation using the same seed's raw samples
    raw, _ = trimesh.sample.sample_surface(mesh, 200, seed=0)
    _, dist, _ = trimesh.proximity.closest_point(mesh, raw)
    assert dist.max() < 1e-6 * mesh.scale + 1e-9
    assert np.allclose(pts, sources.normalize_unit_sphere(np.asarray(raw)), atol=1e-5)


def test_cache_avoids_resampling(small_folder, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    first = load_mesh_folder(small_folder, pool_size=128, cache_dir=cache)
    assert len(list(cache.glob("*.npy"))) == 4

    def fail(*a, **k):
        raise AssertionError("resampled although cached")

    monkeypatch.setattr(sources, "_sample_mesh_file", fail)
    second = load_mesh_folder(small_folder, pool_size=128, cache_dir=cache)
    assert np.array_equal(first.points, second.points)


def test_broken_files_are_skipped_and_listed(small_folder, tmp_path):
    (small_folder / "chair" / "train" / "garbage.off").write_text("OFF\n3 1 0\n0 0\nbroken")
    (small_folder / "chair" / "train" / "empty.obj").write_text("")
    (small_folder / "chair" / "train" / "flat.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")  # zero area
    with pytest.warns(UserWarning, match="skipping mesh"):
        col = load_mesh_folder(small_folder, pool_size=64, split="train", cache_dir=None)
    assert len(col) == 2
    assert sorted(Path(p).name for p, _ in col.skipped) == ["empty.obj", "flat.obj",
                                                             "garbage.off"]
    with pytest.raises(ValueError, match=r"cannot use mesh .*(empty|flat|garbage)"):
        load_mesh_folder(small_folder, pool_size=64, split="train", cache_dir=None, strict=True)


def test_missing_and_empty_folders_name_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="does-not-exist"):
        load_mesh_folder(tmp_path / "does-not-exist")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no mesh files"):
        load_mesh_folder(tmp_path / "empty")
