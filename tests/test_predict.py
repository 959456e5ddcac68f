"""Prediction: readers, Detector.predict, projection, exports and the predict.py app."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import warnings

import h5py
import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch
import trimesh
from conftest import MODELNET, MODELNET_ABSENT, ROOT, TINY, TINY_SYNTHETIC, compose_config
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from distinct.checkpointing import CheckpointError
from distinct.data.readers import InputError, find_inputs, read_shapes
from distinct.data.synthetic import make_synthetic_set
from distinct.detector import Detector, cover_indices
from distinct.export import write_gallery, write_prediction
from distinct.predict import run_prediction
from distinct.projection import project_to_vertices
from distinct.rendering import refine_for_display, render_point_views, values_to_colors
from distinct.train import train

MESHES = MODELNET / "meshes"


def _first_test_mesh(cls: str):
    """The first real ModelNet10 test mesh of a class (a placeholder path when the data is
    absent: every test that reads it requests the ``modelnet10`` fixture, which skips)."""
    files = sorted((MESHES / cls / "test").glob("*.off"))
    return files[0] if files else MESHES / cls / "test" / f"{cls}_absent.off"


CHAIR = _first_test_mesh("chair")
TOILET = _first_test_mesh("toilet")


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    # a random first bank, as tests/test_detector.py: distinct centroids after one step, so
    # the samplings of one shape pick its cluster the same way
    train(compose_config([*TINY, *TINY_SYNTHETIC, "callbacks.recluster.init_bank=random"], out))
    return out / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="module")
def detector(ckpt):
    return Detector.from_checkpoint(ckpt, device="cpu")


def synthetic_cloud(n=300):
    return make_synthetic_set("airplanes", 1, num_points=n, seed=3).points[0].astype(np.float64)


def chair_mesh():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return trimesh.load(CHAIR, force="mesh", process=False)


# ---------------------------------------------------------------- readers


def write_every_format(folder):
    """Each supported format, with the array/mesh it should read back as."""
    folder.mkdir(parents=True, exist_ok=True)
    cloud = synthetic_cloud()
    mesh = chair_mesh()
    expected = {}
    shutil.copy(CHAIR, folder / "chair.off")
    expected["chair.off"] = mesh
    for ext in ("obj", "stl", "glb", "ply"):
        mesh.export(folder / f"chair.{ext}")
        expected[f"chair.{ext}"] = mesh
    np.savetxt(folder / "space.xyz", cloud, fmt="%.7f")
    np.savetxt(folder / "comma.txt", cloud, fmt="%.7f", delimiter=",", header="x,y,z")
    np.savetxt(folder / "authors.txt", np.column_stack([cloud, np.arange(len(cloud))]),
               fmt="%.7f")  # x y z d
    np.save(folder / "cloud.npy", cloud)
    np.savez(folder / "cloud.npz", points=cloud, d=np.zeros(len(cloud)))
    (folder / "cloud.ply").write_bytes(trimesh.PointCloud(cloud).export(file_type="ply"))
    for name in ("space.xyz", "comma.txt", "authors.txt", "cloud.npy", "cloud.npz", "cloud.ply"):
        expected[name] = cloud
    with h5py.File(folder / "set.h5", "w") as f:
        f["data"] = np.stack([cloud, cloud[::-1]]).astype(np.float32)
        f["name"] = np.array([b"a", b"b"])
    expected["set.h5"] = [cloud, cloud[::-1]]
    return expected


@pytest.mark.usefixtures("modelnet10")
def test_each_input_format_loads(tmp_path):
    expected = write_every_format(tmp_path / "in")
    assert {p.name for p in find_inputs(tmp_path / "in")} == set(expected)
    for fname, want in expected.items():
        shapes = read_shapes(tmp_path / "in" / fname)
        if isinstance(want, trimesh.Trimesh):
            assert len(shapes) == 1 and shapes[0].is_mesh, fname
            got = shapes[0].mesh
            assert len(got.faces) == len(want.faces), fname
            assert np.isclose(got.area, want.area, rtol=1e-5), fname
        elif isinstance(want, list):  # h5: every shape, named <file>__<shape>
            assert [s.name for s in shapes] == ["set__a", "set__b"]
            for s, w in zip(shapes, want, strict=True):
                np.testing.assert_allclose(s.points, w, atol=1e-6)
        else:
            assert len(shapes) == 1 and not shapes[0].is_mesh, fname
            np.testing.assert_allclose(shapes[0].points, want, atol=1e-6, err_msg=fname)
            assert shapes[0].source.endswith(fname)


def test_stacked_npy_gives_one_shape_per_cloud(tmp_path):
    np.save(tmp_path / "many.npy", np.zeros((3, 10, 3)) + np.arange(3)[:, None, None])
    shapes = read_shapes(tmp_path / "many.npy")
    assert [s.name for s in shapes] == ["many__0000", "many__0001", "many__0002"]
    assert shapes[2].points[0, 0] == 2


@pytest.mark.parametrize("content, message", [
    (None, "input not found"),
    (b"solid nothing\nendsolid nothing\n", "empty or unusable mesh"),  # STL without faces
])
def test_bad_input_files_name_the_file(tmp_path, content, message):
    path = tmp_path / "bad.stl"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=message) as err:
        read_shapes(path)
    assert "bad.stl" in str(err.value)


def test_unsupported_empty_and_nan_inputs(tmp_path):
    (tmp_path / "x.docx").write_text("hello")
    with pytest.raises(InputError, match=r"x\.docx.*unsupported file type '\.docx'"):
        read_shapes(tmp_path / "x.docx")
    (tmp_path / "empty.off").write_text("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n")
    with pytest.raises(InputError, match=r"empty\.off.*empty or unusable mesh"):
        read_shapes(tmp_path / "empty.off")
    (tmp_path / "nan.xyz").write_text("0 0 0\nnan 1 2\n")
    with pytest.raises(InputError, match=r"nan\.xyz.*NaN"):
        read_shapes(tmp_path / "nan.xyz")
    (tmp_path / "ragged.txt").write_text("0 0 0\n1 2\n")
    with pytest.raises(InputError, match=r"ragged\.txt.*columns"):
        read_shapes(tmp_path / "ragged.txt")
    np.save(tmp_path / "flat.npy", np.zeros(5))
    with pytest.raises(InputError, match=r"flat\.npy.*\(N, 3\)"):
        read_shapes(tmp_path / "flat.npy")


# ---------------------------------------------------------------- projection and rendering


@pytest.mark.usefixtures("modelnet10")
def test_projection_matches_brute_force_average():
    mesh = chair_mesh()
    rng = np.random.default_rng(0)
    samples, _ = trimesh.sample.sample_surface(mesh, 500, seed=1)
    values = np.sin(samples[:, 0] / 7) + samples[:, 2] / 50 + rng.normal(0, 0.1, len(samples))
    verts = np.asarray(mesh.vertices)
    dist = np.linalg.norm(verts[:, None] - samples[None], axis=2)  # (V, P) brute force
    knn = np.argsort(dist, axis=1, kind="stable")[:, :5]
    np.testing.assert_allclose(project_to_vertices(samples, values, verts, neighbors=5),
                               values[knn].mean(1), rtol=1e-10)
    radius = float(np.median(dist.min(1)))  # about half the vertices have no sample that close
    within = dist <= radius
    brute = np.where(within.any(1), (values * within).sum(1) / np.maximum(within.sum(1), 1),
                     values[dist.argmin(1)])  # no sample that close: the nearest one
    assert (~within.any(1)).any() and within.any(1).any()  # both branches exercised
    np.testing.assert_allclose(project_to_vertices(samples, values, verts, radius=radius),
                               brute, rtol=1e-10)


def test_refinement_interpolates_a_linear_field_exactly():
    verts = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0.0]])
    faces = np.array([[0, 1, 2]])
    field = verts @ np.array([0.3, -0.2, 0.0]) + 1
    v, f, vals = refine_for_display(verts, faces, field, max_faces=500, max_edge=0.2)
    assert 16 <= len(f) <= 500 and f.max() < len(v)
    np.testing.assert_allclose(vals, v @ np.array([0.3, -0.2, 0.0]) + 1, atol=1e-12)
    # the split triangles still cover the original area
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    np.testing.assert_allclose(area.sum(), 50.0)


@pytest.mark.usefixtures("modelnet10")
def test_render_draws_mesh_triangles_and_points():
    mesh = chair_mesh()
    values = np.linspace(0, 1, len(mesh.vertices))
    fig = render_point_views(mesh.vertices, values, faces=mesh.faces, up="z")
    polys = [c for ax in fig.axes[:3] for c in ax.collections]
    assert len(polys) == 3 and all(len(p.get_facecolors()) >= len(mesh.faces) for p in polys)
    plt.close(fig)
    fig = render_point_views(mesh.vertices, values)  # the TensorBoard scatter
    assert len(fig.axes) == 4  # three views + colorbar
    plt.close(fig)
    with pytest.raises(ValueError, match="up must be"):
        render_point_views(mesh.vertices, values, up="w")


# ---------------------------------------------------------------- Detector.predict


class XNet(torch.nn.Module):
    """A stand-in network whose raw score is a point's x in network coordinates."""

    def forward(self, points):
        return {"refined": points[..., :1], "g": torch.ones(len(points), 2)}


