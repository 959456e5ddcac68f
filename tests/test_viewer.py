"""The interactive 3-D gallery, TensorBoard point clouds and the up-axis check."""

from __future__ import annotations

import logging
import shutil
import warnings
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest
import trimesh
from conftest import MODELNET
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from distinct.data.synthetic import make_synthetic_set
from distinct.predict import run_prediction
from distinct.rendering import UP_AXIS_TO_Z, resolve_up_axis, y_up_evidence
from distinct.viewer import PLOTLY_JS, decimate_mesh, read_page_data

MESHES = MODELNET / "meshes"
CHAIR = MESHES / "chair" / "test" / "chair_0890.off"
TOILET = MESHES / "toilet" / "test" / "toilet_0345.off"
# z-up data -> the same shape y-up: new y = old z
Z_TO_Y_UP = UP_AXIS_TO_Z["y"].T


def load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return trimesh.load(path, force="mesh", process=False)


class _Links(HTMLParser):
    """Every src and href of a page."""

    def __init__(self):
        super().__init__()
        self.links = []

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("src", "href") and v is not None]


def links(page: Path) -> list[str]:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser.links


@pytest.fixture(scope="module")
def gallery(tmp_path_factory, ckpt_path):
    """predict.py on a folder: two ModelNet10 meshes (one turned y-up) and a point cloud."""
    folder = tmp_path_factory.mktemp("in")
    shutil.copy(CHAIR, folder / CHAIR.name)
    mesh = load(TOILET)
    trimesh.Trimesh(mesh.vertices @ Z_TO_Y_UP.T, mesh.faces, process=False).export(
        folder / "toilet y up.ply")
    cloud = make_synthetic_set("airplanes", 1, num_points=300, seed=3).points[0]
    np.savetxt(folder / "plane.xyz", cloud, fmt="%.6f")
    out = tmp_path_factory.mktemp("out")
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(Path(__file__).parents[1] / "conf"),
                               version_base="1.3"):
        cfg = compose("predict", overrides=[f"ckpt={ckpt_path}", f"input={folder}",
                                            f"out={out}", "progress=false",
                                            "export.outputs=[npz,png,html]",
                                            "export.view_faces=1500", "export.view_points=200"])
    run_prediction(cfg)
    return out


@pytest.fixture(scope="module")
def ckpt_path(tiny_checkpoint):
    return tiny_checkpoint


def test_gallery_references_only_local_files_that_exist(gallery):
    pages = sorted(gallery.glob("*.html"))
    names = {"chair_0890", "toilet y up", "plane"}
    assert {p.stem for p in pages} == names | {"index"}
    for page in pages:
        refs = links(page)
        assert refs, page.name
        for ref in refs:
            parts = urlsplit(ref)
            assert not parts.scheme and not parts.netloc, f"{page.name}: {ref} is not local"
            assert (gallery / unquote(parts.path)).is_file(), f"{page.name}: {ref} missing"
    index = links(gallery / "index.html")
    assert {unquote(r) for r in index} >= {f"{n}.html" for n in names} | {f"{n}.png" for n in names}
    # the plotly library once beside the pages, never inlined nor from a CDN
    assert (gallery / PLOTLY_JS).stat().st_size > 1_000_000
    for page in pages:
        if page.name != "index.html":
            assert links(page).count(PLOTLY_JS) == 1
            assert page.stat().st_size < 300_000 and "://" not in page.read_text()


@pytest.mark.parametrize("name", ["chair_0890", "toilet y up", "plane"])
def test_each_page_carries_the_d_of_its_npz(gallery, name):
    fig, info = read_page_data((gallery / f"{name}.html").read_text(encoding="utf-8"))
    trace = fig["data"][0]
    index = info["index"]
    with np.load(gallery / f"{name}.npz") as npz:
        is_mesh = len(npz["vertex_d"]) > 0
        d = npz["vertex_d"] if is_mesh else npz["d"]
        raw = npz["vertex_raw"] if is_mesh else npz["raw"]
        xyz = npz["vertices"] if is_mesh else npz["points"]
    assert trace["type"] == ("mesh3d" if is_mesh else "scatter3d")
    np.testing.assert_array_equal(trace["customdata"], d[index].astype(np.float32))
    np.testing.assert_array_equal(info["fields"]["d"], d[index].astype(np.float32))
    np.testing.assert_array_equal(info["fields"]["raw"], raw[index].astype(np.float32))
    np.testing.assert_allclose(np.stack([trace[a] for a in "xyz"], axis=1), xyz[index],
                               atol=1e-6)
    curvature = info["fields"]["curvature"]
    assert curvature.shape == index.shape and np.all(curvature >= 0) and np.ptp(curvature) > 0
    if is_mesh:  # decimated within budget, faces into the display vertices
        faces = np.stack([trace[a] for a in "ijk"], axis=1)
        assert 0 < len(faces) <= 1500 and faces.max() < len(index)
    else:
        assert len(index) == 200 and np.all(np.diff(index) > 0)
    assert info["up"] == "z"  # export.up=z as configured (the y-up one is warned about)
    assert fig["layout"]["scene"]["camera"]["up"] == {"x": 0.0, "y": 0.0, "z": 1.0}


