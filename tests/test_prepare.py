"""``python -m distinct.data.prepare``: HDF5 files from small stand-ins of the public downloads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from distinct.data.prepare import (
    PrepareError,
    SourceNotFoundError,
    classify_airplane,
    engine_groups,
    main,
    prepare_modelnet10,
    prepare_shapenet_airplanes,
)
from distinct.data.sources import load_h5

# ----------------------------------------------------------------------------- ModelNet10

DRESSER_EXTENTS = {"dresser_0001": (1.0, 2.0, 0.5), "dresser_0002": (0.4, 0.4, 1.2),
                   "dresser_0100": (2.0, 1.0, 1.0)}


def _desk(width: float) -> trimesh.Trimesh:
    """A top on two side panels, all boxes: every axis-aligned extreme lies on a large face
    (so 512 samples surely reach it)."""
    top = trimesh.creation.box((width, 0.6, 0.05))
    top.apply_translation((0, 0, 0.725))
    panels = []
    for side in (-1, 1):
        panel = trimesh.creation.box((0.1, 0.6, 0.7))
        panel.apply_translation((side * (width / 2 - 0.05), 0, 0.35))
        panels.append(panel)
    return trimesh.util.concatenate([top, *panels])


DESKS = {"desk_0001": 1.2, "desk_0002": 0.8, "desk_0100": 1.6}


def _modelnet_tree(root: Path) -> dict[str, trimesh.Trimesh]:
    meshes = {name: trimesh.creation.box(ext) for name, ext in DRESSER_EXTENTS.items()}
    meshes.update({name: _desk(w) for name, w in DESKS.items()})
    for name, mesh in meshes.items():
        split = "test" if name.endswith("0100") else "train"
        folder = root / name.split("_")[0] / split
        folder.mkdir(parents=True, exist_ok=True)
        text = mesh.export(file_type="off")
        if name == "desk_0002":  # ModelNet's broken header: the counts glued to OFF
            assert text.startswith("OFF\n")
            text = "OFF" + text[4:]
        (folder / f"{name}.off").write_text(text)
    (root / "dresser" / "train" / "dresser_0003.off").write_bytes(b"\x00\x01 not a mesh\n")
    (root / "README.txt").write_text("not a class\n")
    return meshes


@pytest.fixture
def modelnet(tmp_path):
    source = tmp_path / "ModelNet10"
    meshes = _modelnet_tree(source)
    out = tmp_path / "data"
    with pytest.warns(UserWarning, match="dresser_0003"):
        counts = prepare_modelnet10(source, out, num_points=512, seed=3, test_meshes=5)
    return source, out / "modelnet10", meshes, counts


def _read(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        return {k: f[k][:] for k in f}


def _to_mesh_frame(cloud: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Undo the unit-sphere normalisation: the extremes of each axis lie on faces of these
    meshes, so the sample's extent along every axis is the mesh's."""
    cloud = cloud.astype(np.float64)
    lo, hi = mesh.bounds
    scale = (hi - lo) / np.ptp(cloud, axis=0)
    assert np.allclose(scale, scale[0], rtol=1e-4)  # one scale for all axes
    return (cloud - cloud.min(0)) * scale[0] + lo


def test_modelnet_layout_and_dtypes(modelnet):
    _, dest, _, counts = modelnet
    assert counts == {"train": 4, "test": 2, "skipped": 1}
    assert (dest / "shape_names.txt").read_text().split() == ["desk", "dresser"]
    train, test = _read(dest / "train.h5"), _read(dest / "test.h5")
    assert set(train) == {"data", "normal", "label", "name"}
    assert train["data"].shape == (4, 512, 3) and train["data"].dtype == np.float32
    assert train["normal"].shape == (4, 512, 3) and train["normal"].dtype == np.float16
    assert train["label"].dtype == np.uint8 and train["label"].tolist() == [[0], [0], [1], [1]]
    assert train["name"].tolist() == [b"desk_0001", b"desk_0002", b"dresser_0001",
                                      b"dresser_0002"]  # the glued header loaded; 0003 not
    assert test["name"].tolist() == [b"desk_0100", b"dresser_0100"]
    assert test["label"].ravel().tolist() == [0, 1]
    # the project's reader takes them as they are
    loaded = load_h5(dest / "train.h5")
    assert loaded.class_names == ["desk", "dresser"] and loaded.labels.tolist() == [0, 0, 1, 1]


