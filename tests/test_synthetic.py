"""Tests for the procedural part-labelled synthetic shapes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from distinct.data.sources import normalize_unit_sphere
from distinct.data.synthetic import (
    AIRPLANE_PARTS,
    FAMILIES,
    MIX_PART_KIND,
    PartMesh,
    make_airplane,
    make_chair,
    make_lamp,
    make_mug,
    make_synthetic_set,
    make_table,
    sample_part_points,
    shared_part_frame,
    write_mesh_folder,
)

NUM_SHAPES = 12
NUM_POINTS = 1024


@pytest.fixture(scope="module")
def sets() -> dict:
    return {f: make_synthetic_set(f, NUM_SHAPES, NUM_POINTS, seed=0, keep_meshes=True)
            for f in FAMILIES}


def _part_points(s, i: int, names: list[str]) -> np.ndarray:
    ids = [s.part_names.index(n) for n in names]
    return np.isin(s.part_ids[i], ids)


def _faces_of(pm: PartMesh, names: list[str]) -> np.ndarray:
    """(n, 3, 3) vertex coordinates of the faces of the named parts, in face order."""
    m = pm.part_mask(names)
    return np.asarray(pm.mesh.vertices)[np.asarray(pm.mesh.faces)[m]]


# ------------------------------------------------------------------------------ determinism


def test_same_seed_identical_different_seed_different() -> None:
    for fam in ("airplanes", "synthetic_mix"):
        a = make_synthetic_set(fam, 6, 256, seed=5)
        b = make_synthetic_set(fam, 6, 256, seed=5)
        c = make_synthetic_set(fam, 6, 256, seed=6)
        for field in ("points", "gt_mask", "part_ids", "labels"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert a.names == b.names
        np.testing.assert_array_equal(a.labels, c.labels)
        # every single shape differs between seeds
        for i in range(len(a)):
            assert not np.allclose(a.points[i], c.points[i])


def test_mesh_generation_deterministic() -> None:
    for make in (lambda r: make_airplane("four_engine", r), make_chair, make_lamp, make_mug,
                 lambda r: make_table(r, "pedestal")):
        a, b = make(np.random.default_rng(3)), make(np.random.default_rng(3))
        np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
        np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
        np.testing.assert_array_equal(a.face_parts, b.face_parts)


def test_sampling_deterministic() -> None:
    pm = make_airplane("two_engine", np.random.default_rng(0))
    p1, f1 = sample_part_points(pm, 500, np.random.default_rng(1))
    p2, f2 = sample_part_points(pm, 500, np.random.default_rng(1))
    p3, _ = sample_part_points(pm, 500, np.random.default_rng(2))
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(f1, f2)
    assert not np.allclose(p1, p3)


# ----------------------------------------------------------------------- shapes and dtypes


def test_shapes_dtypes_and_classes(sets) -> None:
    for fam, s in sets.items():
        spec = FAMILIES[fam]
        assert s.points.shape == (NUM_SHAPES, NUM_POINTS, 3) and s.points.dtype == np.float32
        assert s.gt_mask.shape == (NUM_SHAPES, NUM_POINTS) and s.gt_mask.dtype == bool
        assert s.part_ids.shape == (NUM_SHAPES, NUM_POINTS) and s.part_ids.dtype == np.int64
        assert s.labels.shape == (NUM_SHAPES,) and s.labels.dtype == np.int64
        assert s.class_names == list(spec.class_names)
        assert s.part_names == list(spec.part_names)
        assert len(set(s.names)) == NUM_SHAPES
        assert set(s.labels.tolist()) == set(range(len(s.class_names)))
        assert s.part_ids.min() >= 0 and s.part_ids.max() < len(s.part_names)
        for i, name in enumerate(s.names):
            assert name.startswith(s.class_names[s.labels[i]] + "_")
            assert s.meshes[i].shape_type == s.class_names[s.labels[i]]
        assert make_synthetic_set(fam, 2, 16).meshes is None


def test_normalised(sets) -> None:
    for fam, s in sets.items():
        pts = s.points.astype(np.float64)
        if FAMILIES[fam].frame == "unit_sphere":
            np.testing.assert_allclose(np.linalg.norm(pts, axis=-1).max(axis=1), 1.0, atol=1e-5)
            np.testing.assert_allclose(pts.mean(axis=1), 0.0, atol=1e-5)
            continue
        for i in range(len(s)):
            shared = pts[i][~s.gt_mask[i]]
            # the shared parts fill the unit sphere (their farthest vertex is at 1; samples get
            # within ~5 % at the nose tip) around their own area-weighted centroid
            assert 0.9 < np.linalg.norm(shared, axis=1).max() <= 1.0 + 1e-6
            assert np.linalg.norm(shared.mean(axis=0)) < 0.06  # ~3 sampling standard errors
    unit = make_synthetic_set("airplanes", 4, 256, seed=0, frame="unit_sphere")
    np.testing.assert_allclose(np.linalg.norm(unit.points, axis=-1).max(axis=1), 1.0, atol=1e-5)
    with pytest.raises(ValueError, match="no_such_frame"):
        make_synthetic_set("airplanes", 2, 16, frame="no_such_frame")


@pytest.mark.parametrize("family", ["airplanes", "airplanes_two", "tails"])
def test_shared_frame_is_type_independent(family) -> None:
    """Identically seeded shapes of the two types get the identical frame, so the shared parts
    keep one distribution across types; the unit-sphere frame moves and shrinks them."""
    spec = FAMILIES[family]
    moved = []
    for seed in range(4):
        pa, pb = (spec.build(c, np.random.default_rng(seed)) for c in spec.class_names)
        (ca, sa), (cb, sb) = shared_part_frame(pa), shared_part_frame(pb)
        np.testing.assert_array_equal(ca, cb)
        assert sa == sb
        ua = np.asarray(pa.mesh.vertices)
        ub = np.asarray(pb.mesh.vertices)
        moved.append(np.linalg.norm(ua.mean(axis=0) - ub.mean(axis=0)))
    if family != "airplanes_two":  # there the outer engines sit near the centroid already
        assert max(moved) > 1e-3


def test_shared_frame_hand_computed() -> None:
    # two unit right triangles: the shared one (area 0.5, centroid (1/3, 1/3, 0)) sets the frame
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 5]], float)
    mesh = trimesh.Trimesh(verts, [[0, 1, 2], [3, 4, 5]], process=False)
    pm = PartMesh(mesh, np.array([0, 1]), ["base", "extra"], ["extra"], "t")
    centre, scale = shared_part_frame(pm)
    np.testing.assert_allclose(centre, [1 / 3, 1 / 3, 0])
    assert np.isclose(scale, np.hypot(2 / 3, 1 / 3))
    pm_all = PartMesh(mesh, np.array([0, 1]), ["base", "extra"], ["base", "extra"], "t")
    np.testing.assert_allclose(shared_part_frame(pm_all)[0], [17 / 6, 17 / 6, 2.5])


def test_normalize_unit_sphere() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(100, 3)) * 7 + 3
    y = normalize_unit_sphere(x)
    assert np.isclose(np.linalg.norm(y, axis=1).max(), 1.0)
    np.testing.assert_allclose(y.mean(axis=0), 0.0, atol=1e-12)
    batched = normalize_unit_sphere(np.stack([x, 2 * x]).astype(np.float32))
    assert batched.dtype == np.float32
    np.testing.assert_allclose(batched[0], y, atol=1e-5)
    np.testing.assert_allclose(batched[1], y, atol=1e-5)


def test_proportions_and_interleaving() -> None:
    s = make_synthetic_set("airplanes", 8, 32)
    assert s.labels.tolist() == [0, 1] * 4
    s = make_synthetic_set("airplanes", 10, 32, proportions=[3, 1])
    assert np.bincount(s.labels).tolist() == [8, 2]
    s = make_synthetic_set("synthetic_mix", 9, 32)
    assert sorted(np.bincount(s.labels).tolist()) == [2, 2, 2, 3]
    with pytest.raises(ValueError):
        make_synthetic_set("airplanes", 4, 32, proportions=[1.0])


def test_unknown_family() -> None:
    with pytest.raises(ValueError, match="no_such_family") as err:
        make_synthetic_set("no_such_family", 4)
    assert "airplanes" in str(err.value)
    with pytest.raises(ValueError, match="no_such_family"):
        write_mesh_folder("no_such_family", "/tmp/unused", 1)
    with pytest.raises(ValueError, match="jet"):
        make_airplane("jet", np.random.default_rng(0))


# ----------------------------------------------------------------------------- masks


def _fraction_ok(frac: float, lo: float = 0.01, hi: float = 0.40) -> bool:
    return lo < frac < hi


def test_mask_airplanes(sets) -> None:
    s = sets["airplanes"]
    for i in range(len(s)):
        cls = s.class_names[s.labels[i]]
        parts = (["inner_wing_engine", "outer_wing_engine", "horizontal_tail"]
                 if cls == "four_engine" else ["rear_engine", "horizontal_tail"])
        np.testing.assert_array_equal(s.gt_mask[i], _part_points(s, i, parts))
        assert _fraction_ok(s.gt_mask[i].mean())
        present = {s.part_names[j] for j in np.unique(s.part_ids[i])}
        if cls == "four_engine":
            assert "rear_engine" not in present and "outer_wing_engine" in present
        else:
            assert not present & {"inner_wing_engine", "outer_wing_engine"}
            assert "rear_engine" in present


def test_mask_airplanes_two(sets) -> None:
    s = sets["airplanes_two"]
    for i in range(len(s)):
        cls = s.class_names[s.labels[i]]
        outer = _part_points(s, i, ["outer_wing_engine"])
        if cls == "two_engine":
            assert not s.gt_mask[i].any() and not outer.any()
            assert _part_points(s, i, ["inner_wing_engine"]).any()
        else:
            assert s.gt_mask[i].any()
            np.testing.assert_array_equal(s.gt_mask[i], outer)
            assert _fraction_ok(s.gt_mask[i].mean())
            # outer engines are further out than the inner ones
            inner = _part_points(s, i, ["inner_wing_engine"])
            p = s.points[i]
            assert np.abs(p[outer, 1]).min() > np.abs(p[inner, 1]).max() * 0.9


def test_mask_tails(sets) -> None:
    s = sets["tails"]
    for i in range(len(s)):
        np.testing.assert_array_equal(s.gt_mask[i], _part_points(s, i, ["horizontal_tail"]))
        assert _fraction_ok(s.gt_mask[i].mean())
        assert _part_points(s, i, ["inner_wing_engine"]).any()  # the (non-distinctive) engines
        p = s.points[i]
        ht, fin = p[s.gt_mask[i]], p[_part_points(s, i, ["vertical_tail"])]
        if s.class_names[s.labels[i]] == "t_tail":
            assert ht[:, 2].min() > fin[:, 2].max() - 0.05  # stabiliser on top of the fin
        else:
            assert ht[:, 2].max() < fin[:, 2].min() + 0.05  # stabiliser below the fin root


def test_mask_mix_class_specific(sets) -> None:
    s = sets["synthetic_mix"]
    kinds = {c: set() for c in s.class_names}
    for i in range(len(s)):
        kinds[s.class_names[s.labels[i]]] |= {
            MIX_PART_KIND[s.part_names[j]] for j in np.unique(s.part_ids[i])}
    expected = {"chair": {"backrest", "armrest"}, "table": set(), "lamp": {"shade", "bulb"},
                "mug": {"handle"}}
    for i in range(len(s)):
        cls = s.class_names[s.labels[i]]
        masked = {s.part_names[j] for j in np.unique(s.part_ids[i][s.gt_mask[i]])}
        assert masked <= expected[cls]
        others = set().union(*(k for c, k in kinds.items() if c != cls))
        assert not {MIX_PART_KIND[p] for p in masked} & others
        present = {s.part_names[j] for j in np.unique(s.part_ids[i])}
        assert masked == expected[cls] & present
        if cls == "table":
            assert not s.gt_mask[i].any()
        else:
            assert _fraction_ok(s.gt_mask[i].mean(), 0.01, 0.9)


def test_chair_and_table_variation() -> None:
    rng = np.random.default_rng(0)
    chairs = [make_chair(rng, base="swivel") for _ in range(16)]
    has_arms = ["armrest" in {c.part_names[j] for j in np.unique(c.face_parts)} for c in chairs]
    assert any(has_arms) and not all(has_arms)
    forced = make_chair(np.random.default_rng(1), armrests=True)
    assert forced.distinctive_parts == ["backrest", "armrest"]
    assert make_chair(np.random.default_rng(1), armrests=False).distinctive_parts == ["backrest"]
    # base / armrests do not change the seat and backrest of an identically seeded chair
    a = make_chair(np.random.default_rng(4), base="legs", armrests=True)
    b = make_chair(np.random.default_rng(4), base="swivel", armrests=False)
    np.testing.assert_array_equal(_faces_of(a, ["seat", "backrest"]),
                                  _faces_of(b, ["seat", "backrest"]))
    t = make_table(np.random.default_rng(0), base="pedestal")
    assert t.distinctive_parts == []
    assert {t.part_names[j] for j in np.unique(t.face_parts)} == {"tabletop", "column",
                                                                 "base_disc"}


# ---------------------------------------------------------------------- exact ground truth


@pytest.mark.parametrize(
    "a, b, shared",
    [
        (("four_engine", "low"), ("two_engine", "low"),
         ["fuselage", "wing", "vertical_tail", "horizontal_tail", "inner_wing_engine"]),
        (("two_engine", "low"), ("two_engine", "t"),
         ["fuselage", "wing", "vertical_tail", "inner_wing_engine"]),
        (("four_engine", "low"), ("tail_engine", "t"), ["fuselage", "wing", "vertical_tail"]),
    ],
)
def test_shared_parts_identical(a, b, shared) -> None:
    for seed in range(5):
        pa = make_airplane(a[0], np.random.default_rng(seed), tail=a[1])
        pb = make_airplane(b[0], np.random.default_rng(seed), tail=b[1])
        for part in shared:
            fa, fb = _faces_of(pa, [part]), _faces_of(pb, [part])
            assert len(fa) > 0
            np.testing.assert_array_equal(fa, fb)
        # and the distinctive parts really differ
        rest = [p for p in AIRPLANE_PARTS if p not in shared]
        fa, fb = _faces_of(pa, rest), _faces_of(pb, rest)
        assert fa.shape != fb.shape or not np.allclose(fa, fb)


def test_two_engine_positions_are_inner_four_engine_positions() -> None:
    pa = make_airplane("four_engine", np.random.default_rng(11))
    pb = make_airplane("two_engine", np.random.default_rng(11))
    assert not pb.part_mask(["outer_wing_engine"]).any()
    np.testing.assert_array_equal(_faces_of(pa, ["inner_wing_engine"]),
                                  _faces_of(pb, ["inner_wing_engine"]))


def test_default_airplane_ground_truth() -> None:
    rng = np.random.default_rng(0)
    assert set(make_airplane("four_engine", rng).distinctive_parts) == {
        "inner_wing_engine", "outer_wing_engine", "horizontal_tail"}
    assert set(make_airplane("tail_engine", rng).distinctive_parts) == {
        "rear_engine", "horizontal_tail"}
    assert make_airplane("two_engine", rng).distinctive_parts == []
    assert make_airplane("two_engine", rng, tail="t").distinctive_parts == ["horizontal_tail"]
    assert make_airplane("tail_engine", rng).shape_type == "tail_engine"


# ----------------------------------------------------------------------------- sampling


def test_points_lie_on_mesh() -> None:
    rng = np.random.default_rng(0)
    shapes = [make_airplane("four_engine", rng), make_airplane("tail_engine", rng),
              make_chair(rng, armrests=True), make_lamp(rng), make_mug(rng)]
    for pm in shapes:
        pts, face = sample_part_points(pm, 300, np.random.default_rng(1))
        assert pts.dtype == np.float32 and face.dtype == np.int64
        _, dist, _ = trimesh.proximity.closest_point(pm.mesh, pts.astype(np.float64))
        scale = np.linalg.norm(pm.mesh.extents)
        assert dist.max() < 1e-5 * scale
        # the point lies in its own face's plane
        tri = pm.mesh.triangles[face]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        off = np.abs(np.einsum("ij,ij->i", pts - tri[:, 0], n))
        assert off.max() < 1e-5 * scale


def test_area_proportional_sampling() -> None:
    pm = make_airplane("four_engine", np.random.default_rng(2))
    n = 40000
    _, face = sample_part_points(pm, n, np.random.default_rng(3))
    area = pm.mesh.area_faces
    for pid, name in enumerate(pm.part_names):
        expected = area[pm.face_parts == pid].sum() / area.sum()
        got = np.mean(pm.face_parts[face] == pid)
        sigma = np.sqrt(max(expected * (1 - expected), 1e-12) / n)
        assert abs(got - expected) < 5 * sigma + 1e-9, name


def test_meshes_are_modest() -> None:
    rng = np.random.default_rng(0)
    for pm in (make_airplane("four_engine", rng), make_airplane("tail_engine", rng),
               make_chair(rng, armrests=True), make_table(rng), make_lamp(rng), make_mug(rng)):
        assert 10 < len(pm.mesh.faces) < 4000
        assert pm.face_parts.shape == (len(pm.mesh.faces),)
        assert pm.mesh.area > 0 and np.isfinite(pm.mesh.vertices).all()


# --------------------------------------------------------------------------- mesh folder


@pytest.mark.parametrize("file_type", ["ply", "obj"])
def test_write_mesh_folder(tmp_path, file_type) -> None:
    paths = write_mesh_folder("airplanes", tmp_path, 4, seed=0, file_type=file_type)
    assert len(paths) == 4
    assert {p.parent.name for p in paths} == {"four_engine", "tail_engine"}
    ref = make_synthetic_set("airplanes", 4, 16, seed=0, keep_meshes=True)
    for p, name, pm in zip(paths, ref.names, ref.meshes, strict=True):
        assert p.exists() and p.suffix == f".{file_type}" and p.stem == name
        assert p.parent.parent == tmp_path
        m = trimesh.load(p, force="mesh")
        assert isinstance(m, trimesh.Trimesh) and len(m.faces) > 0
        np.testing.assert_allclose(m.area, pm.mesh.area, rtol=1e-4)
