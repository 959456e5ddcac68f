"""The applications' building blocks against hand-computed or brute-force references."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from conftest import TINY, compose_config
from hydra.utils import instantiate
from scipy.spatial.distance import pdist, squareform
from sklearn.metrics import average_precision_score

from distinct.apps import (
    cameras,
    patches,
    raycast,
    retrieval,
    sampling,
    scenes,
    view_scores,
    views,
)
from distinct.apps.io import fit_points, predict_points
from distinct.data.sources import ShapeCollection
from distinct.data.synthetic import make_synthetic_set
from distinct.detector import Detector
from distinct.models.network import DistinctNet


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    """An untrained tiny network: real shapes and code paths, no training time."""
    cfg = compose_config(TINY, tmp_path_factory.mktemp("det"))
    import torch

    torch.manual_seed(0)
    net = DistinctNet(backbone=instantiate(cfg.backbone), attention=instantiate(cfg.attention))
    return Detector(net, num_points=128, device="cpu")


class PatchIndexPredictor:
    """d = the cloud's index in its batch / (B - 1): tells which patch scored a point."""

    num_points = 64

    def predict_batch(self, points, reduce="max", batch_size=32, keep_refined=False):
        b, n = points.shape[:2]
        d = np.repeat((np.arange(b) / max(b - 1, 1))[:, None], n, axis=1)
        return {"d": d, "raw": 3 * d + 1}


# ------------------------------------------------------------------------------- retrieval


def test_distinctive_features_hand_case():
    refined = np.array([[[1.0, 0.0], [3.0, 2.0], [5.0, 4.0]]])
    d = np.array([[0.2, 0.6, 0.9]])
    h, none = retrieval.distinctive_features(refined, d, threshold=0.5)
    np.testing.assert_allclose(h, [[4.0, 3.0]])  # mean of the last two points
    assert not none.any()
    g = np.array([[0.6, 0.8]])
    h_n, fb = retrieval.guided_descriptors(refined, d, g, 0.5, normalize=True)
    np.testing.assert_allclose(h_n, [[0.8, 0.6]], atol=1e-6)
    assert not fb.any()


def test_h_falls_back_to_g_with_warning():
    rng = np.random.default_rng(0)
    refined, g = rng.normal(size=(3, 10, 4)), rng.normal(size=(3, 4))
    d = rng.random((3, 10))
    d[1] = 0.1  # nothing of shape 1 passes 0.5
    with pytest.warns(UserWarning, match=r"threshold=0.5.*1 of 3 shape\(s\) \['b'\].*falls back"):
        h, fb = retrieval.guided_descriptors(refined, d, g, 0.5, names=["a", "b", "c"])
    assert fb.tolist() == [False, True, False]
    np.testing.assert_allclose(h[1], g[1], rtol=1e-6)
    assert not np.allclose(h[0], g[0])
    with pytest.warns(UserWarning, match="3 of 3"):  # d <= 1 always: nothing passes 1.0
        h, fb = retrieval.guided_descriptors(refined, d, g, 1.0)
    np.testing.assert_allclose(h, g, rtol=1e-6)


def test_retrieval_metrics_match_sklearn_and_hand_case():
    # 1-D descriptors: class 0 at 0, 0.1, 5; class 1 at 1, 1.2
    desc = np.array([[0.0], [0.1], [5.0], [1.0], [1.2]])
    labels = np.array([0, 0, 0, 1, 1])
    m = retrieval.retrieval_metrics(desc, labels, ks=(1, 2))
    # nearest others: 0->1 (hit), 1->0 (hit), 2->4 (miss), 3->4 (hit), 4->3 (hit)
    assert m["precision@1"] == pytest.approx(4 / 5)
    dist = squareform(pdist(desc))
    aps = []
    for q in range(len(desc)):
        others = np.arange(len(desc)) != q
        aps.append(average_precision_score(labels[others] == labels[q], -dist[q, others]))
    assert m["mAP"] == pytest.approx(np.mean(aps))