def test_modelnet_clouds_lie_on_the_surface_in_the_unit_sphere(modelnet):
    _, dest, meshes, _ = modelnet
    for split in ("train", "test"):
        f = _read(dest / f"{split}.h5")
        for cloud, normal, name in zip(f["data"], f["normal"], f["name"], strict=True):
            assert np.abs(cloud.mean(0)).max() < 1e-5
            assert np.linalg.norm(cloud, axis=1).max() == pytest.approx(1.0, abs=1e-6)
            assert np.linalg.norm(normal.astype(np.float32), axis=1) == pytest.approx(1, abs=2e-3)
            mesh = meshes[name.decode()]
            pts = _to_mesh_frame(cloud, mesh)
            if name.startswith(b"dresser"):  # a box centred at 0: analytic surface
                half = np.asarray(DRESSER_EXTENTS[name.decode()]) / 2
                rel = np.abs(pts) / half
                assert rel.max(1) == pytest.approx(1.0, abs=1e-4)
                # the normal is the axis of the face the point lies on
                axis = rel.argmax(1)
                n = normal.astype(np.float32)
                assert (np.abs(n).argmax(1) == axis).all()
                assert (np.sign(n[np.arange(len(n)), axis])
                        == np.sign(pts[np.arange(len(n)), axis])).all()
            else:
                _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
                assert dist.max() < 1e-4


def test_modelnet_copies_original_meshes(modelnet):
    source, dest, _, _ = modelnet
    for cls in ("desk", "dresser"):
        for split, stems in (("train", ["0001", "0002"]), ("test", ["0100"])):
            copied = sorted(p.name for p in (dest / "meshes" / cls / split).iterdir())
            assert copied == [f"{cls}_{s}.off" for s in stems]  # never the broken file
            for name in copied:
                assert (dest / "meshes" / cls / split / name).read_bytes() == \
                    (source / cls / split / name).read_bytes()


def test_modelnet_mesh_copy_limits(tmp_path):
    source = tmp_path / "src"
    _modelnet_tree(source)
    (source / "dresser" / "train" / "dresser_0003.off").unlink()
    prepare_modelnet10(source, tmp_path / "a", num_points=64, train_meshes=1, test_meshes=0)
    meshes = tmp_path / "a" / "modelnet10" / "meshes"
    assert [p.name for p in (meshes / "desk" / "train").iterdir()] == ["desk_0001.off"]
    assert not (meshes / "desk" / "test").exists()
    prepare_modelnet10(source, tmp_path / "b", num_points=64, max_mesh_mb=1e-6)
    assert not (tmp_path / "b" / "modelnet10" / "meshes").exists()


def test_modelnet_is_deterministic(modelnet, tmp_path):
    source, dest, _, _ = modelnet
    with pytest.warns(UserWarning):
        prepare_modelnet10(source, tmp_path / "again", num_points=512, seed=3)
    with pytest.warns(UserWarning):
        prepare_modelnet10(source, tmp_path / "other", num_points=512, seed=4)
    first = _read(dest / "train.h5")
    again = _read(tmp_path / "again" / "modelnet10" / "train.h5")
    other = _read(tmp_path / "other" / "modelnet10" / "train.h5")
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    assert not np.allclose(first["data"], other["data"])


def test_modelnet_strict_and_missing(tmp_path):
    source = tmp_path / "ModelNet10"
    _modelnet_tree(source)
    with pytest.raises(PrepareError, match="dresser_0003"):
        prepare_modelnet10(source, tmp_path / "out", num_points=64, strict=True)
    with pytest.raises(SourceNotFoundError, match="nowhere"):
        prepare_modelnet10(tmp_path / "nowhere", tmp_path / "out")
    (tmp_path / "empty" / "chair" / "train").mkdir(parents=True)
    with pytest.raises(SourceNotFoundError, match="empty"):
        prepare_modelnet10(tmp_path / "empty", tmp_path / "out")


# --------------------------------------------------------------------------- ShapeNetPart