def test_cover_indices_cover_every_point():
    rng = np.random.default_rng(0)
    for n, m in [(300, 128), (128, 128), (50, 128), (1, 4)]:
        idx = cover_indices(n, m, rng)
        assert idx.shape == (-(-n // m), m)
        assert set(idx.ravel()) == set(range(n))


@pytest.mark.parametrize("n, samplings", [(300, 1), (300, 3), (60, 2)])
def test_cloud_average_is_minmax_of_mean_raw_in_input_order(n, samplings):
    cloud = synthetic_cloud(n) * 40 + 7  # any frame: normalised inside, reported as given
    det = Detector(XNet(), num_points=128)
    pred = det.predict(cloud, samplings=samplings)
    np.testing.assert_array_equal(pred.points, cloud)
    x = cloud[:, 0]
    np.testing.assert_allclose(pred.d, (x - x.min()) / (x.max() - x.min()), atol=1e-5)
    centre, scale = cloud.mean(0), np.linalg.norm(cloud - cloud.mean(0), axis=1).max()
    np.testing.assert_allclose(pred.raw, (x - centre[0]) / scale, atol=1e-5)


@pytest.mark.usefixtures("modelnet10")
def test_mesh_prediction_in_input_coordinates(detector):
    mesh = chair_mesh()
    pred = detector.predict(CHAIR, samplings=2, num_points=256)
    assert pred.is_mesh and pred.name == CHAIR.stem and pred.source == str(CHAIR)
    assert pred.points.shape == (512, 3) and pred.d.shape == pred.raw.shape == (512,)
    _, dist, _ = trimesh.proximity.closest_point(mesh, pred.points[:50])
    assert dist.max() < 1e-6 * mesh.scale  # samples lie on the mesh at its own scale
    assert pred.vertex_d.shape == (len(mesh.vertices),)
    for values in (pred.d, pred.vertex_d):
        assert values.min() == 0 and values.max() == 1
    assert np.isclose(np.linalg.norm(pred.g), 1, atol=1e-5)


@pytest.mark.usefixtures("modelnet10")
def test_test_time_averaging_is_the_mean_of_single_passes(detector):
    passes = [detector.predict(TOILET, samplings=1, seed=s).vertex_raw for s in (5, 6, 7)]
    averaged = detector.predict(TOILET, samplings=3, seed=5)
    np.testing.assert_allclose(averaged.vertex_raw, np.mean(passes, axis=0), rtol=1e-4,
                               atol=1e-5)


def test_predict_is_invariant_to_the_input_frame(detector):
    cloud = synthetic_cloud(128)
    a = detector.predict(cloud, seed=1)
    b = detector.predict(cloud * 25 - 3, seed=1)
    np.testing.assert_allclose(a.d, b.d, atol=1e-3)
    np.testing.assert_allclose(b.points, cloud * 25 - 3)


def test_reduce_and_bad_arguments(detector, tmp_path):
    cloud = synthetic_cloud(128)
    for reduce in ("max", "top3", "l2", "mean"):
        d = detector.predict(cloud, reduce=reduce, rule="network").d
        assert d.min() == 0 and d.max() == 1
    assert not np.allclose(detector.predict(cloud, reduce="mean", rule="network").d,
                           detector.predict(cloud, reduce="max", rule="network").d)
    # the reduction belongs to the network's read-out; the geometric contrast ignores it
    np.testing.assert_array_equal(detector.predict(cloud, reduce="mean").d,
                                  detector.predict(cloud, reduce="max").d)
    with pytest.raises(ValueError, match="reduce='median': choose one of"):
        detector.predict(cloud, reduce="median")
    with h5py.File(tmp_path / "two.h5", "w") as f:
        f["data"] = np.stack([cloud, cloud]).astype(np.float32)
    with pytest.raises(InputError, match="two.h5.*2 shapes.*predict_file"):
        detector.predict(tmp_path / "two.h5")
    assert len(detector.predict_file(tmp_path / "two.h5")) == 2


# ---------------------------------------------------------------- exports


@pytest.mark.usefixtures("modelnet10")
def test_ply_reloads_with_one_colour_per_vertex_from_vertex_d(detector, tmp_path):
    pred = detector.predict(CHAIR)
    files = write_prediction(pred, tmp_path)
    ply = trimesh.load(files["ply"], process=False)
    assert len(ply.vertices) == len(pred.mesh.vertices) and len(ply.faces) == len(pred.mesh.faces)
    colors = np.asarray(ply.visual.vertex_colors)
    assert colors.shape == (len(pred.vertex_d), 4)
    cmap = plt.get_cmap("coolwarm")
    np.testing.assert_array_equal(colors, np.round(cmap(pred.vertex_d) * 255).astype(np.uint8))
    red = colors[pred.vertex_d.argmax()]
    assert red[0] > 150 and red[2] < 80  # most distinctive vertex is red
    saved = np.load(files["npz"])
    np.testing.assert_allclose(saved["vertex_d"], pred.vertex_d)
    assert {"points", "d", "raw", "g", "vertex_d", "vertices", "faces"} <= set(saved.files)
    table = np.loadtxt(files["txt"])
    np.testing.assert_allclose(table[:, :3], pred.points, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(table[:, 3], pred.d, atol=1e-6)
    assert plt.imread(files["png"]).shape[1] > 900  # three views side by side


def test_point_cloud_ply_has_a_colour_per_point(detector, tmp_path):
    pred = detector.predict(synthetic_cloud(200), name="plane")
    files = write_prediction(pred, tmp_path, kinds=["ply", "txt"], txt_value="raw")
    cloud = trimesh.load(files["ply"])
    assert isinstance(cloud, trimesh.PointCloud) and len(cloud.vertices) == 200
    np.testing.assert_array_equal(np.asarray(cloud.colors), values_to_colors(pred.d))
    np.testing.assert_allclose(np.loadtxt(files["txt"])[:, 3], pred.raw, atol=1e-6)


def test_gallery_escapes_names(tmp_path):
    page = write_gallery(tmp_path, [("a<b", "a<b.png")], checkpoint="c.ckpt").read_text()
    assert "a&lt;b.png" in page and "<b.png" not in page and "c.ckpt" in page


# ---------------------------------------------------------------- the app, end to end


def run_cli(args, cwd):
    return subprocess.run([sys.executable, str(ROOT / "predict.py"), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.usefixtures("modelnet10")
def test_cli_on_a_folder_writes_everything_and_a_gallery(ckpt, tmp_path):
    folder = tmp_path / "in"
    for cls, mesh in (("chair", CHAIR), ("toilet", TOILET)):
        (folder / cls).mkdir(parents=True)
        shutil.copy(mesh, folder / cls / mesh.name)
    np.savetxt(folder / "plane.xyz", synthetic_cloud(), fmt="%.6f")
    with h5py.File(folder / "set.h5", "w") as f:
        f["data"] = np.stack([synthetic_cloud(128)] * 2).astype(np.float32)
    (folder / "broken.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 99\nend")
    proc = run_cli([f"ckpt={ckpt}", f"input={folder}", "out=out", "reduce=l2",
                    "predict.samplings=2", "projection.radius=0.05", "progress=false"],
                   tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp_path / "out"
    names = ["chair__" + CHAIR.stem, "toilet__" + TOILET.stem, "plane", "set__set_00000",
             "set__set_00001"]
    for name in names:
        for suffix in (".npz", ".txt", "_colored.ply", ".png"):
            assert (out / f"{name}{suffix}").is_file(), name + suffix
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["reduce"] == "l2" and summary["settings"]["samplings"] == 2
    assert summary["settings"]["rule"] == "geometric_contrast"  # the training run's rule
    assert sorted(s["name"] for s in summary["shapes"]) == sorted(names)
    assert [s["source"] for s in summary["skipped"]] == [str(folder / "broken.ply")]
    page = (out / "index.html").read_text()
    referenced = re.findall(r'<img src="([^"]+)"', page)
    assert sorted(referenced) == sorted(p.name for p in out.glob("*.png"))
    assert str(ckpt) in page and all(n in page for n in names)
    assert "broken.ply" in page


@pytest.mark.usefixtures("modelnet10")
def test_cli_default_out_is_the_hydra_run_dir(ckpt, tmp_path):
    proc = run_cli([f"ckpt={ckpt}", f"input={CHAIR}", "export.outputs=[npz,png]",
                    "hydra.run.dir=outputs/predict/run"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "outputs" / "predict" / "run"
    assert (run_dir / f"{CHAIR.stem}.npz").is_file() and (run_dir / f"{CHAIR.stem}.png").is_file()
    assert not (run_dir / f"{CHAIR.stem}.txt").exists() and not (run_dir / "index.html").exists()
    assert (run_dir / ".hydra" / "config.yaml").is_file()


@pytest.mark.usefixtures("modelnet10")
def test_cli_default_checkpoint_is_the_shipped_modelnet10_model(tmp_path):
    """No ckpt=: the pretrained/ model (found from any working directory) scores a mesh."""
    proc = run_cli([f"input={CHAIR}", "export.outputs=[npz]", "out=o"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["checkpoint"] == "pretrained/modelnet10_pointcnn_c10.ckpt"
    # the shipped model stores no training clouds: the network's read-out is its d
    assert summary["settings"]["rule"] == "network"
    out = np.load(tmp_path / "o" / f"{CHAIR.stem}.npz")
    assert out["vertex_d"].shape == (summary["shapes"][0]["num_vertices"],)
    assert out["vertex_d"].min() == 0 and out["vertex_d"].max() == 1
    assert np.ptp(out["d"]) > 0 and len(np.unique(out["d"])) > 100  # a real, varied score
    from distinct.checkpointing import read_checkpoint

    card = read_checkpoint(ROOT / "pretrained" / "modelnet10_pointcnn_c10.ckpt")["distinct"][
        "model_card"]
    assert card["data"] == "modelnet10" and card["num_clusters"] == 10


def bad_case(case, ckpt, tmp_path):
    """Overrides for one kind of bad input, and the text the error must name."""
    if case not in ("missing", "unsupported", "empty_mesh", "empty_folder") and not CHAIR.exists():
        pytest.skip(MODELNET_ABSENT)  # these cases score a real ModelNet10 chair
    if case == "missing":
        return [f"ckpt={ckpt}", f"input={tmp_path / 'nope.off'}"], "nope.off"
    if case == "unsupported":
        (tmp_path / "shape.docx").write_text("x")
        return [f"ckpt={ckpt}", f"input={tmp_path / 'shape.docx'}"], "shape.docx"
    if case == "empty_mesh":
        (tmp_path / "empty.off").write_text("OFF\n0 0 0\n")
        return [f"ckpt={ckpt}", f"input={tmp_path / 'empty.off'}"], "empty.off"
    if case == "empty_folder":
        (tmp_path / "nothing").mkdir()
        (tmp_path / "nothing" / "notes.md").write_text("x")
        return [f"ckpt={ckpt}", f"input={tmp_path / 'nothing'}"], "nothing"
    if case == "foreign_ckpt":
        torch.save({"state_dict": {"w": torch.zeros(1)}}, tmp_path / "other.ckpt")
        return [f"ckpt={tmp_path / 'other.ckpt'}", f"input={CHAIR}"], "other.ckpt"
    if case == "junk_ckpt":
        (tmp_path / "junk.ckpt").write_bytes(b"\x00" * 64)
        return [f"ckpt={tmp_path / 'junk.ckpt'}", f"input={CHAIR}"], "junk.ckpt"
    if case == "bad_precision":
        return [f"ckpt={ckpt}", f"input={CHAIR}", "precision=fp8"], "precision='fp8'"
    if case == "bad_rule":
        return [f"ckpt={ckpt}", f"input={CHAIR}", "rule=curvature"], "rule='curvature'"
    return [f"ckpt={ckpt}", f"input={CHAIR}", "reduce=median"], "reduce='median'"


@pytest.mark.parametrize("case", ["missing", "unsupported", "empty_mesh", "empty_folder",
                                  "foreign_ckpt", "junk_ckpt", "bad_reduce", "bad_precision",
                                  "bad_rule"])
def test_bad_inputs_give_one_clear_error_naming_them(ckpt, tmp_path, case):
    overrides, named = bad_case(case, ckpt, tmp_path)
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("predict", overrides=[*overrides, f"out={tmp_path / 'out'}",
                                            "progress=false"])
    with pytest.raises(ValueError) as err:
        run_prediction(cfg)
    assert named in str(err.value)


@pytest.mark.parametrize("case", ["empty_mesh", "foreign_ckpt"])
def test_cli_bad_input_exits_with_one_error_line(ckpt, tmp_path, case):
    overrides, named = bad_case(case, ckpt, tmp_path)
    proc = run_cli([*overrides, "out=out", "progress=false"], tmp_path)
    assert proc.returncode == 1
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and named in errors[0], proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


def test_bad_checkpoint_via_api_names_the_file(tmp_path):
    (tmp_path / "x.ckpt").write_text("nope")
    with pytest.raises(CheckpointError, match="x.ckpt"):
        Detector.from_checkpoint(tmp_path / "x.ckpt")


def test_console_script_points_at_the_hydra_app():
    import tomllib

    import distinct.predict

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    module, func = scripts["distinct-predict"].split(":")
    assert module == "distinct.predict" and callable(getattr(distinct.predict, func))