def test_d2_histogram_hand_case():
    pts = np.array([[[0.0, 0, 0], [1.0, 0, 0]]])  # distances 0 (same point) or 1
    hist = retrieval.d2_histogram(pts, bins=4, num_pairs=2000, seed=0)
    assert hist.shape == (1, 4) and hist.sum() == pytest.approx(1.0)
    assert hist[0, 0] + hist[0, 2] == pytest.approx(1.0)  # [0, .5) and [1, 1.5)
    assert 0.4 < hist[0, 2] < 0.6


def test_query_in_index_comes_first(detector):
    syn = make_synthetic_set("synthetic_mix", 8, num_points=256, seed=1)
    coll = ShapeCollection(points=syn.points, names=syn.names, labels=syn.labels,
                           class_names=syn.class_names)
    index = retrieval.build_index(coll, detector, threshold=0.5)
    assert index.points.shape == (8, 128, 3) and index.d.shape == (8, 128)
    for kind in retrieval.DESCRIPTORS:
        for i in range(len(index)):
            order, dist = retrieval.rank(index.descriptors[kind], index.descriptors[kind][i], 3)
            assert order[0] == i and dist[0] == pytest.approx(0.0, abs=1e-6)
            assert np.all(np.diff(dist) >= 0)


def test_index_roundtrip(detector, tmp_path):
    syn = make_synthetic_set("airplanes", 4, num_points=128, seed=0)
    coll = ShapeCollection(points=syn.points, names=syn.names, labels=syn.labels,
                           class_names=syn.class_names)
    index = retrieval.build_index(coll, detector, threshold=0.3)
    back = retrieval.RetrievalIndex.load(index.save(tmp_path / "index.npz"))
    assert back.names == index.names and back.threshold == 0.3
    assert back.class_names == tuple(syn.class_names)
    for k in retrieval.DESCRIPTORS:
        np.testing.assert_array_equal(back.descriptors[k], index.descriptors[k])
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not an index written by app=retrieval"):
        retrieval.RetrievalIndex.load(tmp_path / "other.npz")


# -------------------------------------------------------------------------------- sampling


def airplane_with_mask(num_points=3000, seed=0):
    syn = make_synthetic_set("airplanes", 1, num_points=num_points, seed=seed)
    return syn.points[0].astype(np.float64), syn.gt_mask[0]


@pytest.mark.parametrize("n", [64, 200])
@pytest.mark.parametrize("strength", [0.0, 0.7])
def test_poisson_exact_count_and_minimum_spacing(n, strength):
    pts, mask = airplane_with_mask(1500)
    res = sampling.poisson_disk_sample(pts, n, d=mask.astype(float), strength=strength, seed=3)
    assert len(res.indices) == n == len(np.unique(res.indices))
    assert res.scale > 0
    s = pts[res.indices]
    pair = squareform(pdist(s)) / ((res.radii[:, None] + res.radii[None]) / 2)
    np.fill_diagonal(pair, np.inf)
    assert pair.min() >= res.scale * (1 - 1e-9)  # every pair respects its disks
    if strength == 0.0:
        assert pdist(s).min() >= res.scale * (1 - 1e-9)
        # a Poisson-disk set is far better spread than a random subset of the same size
        rand = pts[np.random.default_rng(0).choice(len(pts), n, replace=False)]
        assert pdist(s).min() > 2 * pdist(rand).min()


def test_adaptive_sampling_favours_high_d_part():
    shares = {"adaptive": [], "uniform": []}
    for seed in range(3):
        pts, mask = airplane_with_mask(3000, seed)
        d = mask.astype(float)  # known high-d part: the engines and horizontal tail
        for method, strength in (("adaptive", 0.7), ("uniform", 0.0)):
            res = sampling.poisson_disk_sample(pts, 128, d=d, strength=strength, seed=seed)
            shares[method].append(mask[res.indices].mean())
    adaptive, uniform = np.mean(shares["adaptive"]), np.mean(shares["uniform"])
    assert adaptive > 1.5 * uniform, shares
    assert all(a > u for a, u in zip(shares["adaptive"], shares["uniform"], strict=True))