def _plane(rng: np.random.Generator, engines: list[tuple[float, float, float]],
           n_body: int = 700) -> np.ndarray:
    """Rows ``x y z nx ny nz part``: fuselage along x, wings along z (span 1), a tail, and
    a blob of 60 engine points at each centre."""
    body = np.c_[rng.uniform(-0.5, 0.5, n_body), rng.normal(0, 0.02, (n_body, 2))]
    wing = np.c_[rng.uniform(-0.05, 0.05, 500), np.zeros(500), rng.uniform(-0.5, 0.5, 500)]
    wing[:2, 2] = (-0.5, 0.5)
    tail = np.c_[rng.uniform(-0.5, -0.4, 150), rng.uniform(0, 0.15, 150),
                 rng.uniform(-0.1, 0.1, 150)]
    blobs = [np.asarray(c) + rng.uniform(-0.02, 0.02, (60, 3)) for c in engines]
    pts = np.concatenate([body, wing, tail, *blobs])
    parts = np.repeat([0, 1, 2, 3], [len(body), len(wing), len(tail), 60 * len(engines)])
    normals = rng.normal(size=pts.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return np.c_[pts, normals, parts]


PLANES = {  # model id: engine centres (x, y, z)
    "four_a": [(0.1, -0.05, z) for z in (-0.4, -0.2, 0.2, 0.4)],
    "four_b": [(0.0, -0.05, z) for z in (-0.4, -0.2, 0.2, 0.4)],
    "four_c": [(0.05, -0.05, z) for z in (-0.4, -0.2, 0.2, 0.4)],
    "two_a": [(0.1, -0.05, -0.25), (0.1, -0.05, 0.25)],
    "two_b": [(0.1, -0.05, -0.25), (0.1, -0.05, 0.25)],
    "two_c": [(0.1, -0.05, -0.25), (0.1, -0.05, 0.25)],
    "rear": [(-0.45, 0.08, 0.0)],
    "three": [(0.1, -0.05, -0.3), (0.1, -0.05, 0.2), (0.1, -0.05, 0.4)],
}


def _shapenet_tree(root: Path) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    (root / "02691156").mkdir(parents=True)
    (root / "train_test_split").mkdir()
    tables = {}
    for model_id, engines in PLANES.items():
        # four_b has more points than a cloud (no replacement), the others fewer
        table = _plane(rng, engines, n_body=1500 if model_id == "four_b" else 700)
        tables[model_id] = np.round(table, 6)  # as written
        np.savetxt(root / "02691156" / f"{model_id}.txt", tables[model_id], fmt="%.6f")
    lists = {"train": ["four_a", "two_a", "rear", "four_b"], "val": ["two_b"],
             "test": ["four_c", "two_c", "three"]}
    for split, ids in lists.items():
        entries = [f"shape_data/02691156/{i}" for i in ids]
        if split == "train":
            entries.insert(1, "shape_data/03001627/some_chair")  # another category: ignored
        (root / "train_test_split" / f"shuffled_{split}_file_list.json").write_text(
            json.dumps(entries))
    return tables


@pytest.fixture
def shapenet(tmp_path):
    source = tmp_path / "shapenetcore_partanno_segmentation_benchmark_v0_normal"
    tables = _shapenet_tree(source)
    summary = prepare_shapenet_airplanes(source, tmp_path / "data", seed=1)
    return tmp_path / "data" / "shapenet_airplanes", tables, summary


def test_shapenet_keeps_four_and_two_engine_planes(shapenet, capsys):
    dest, _, summary = shapenet
    assert summary == {"train": {"four_engine": 2, "two_engine": 2, "left_out": 1},
                       "test": {"four_engine": 1, "two_engine": 1, "left_out": 1}}
    assert (dest / "shape_names.txt").read_text().split() == ["four_engine", "two_engine"]
    train, test = _read(dest / "train.h5"), _read(dest / "test.h5")
    assert train["name"].tolist() == [b"four_a", b"two_a", b"four_b", b"two_b"]  # + val
    assert train["label"].tolist() == [0, 1, 0, 1] and train["label"].dtype == np.int64
    assert test["name"].tolist() == [b"four_c", b"two_c"] and test["label"].tolist() == [0, 1]
    for f in (train, test):
        assert f["data"].shape == (len(f["name"]), 2048, 3) and f["data"].dtype == np.float32
        for key in ("pid", "outer", "inner"):
            assert f[key].shape == (len(f["name"]), 2048) and f[key].dtype == np.uint8


def test_shapenet_points_pid_and_engine_masks(shapenet):
    dest, tables, _ = shapenet
    for split in ("train", "test"):
        f = _read(dest / f"{split}.h5")
        for i, name in enumerate(f["name"]):
            table = tables[name.decode()]
            pts, pid = f["data"][i].astype(np.float64), f["pid"][i]
            # each point is a row of the file, unscaled, with its part id copied
            dist, row = cKDTree(table[:, :3]).query(pts)
            assert dist.max() < 1e-6
            np.testing.assert_array_equal(pid, table[row, 6].astype(np.uint8))
            engine, az = pid == 3, np.abs(pts[:, 2])
            if f["label"][i] == 0:
                np.testing.assert_array_equal(f["outer"][i], engine & (az > 0.35))
                np.testing.assert_array_equal(f["inner"][i], engine & (az > 0.15) & (az < 0.25))
                assert f["outer"][i].sum() > 0 and f["inner"][i].sum() > 0
            else:
                assert f["outer"][i].sum() == 0 and f["inner"][i].sum() == 0
            if name == b"four_b":  # 2,420 points: a subset without repeats
                assert len(np.unique(row)) == 2048
            else:  # 1,590 or 1,470 points: with replacement, all of them kept about once
                assert len(np.unique(row)) > 0.6 * len(table)


def test_shapenet_is_deterministic(shapenet, tmp_path):
    dest, _, _ = shapenet
    source = tmp_path / "shapenetcore_partanno_segmentation_benchmark_v0_normal"
    prepare_shapenet_airplanes(source, tmp_path / "again", seed=1)
    a, b = _read(dest / "test.h5"), _read(tmp_path / "again" / "shapenet_airplanes" / "test.h5")
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_classify_airplane_rules():
    rng = np.random.default_rng(5)
    for engines, expected in ((PLANES["four_a"], 0), (PLANES["two_a"], 1),
                              (PLANES["rear"], None), (PLANES["three"], None),
                              ([], None), ([(0.1, -0.05, 0.3)], None)):
        table = _plane(rng, engines)
        label, outer, inner = classify_airplane(table[:, :3], table[:, 6].astype(int))
        assert label == expected, engines
        assert outer.sum() == (120 if expected == 0 else 0)
        assert inner.sum() == (120 if expected == 0 else 0)
    # a stray engine-labelled point on a wing tip is ignored (min_points), and counts at 1
    table = _plane(rng, PLANES["two_a"])
    table = np.vstack([table, [0.0, 0.0, 0.45, 0, 1, 0, 3]])
    assert classify_airplane(table[:, :3], table[:, 6].astype(int))[0] == 1
    assert classify_airplane(table[:, :3], table[:, 6].astype(int), min_points=1)[0] is None
    # another engine id
    table[table[:, 6] == 3, 6] = 7
    assert classify_airplane(table[:, :3], table[:, 6].astype(int))[0] is None
    assert classify_airplane(table[:, :3], table[:, 6].astype(int), engine_part=7)[0] == 1


def test_engine_groups_link_by_radius():
    pts = np.array([[0, 0, 0], [0.03, 0, 0], [0.06, 0, 0], [1, 0, 0]], dtype=float)
    assert engine_groups(pts, 0.04).tolist() == [0, 0, 0, 1]
    assert engine_groups(pts, 0.02).tolist() == [0, 1, 2, 3]
    assert engine_groups(pts, 0.04, min_points=2).tolist() == [0, 0, 0, -1]


def test_shapenet_missing_source(tmp_path):
    with pytest.raises(SourceNotFoundError, match="nowhere"):
        prepare_shapenet_airplanes(tmp_path / "nowhere", tmp_path / "out")
    (tmp_path / "bare").mkdir()
    with pytest.raises(SourceNotFoundError, match="02691156"):
        prepare_shapenet_airplanes(tmp_path / "bare", tmp_path / "out")
    source = tmp_path / "s"
    _shapenet_tree(source)
    (source / "train_test_split" / "shuffled_val_file_list.json").unlink()
    with pytest.raises(SourceNotFoundError, match="shuffled_val_file_list.json"):
        prepare_shapenet_airplanes(source, tmp_path / "out")


def test_shapenet_skips_listed_but_missing_files(tmp_path):
    source = tmp_path / "s"
    _shapenet_tree(source)
    (source / "02691156" / "two_c.txt").unlink()
    with pytest.warns(UserWarning, match="two_c"):
        summary = prepare_shapenet_airplanes(source, tmp_path / "out")
    assert summary["test"] == {"four_engine": 1, "two_engine": 0, "left_out": 1}
    with pytest.raises(PrepareError, match="two_c"):
        prepare_shapenet_airplanes(source, tmp_path / "out", strict=True)


# --------------------------------------------------------------------------- command line

def test_cli_missing_source_is_one_error_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "distinct.data.prepare", "modelnet10", "--source",
         "/nonexistent", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == ["error: source folder not found: /nonexistent"]
    assert not list(tmp_path.iterdir())


def test_cli_runs_and_reports(tmp_path, capsys):
    source = tmp_path / "s"
    _shapenet_tree(source)
    assert main(["shapenet_airplanes", "--source", str(source), "--out",
                 str(tmp_path / "out"), "--num-points", "256"]) == 0
    printed = capsys.readouterr().out
    assert "train: 4 planes (2 four_engine, 2 two_engine; 1 left out)" in printed
    assert "test: 2 planes (1 four_engine, 1 two_engine; 1 left out)" in printed
    with h5py.File(tmp_path / "out" / "shapenet_airplanes" / "train.h5") as f:
        assert f["data"].shape == (4, 256, 3)
    assert main(["shapenet_airplanes", "--source", str(tmp_path / "bare"), "--out",
                 str(tmp_path / "out")]) == 1
    assert capsys.readouterr().err.strip() == f"error: source folder not found: {tmp_path / 'bare'}"
