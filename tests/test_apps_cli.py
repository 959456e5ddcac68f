"""``python apps.py app=...`` end to end on tiny data, as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, TINY, TINY_SYNTHETIC

from distinct.data.synthetic import write_mesh_folder


def run(script, args, cwd):
    return subprocess.run([sys.executable, str(ROOT / script), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A tiny trained checkpoint and a folder of 8 labelled meshes."""
    tmp = tmp_path_factory.mktemp("apps")
    proc = run("train.py", [*TINY, *TINY_SYNTHETIC, "logger=csv", "hydra.run.dir=ckpt"], tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    meshes = write_mesh_folder("synthetic_mix", tmp / "meshes", 8, file_type="ply")
    return tmp, tmp / "ckpt" / "checkpoints" / "last.ckpt", meshes


def test_retrieval_cli(workspace):
    tmp, ckpt, meshes = workspace
    query = meshes[0].stem  # index names are <class>__<stem>
    name = f"{meshes[0].parent.name}__{query}"
    proc = run("apps.py", ["app=retrieval", f"checkpoint={ckpt}", "retrieval.index=meshes",
                           f"retrieval.query={name}", "retrieval.k=3", "hydra.run.dir=r1"], tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp / "r1"
    ranking = json.loads((out / "ranking.json").read_text())
    assert ranking["query"] == name and ranking["descriptor"] == "h"
    assert [r["rank"] for r in ranking["results"]] == [1, 2, 3]
    assert ranking["results"][0]["name"] == name and ranking["results"][0]["distance"] < 1e-5
    assert (out / "ranking.csv").read_text().startswith("rank,name,distance,class")
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"h", "g", "d2"}
    assert all(0 <= m["mAP"] <= 1 and 0 <= m["precision@5"] <= 1 for m in metrics.values())
    assert (out / "strip.png").stat().st_size > 0 and (out / "index.npz").is_file()

    # reuse the index; query by a shape file with the D2 descriptor
    proc = run("apps.py", ["app=retrieval", "retrieval.index=r1/index.npz", f"checkpoint={ckpt}",
                           f"retrieval.query={meshes[3]}", "retrieval.descriptor=d2",
                           "retrieval.render=false", "hydra.run.dir=r2"], tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ranking = json.loads((tmp / "r2" / "ranking.json").read_text())
    assert ranking["query"] == meshes[3].stem and len(ranking["results"]) == 5

    proc = run("apps.py", ["app=retrieval", f"checkpoint={ckpt}", "retrieval.index=r1/index.npz",
                           "retrieval.query=no_such_shape", "hydra.run.dir=r3"], tmp)
    assert proc.returncode != 0 and "retrieval.query='no_such_shape'" in proc.stderr


def test_sampling_cli(workspace):
    tmp, ckpt, meshes = workspace
    proc = run("apps.py", ["app=sampling", f"checkpoint={ckpt}", f"sampling.input={meshes[1]}",
                           "sampling.n=64", "sampling.num_candidates=1024", "hydra.run.dir=s"],
               tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp / "s"
    with np.load(out / "samples.npz") as f:
        assert f["adaptive_points"].shape == f["uniform_points"].shape == (64, 3)
        assert f["candidates"].shape == (1024, 3)
        # samples are in the mesh's own units: they lie on the candidates
        assert np.isin(f["adaptive_index"], np.arange(1024)).all()
        np.testing.assert_allclose(f["candidates"][f["uniform_index"]], f["uniform_points"],
                                   rtol=1e-5, atol=1e-6)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stats"]["adaptive"]["n"] == summary["stats"]["uniform"]["n"] == 64
    for name in ("adaptive.ply", "uniform.ply", "comparison.png"):
        assert (out / name).stat().st_size > 0

    proc = run("apps.py", ["app=sampling", f"checkpoint={ckpt}", f"sampling.input={meshes[1]}",
                           "sampling.strength=1.5", "hydra.run.dir=s2"], tmp)
    assert proc.returncode != 0 and "sampling.strength must be in [0, 1)" in proc.stderr


def test_views_cli(workspace):
    tmp, ckpt, _ = workspace
    tiny = ["views.num_points=6000", "views.points_per_patch=128",
            "views.num_visibility_points=2000", "views.num_cameras=8",
            "views.synthetic.objects=[synthetic_mix/chair,airplanes/four_engine]"]
    proc = run("apps.py", ["app=views", f"checkpoint={ckpt}", *tiny, "hydra.run.dir=v"], tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp / "v"
    ranked = json.loads((out / "views.json").read_text())["views"]
    assert len(ranked) == 8 and [v["rank"] for v in ranked] == list(range(1, 9))
    scores = [v["score"] for v in ranked]
    assert scores == sorted(scores, reverse=True)
    assert all(v["eye"][2] > v["look_at"][2] for v in ranked)  # upper hemisphere
    for name in ("best_view.png", "worst_view.png", "scene.ply", "scene_distinctiveness.ply"):
        assert (out / name).stat().st_size > 0
    with np.load(out / "scene_distinctiveness.npz") as f:
        assert f["d"].shape == (6000,) and (f["coverage"] >= 1).all()

    # a local best view of a box around the first object
    proc = run("apps.py", ["app=views", f"checkpoint={ckpt}", *tiny,
                           "views.target=[-1.2,-0.4,0,-0.3,0.4,1]", "views.render=false",
                           "hydra.run.dir=v2"], tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    local = json.loads((tmp / "v2" / "views.json").read_text())
    np.testing.assert_allclose(local["views"][0]["look_at"], [-0.75, 0, 0.5])


def test_missing_checkpoint_is_one_clear_error(tmp_path):
    proc = run("apps.py", ["app=sampling", "sampling.input=x.ply", "hydra.run.dir=e"], tmp_path)
    assert proc.returncode != 0 and "checkpoint=<path to last.ckpt> is required" in proc.stderr