def test_poisson_bad_arguments():
    pts = np.random.default_rng(0).random((50, 3))
    with pytest.raises(ValueError, match="sampling.strength"):
        sampling.poisson_disk_sample(pts, 10, d=np.zeros(50), strength=1.0)
    with pytest.raises(ValueError, match="sampling.n=60"):
        sampling.poisson_disk_sample(pts, 60)
    assert len(sampling.poisson_disk_sample(pts, 50).indices) == 50


def test_coverage_stats_hand_case():
    cand = np.array([[0.0, 0, 0], [1, 0, 0], [3, 0, 0], [4, 0, 0]])
    d = np.array([0.9, 0.1, 0.8, 0.2])
    s = sampling.coverage_stats(cand, d, np.array([0, 2]), high=0.5)
    assert s["high_d_fraction"] == 1.0 and s["candidates_high_d"] == 0.5
    assert s["mean_d"] == pytest.approx(0.85)
    assert s["min_spacing"] == pytest.approx(3.0) and s["covering_radius"] == pytest.approx(1.0)


def test_predict_points_scores_every_point_once(detector):
    pts = np.random.default_rng(0).normal(size=(300, 3)).astype(np.float32)
    d = predict_points(detector, pts)  # 3 clouds of 128, the last topped up
    assert d.shape == (300,) and np.isfinite(d).all() and 0 <= d.min() and d.max() <= 1
    assert len(fit_points(pts, 500)) == 500 and len(fit_points(pts, 100)) == 100


# ----------------------------------------------------------------------------------- views


def test_hemisphere_directions_uniform():
    v = cameras.hemisphere_directions(50)
    assert v.shape == (50, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0)
    assert (v[:, 2] > 0).all()
    assert abs(v[:, 2].mean() - 0.5) < 0.01  # uniform on the hemisphere: E[z] = 1/2
    assert np.linalg.norm(v[:, :2].mean(axis=0)) < 0.05


def wall_scene():
    """Floor, a wall at x = 0 and a small box (the planted high-d object) at x = +1."""
    floor = trimesh.creation.box(extents=[6, 6, 0.1])
    floor.apply_translation([0, 0, -0.05])
    wall = trimesh.creation.box(extents=[0.1, 6, 2.0])
    wall.apply_translation([0, 0, 1.0])
    obj = trimesh.creation.box(extents=[0.5, 0.5, 0.5])
    obj.apply_translation([1.0, 0, 0.25])
    mesh = trimesh.util.concatenate([floor, wall, obj])
    face_obj = np.concatenate([np.full(len(floor.faces), -1), np.full(len(wall.faces), -1),
                               np.full(len(obj.faces), 0)])
    return mesh, face_obj


@pytest.mark.parametrize("engine", ["auto", "numpy"])
def test_visibility_respects_occlusion(engine):
    mesh, _ = wall_scene()
    cam = cameras.Camera(np.array([-4.0, 0, 1.0]), np.array([0.0, 0, 1.0]), 90.0)
    pts = np.array([[-0.05, 0, 1.0],    # front face of the wall: visible
                    [1.0, 0, 0.5],      # top of the object behind the wall: hidden
                    [-2.0, 0, 0.0],     # floor in front: visible
                    [-3.5, 3.0, 3.0]])  # outside the field of view
    assert raycast.visible_mask(mesh, pts, cam, 1e-3, engine).tolist() == [True, False, True, False]