def test_decimation_keeps_input_vertices_and_respects_the_budget():
    mesh = load(CHAIR)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    for budget in (200, 1000):
        index, faces = decimate_mesh(v, f, budget)
        assert 0 < len(faces) <= budget and faces.max() == len(index) - 1
        assert len(np.unique(index)) == len(index) and index.max() < len(v)
    index, faces = decimate_mesh(v, f, len(f))  # within budget: unchanged
    np.testing.assert_array_equal(index, np.arange(len(v)))
    np.testing.assert_array_equal(faces, f)


def test_up_axis_warning_and_auto(caplog):
    mesh = load(TOILET)
    y_up = trimesh.Trimesh(mesh.vertices @ Z_TO_Y_UP.T, mesh.faces, process=False)
    assert y_up_evidence(mesh) < 0 < y_up_evidence(y_up)
    with caplog.at_level(logging.WARNING, logger="distinct.rendering"):
        assert resolve_up_axis(mesh, "z", "toilet") == "z"
        assert not caplog.records
        assert resolve_up_axis(y_up, "z", "toilet_y") == "z"
    assert len(caplog.records) == 1
    assert "toilet_y looks y-up" in caplog.text and "export.up=y" in caplog.text
    assert resolve_up_axis(y_up, "auto") == "y" and resolve_up_axis(mesh, "auto") == "z"
    # a point cloud (normals estimated) turned y-up is detected as well
    points = trimesh.sample.sample_surface(mesh, 2048, seed=0)[0]
    assert resolve_up_axis(points @ Z_TO_Y_UP.T, "auto") == "y"
    assert resolve_up_axis(y_up, "y") == "y"  # configured: taken as is
    with pytest.raises(ValueError, match="up must be"):
        resolve_up_axis(mesh, "w")


def test_predict_warns_about_a_y_up_input_and_the_page_uses_the_up_axis(gallery, caplog):
    fig, info = read_page_data((gallery / "toilet y up.html").read_text(encoding="utf-8"))
    assert info["up"] == "z"
    # export.up=auto: the y-up toilet's page looks at it with y up
    from distinct.detector import Prediction
    from distinct.viewer import shape_page

    with np.load(gallery / "toilet y up.npz") as npz:
        pred = Prediction(name="t", points=npz["points"], d=npz["d"], raw=npz["raw"],
                          g=npz["g"], vertex_d=npz["vertex_d"], vertex_raw=npz["vertex_raw"],
                          mesh=trimesh.Trimesh(npz["vertices"], npz["faces"], process=False))
    with caplog.at_level(logging.WARNING, logger="distinct.rendering"):
        up = resolve_up_axis(pred.mesh, "z", "toilet y up")
    assert up == "z" and "toilet y up looks y-up" in caplog.text
    fig, info = read_page_data(shape_page(pred, up=resolve_up_axis(pred.mesh, "auto"),
                                          max_faces=500))
    assert info["up"] == "y"
    assert fig["layout"]["scene"]["camera"]["up"] == {"x": 0.0, "y": 1.0, "z": 0.0}


def test_training_logs_final_d_as_tensorboard_point_clouds(ckpt_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(ckpt_path.parents[1] / "tensorboard"),
                           size_guidance={"tensors": 0, "images": 0})
    acc.Reload()
    tensors = acc.Tags()["tensors"]
    meshes = [t for t in tensors if t.startswith("final_d_3d/")
              and acc.SummaryMetadata(t).plugin_data.plugin_name == "mesh"]
    assert meshes, tensors
    assert any(t.startswith("final_d/") for t in acc.Tags()["images"])  # beside the images
    vertices = [t for t in meshes if t.endswith("_VERTEX")]
    colors = [t for t in meshes if t.endswith("_COLOR")]
    assert vertices and len(vertices) == len(colors)
    from tensorboard.util import tensor_util

    xyz = tensor_util.make_ndarray(acc.Tensors(vertices[0])[-1].tensor_proto)
    rgb = tensor_util.make_ndarray(acc.Tensors(colors[0])[-1].tensor_proto)
    assert xyz.shape[0] == 1 and xyz.shape[2] == 3 and rgb.shape == xyz.shape
    # stored as floats: the coolwarm colours of d, 0-255, not all one colour
    assert rgb.min() >= 0 and rgb.max() <= 255 and np.all(rgb == rgb.round())
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 1


def test_gt_evaluation_logs_point_clouds(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    from distinct.data.sources import ShapeCollection
    from distinct.evaluation.importance import CurvatureImportance
    from distinct.evaluation.tasks import run_gt

    pts = make_synthetic_set("airplanes", 3, num_points=200, seed=0).points.astype(np.float32)
    coll = ShapeCollection(points=pts, names=["a", "b", "c"], gt_mask=pts[..., 0] > 0)
    writer = SummaryWriter(str(tmp_path / "tb"))
    run_gt(coll, [CurvatureImportance(8)], tmp_path, writer=writer, num_points=100)
    writer.close()
    acc = EventAccumulator(str(tmp_path / "tb"), size_guidance={"tensors": 0})
    acc.Reload()
    assert {f"gt_3d/curvature/{n}_VERTEX" for n in "abc"} <= set(acc.Tags()["tensors"])