def reference_visible(mesh, points, camera, tolerance):
    """Brute force: every ray against every triangle (trimesh's pure-numpy caster)."""
    from trimesh.ray.ray_triangle import RayMeshIntersector

    vec = points - camera.eye
    dist = np.linalg.norm(vec, axis=1)
    dirs = vec / dist[:, None]
    rays = np.flatnonzero(dirs @ -camera.direction >= np.cos(np.radians(camera.fov_deg) / 2))
    loc, index_ray, _ = RayMeshIntersector(mesh).intersects_location(
        np.repeat(camera.eye[None], len(rays), axis=0), dirs[rays], multiple_hits=False)
    hit = np.full(len(rays), np.inf)
    hit[index_ray] = np.linalg.norm(loc - camera.eye, axis=1)
    visible = np.zeros(len(points), dtype=bool)
    visible[rays] = hit >= dist[rays] - tolerance
    return visible


def test_point_behind_a_box_is_hidden_in_front_visible():
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    cam = cameras.Camera(np.array([-5.0, 0, 0]), np.zeros(3), 60.0)
    pts = np.array([[-0.5, 0.1, 0.2],   # on the face towards the camera
                    [0.5, 0.1, 0.2],    # on the far face: behind the box
                    [-2.0, 0.0, 0.0],   # in front of the box, in the air
                    [2.0, 0.0, 0.0],    # behind it
                    [2.0, 0.0, 1.5]])   # behind, but above the box's shadow
    expected = [True, False, True, False, True]
    for budget in (256.0, 12 * raycast.PAIR_BYTES / 2**20):  # one chunk; one ray per chunk
        assert raycast.visible_mask(box, pts, cam, 1e-3, "numpy", budget).tolist() == expected
    assert reference_visible(box, pts, cam, 1e-3).tolist() == expected


def test_numpy_visibility_equals_brute_force_rays():
    """On a cluttered scene, from outside and from inside its bounds (triangles crossing the
    camera plane), with the budget forcing many chunks: the same mask as ray casting."""
    rng = np.random.default_rng(0)
    parts = [trimesh.creation.box(extents=[6, 6, 0.1])]
    for _ in range(12):
        b = trimesh.creation.box(extents=rng.uniform(0.2, 1.0, 3))
        b.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
        b.apply_translation([*rng.uniform(-2.5, 2.5, 2), rng.uniform(0.2, 1.2)])
        parts.append(b)
    parts.append(trimesh.creation.icosphere(subdivisions=2, radius=0.6))
    mesh = trimesh.util.concatenate(parts)
    pts, _ = trimesh.sample.sample_surface(mesh, 1500, seed=1)
    look = np.array([0.0, 0, 0.5])
    cams = cameras.hemisphere_cameras(look, 3.0, 4) + [
        cameras.Camera(np.array([0.3, -0.2, 0.8]), np.array([2.0, 1.0, 0.3]), 90.0),
        cameras.Camera(np.array([-2.9, 0.0, 0.5]), look, 100.0)]
    tol = 1e-3 * float(np.linalg.norm(mesh.extents))
    agree, total = 0, 0
    for cam in cams:
        ref = reference_visible(mesh, pts, cam, tol)
        ours = raycast.visible_mask(mesh, pts, cam, tol, "numpy", memory_budget_mb=0.5)
        assert ref.any() and (~ref).any()
        agree += int((ours == ref).sum())
        total += len(pts)
    # float64 on both sides: only a ray through a triangle edge may differ
    assert agree / total >= 0.999


def test_visibility_engine_and_budget_errors():
    from distinct.memory_guard import MemoryBudgetError

    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    cam = cameras.Camera(np.array([-5.0, 0, 0]), np.zeros(3), 60.0)
    pts = np.array([[-0.5, 0.1, 0.2]])
    with pytest.raises(ValueError, match="views.ray_engine must be one of"):
        raycast.visible_mask(box, pts, cam, 1e-3, "optix")
    if not raycast.has_embree():
        with pytest.raises(ValueError, match="needs embreex"):
            raycast.visible_mask(box, pts, cam, 1e-3, "embree")
    # one ray's candidates do not fit: one line naming the setting, not an OOM kill
    with pytest.raises(MemoryBudgetError, match="views.memory_budget_mb"):
        raycast.occluded_rays(box.triangles, cam, np.array([[1.0, 0, 0]]), np.array([10.0]),
                            memory_budget_mb=1e-6)
    # the scene samples are checked before they are drawn
    with pytest.raises(MemoryBudgetError, match="lower views.num_points"):
        views.check_scene_memory(40000, 20000, 50, limit_bytes=1 << 20)
    views.check_scene_memory(40000, 20000, 50, limit_bytes=1 << 30)


def test_camera_seeing_planted_object_ranks_above_one_facing_away():
    mesh, face_obj = wall_scene()
    pts, faces = trimesh.sample.sample_surface(mesh, 8000, seed=0)
    d = (face_obj[faces] == 0).astype(float)
    look = np.array([0.0, 0, 0.5])
    sees = cameras.Camera(np.array([4.0, 0, 2.0]), look, 60.0)
    away = cameras.Camera(np.array([-4.0, 0, 2.0]), look, 60.0)
    ranked = view_scores.score_views(mesh, pts, d, [away, sees])
    assert ranked[0].camera is sees and ranked[0].score > 0.02
    assert ranked[1].score == 0.0  # the wall hides every high-d point
    # over the 50 hemisphere cameras, the best looks from the object's side of the wall
    cams = cameras.hemisphere_cameras(look, 3.0, 50)
    best = view_scores.score_views(mesh, pts, d, cams)[0]
    assert best.camera.eye[0] > 0


def test_local_best_view_box():
    mesh, face_obj = wall_scene()
    pts, faces = trimesh.sample.sample_surface(mesh, 4000, seed=0)
    scored, look, radius = view_scores.target_region(pts, [0.5, -0.5, 0, 1.5, 0.5, 1.0])
    assert scored.any() and np.allclose(look, [1.0, 0, 0.5]) and radius == pytest.approx(np.sqrt(3) / 2)
    with pytest.raises(ValueError, match="views.target"):
        view_scores.target_region(pts, [1, 1, 1, 0, 0, 0])
    with pytest.raises(ValueError, match="no point"):
        view_scores.target_region(pts, [10, 10, 10, 11, 11, 11])


def test_patch_merge_averages_overlapping_patches():
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0, 3, (3000, 2)), np.zeros(3000)]
    sd = patches.predict_scene(pts, PatchIndexPredictor(), patch_diameter=1.0, points_per_patch=64,
                             cover=0.6, scene_normalize=False)
    num = len(sd.centres)
    inside = np.linalg.norm(pts[:, None] - sd.centres[None], axis=2) <= 0.5
    np.testing.assert_array_equal(sd.coverage, inside.sum(1))
    assert (sd.coverage >= 1).all() and (sd.coverage >= 2).mean() > 0.5  # patches overlap
    expected = (inside * (np.arange(num) / (num - 1))[None]).sum(1) / inside.sum(1)
    np.testing.assert_allclose(sd.d, expected, atol=1e-6)
    # the default: raw scores averaged, then one min-max over the scene
    scene = patches.predict_scene(pts, PatchIndexPredictor(), 1.0, 64, 0.6)
    raw = 3 * expected + 1
    np.testing.assert_allclose(scene.d, (raw - raw.min()) / (raw.max() - raw.min()), atol=1e-5)


def test_synthetic_scene_layout():
    scene = scenes.build_synthetic_scene(["synthetic_mix/chair", "airplanes/four_engine",
                                          "synthetic_mix/mug"], spacing=1.5, object_size=0.8)
    assert len(scene.face_objects) == len(scene.mesh.faces) == len(scene.face_distinctive)
    assert set(np.unique(scene.face_objects)) == {-1, 0, 1, 2}
    assert scene.face_distinctive[scene.face_objects == 1].any()  # engines of the airplane
    assert not scene.face_distinctive[scene.face_objects == -1].any()
    for k in range(3):
        v = scene.mesh.vertices[np.unique(scene.mesh.faces[scene.face_objects == k])]
        assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # stands on the floor
        assert (v.max(0) - v.min(0)).max() == pytest.approx(0.8, rel=0.05)
    with pytest.raises(ValueError, match="neither a mesh file nor"):
        scenes.build_synthetic_scene(["no_such/thing"])


def test_no_stray_warnings_when_threshold_passes(detector):
    syn = make_synthetic_set("airplanes", 2, num_points=128, seed=0)
    coll = ShapeCollection(points=syn.points, names=syn.names)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        retrieval.build_index(coll, detector, threshold=0.5)


def test_projection_orientation():
    cam = cameras.Camera(np.array([4.0, 0, 0]), np.array([0.0, 0, 0]), 90.0)
    xy, depth = cameras.project(cam, np.array([[0.0, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0]]))
    np.testing.assert_allclose(xy[0], [0, 0], atol=1e-12)
    # looking down -x with z up: +y is to the right, +z up; tan(45 deg) = 1 at depth 4
    np.testing.assert_allclose(xy[1], [0.25, 0], atol=1e-12)
    np.testing.assert_allclose(xy[2], [0, 0.25], atol=1e-12)
    np.testing.assert_allclose(depth, [4, 4, 4, 2])
    assert cam.elevation_azimuth == pytest.approx((0.0, 0.0))


def test_shape_inputs(tmp_path):
    from distinct.apps.io import load_shapes, read_shape_points

    mesh = trimesh.creation.box(extents=[2, 1, 1])
    mesh.export(tmp_path / "box.ply")
    coll = load_shapes(tmp_path / "box.ply", pool_size=300)
    assert coll.points.shape == (1, 300, 3) and coll.names == ["box"]
    assert np.linalg.norm(coll.points[0], axis=1).max() == pytest.approx(1.0, rel=1e-5)
    pts = np.random.default_rng(0).random((40, 3))
    np.save(tmp_path / "p.npy", pts)
    np.savetxt(tmp_path / "p.xyz", np.c_[pts, np.ones(40)])  # extra columns are ignored
    np.testing.assert_allclose(read_shape_points(tmp_path / "p.npy", 10), pts)
    np.testing.assert_allclose(read_shape_points(tmp_path / "p.xyz", 10), pts)
    (tmp_path / "pts" / "a").mkdir(parents=True)
    np.save(tmp_path / "pts" / "a" / "one.npy", pts)
    np.savetxt(tmp_path / "pts" / "two.xyz", pts[:20])
    folder = load_shapes(tmp_path / "pts", pool_size=32)
    assert folder.names == ["a__one", "two"] and folder.points.shape == (2, 32, 3)
    assert folder.labels.tolist() == [0, -1] and folder.class_names == ["a"]
    (tmp_path / "x.abc").write_text("1 2 3")
    with pytest.raises(ValueError, match=r"unsupported shape file type '\.abc'"):
        read_shape_points(tmp_path / "x.abc", 10)
    with pytest.raises(FileNotFoundError, match="shape file not found"):
        read_shape_points(tmp_path / "missing.off", 10)
    bad = pts.copy()
    bad[0, 0] = np.nan
    np.save(tmp_path / "bad.npy", bad)
    with pytest.raises(ValueError, match="NaN"):
        read_shape_points(tmp_path / "bad.npy", 10)


def test_candidates_from_h5_by_name(detector, tmp_path):
    import h5py

    syn = make_synthetic_set("airplanes", 3, num_points=256, seed=0)
    with h5py.File(tmp_path / "s.h5", "w") as f:
        f["data"] = syn.points
        f["name"] = np.array(syn.names, dtype="S")
    cand = sampling.load_candidates(str(tmp_path / "s.h5"), detector, 256, shape=syn.names[2])
    np.testing.assert_allclose(cand.points, syn.points[2])
    assert cand.d.shape == (256,) and cand.name == syn.names[2]
    with pytest.raises(ValueError, match="sampling.shape='nope' is not in"):
        sampling.load_candidates(str(tmp_path / "s.h5"), detector, 256, shape="nope")
