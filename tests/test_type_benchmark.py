"""The type benchmark's folders: nuisance spread, exact masks, splits (distinct.data.synthetic)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_script

from distinct.data.synthetic import make_airplane, make_synthetic_set, write_mesh_folder
from distinct.data.synthetic.benchmark import BENCHMARK_KINDS, TYPE_BENCHMARK
from distinct.data.synthetic.draws import ParameterDraw

PAIRS = [n for n, f in TYPE_BENCHMARK.items() if f.kind != "one_type"]
SHARED = [n for n in PAIRS if TYPE_BENCHMARK[n].shared_geometry]


def test_parameter_draw_without_spread_is_the_generator_itself():
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    draw = ParameterDraw(a)
    assert [draw(0.2, 0.5) for _ in range(5)] == [float(b.uniform(0.2, 0.5)) for _ in range(5)]
    assert not draw.widens


def test_parameter_draw_widens_to_the_spread_and_keeps_wider_ranges():
    draw = ParameterDraw(np.random.default_rng(0), spread=0.25)
    narrow = np.array([draw(0.95, 1.05) for _ in range(4000)])  # mean 1, +-5 % -> +-25 %
    assert 0.75 <= narrow.min() < 0.76 and 1.24 < narrow.max() <= 1.25
    wide = np.array([draw(0.0, 2.0) for _ in range(4000)])  # already +-100 %: unchanged
    assert 0.0 <= wide.min() < 0.01 and 1.99 < wide.max() <= 2.0


def test_parameter_draw_replaces_named_ranges_and_rejects_unknown_names():
    draw = ParameterDraw(np.random.default_rng(0), ranges={"sweep": (40.0, 41.0)})
    assert 40.0 <= draw(0.0, 5.0, "sweep") <= 41.0
    assert 0.0 <= draw(0.0, 5.0, "other") <= 5.0
    draw.check_used("b")
    with pytest.raises(ValueError, match="unknown parameter range.*'typo'"):
        make_airplane("two_engine", np.random.default_rng(0), ranges={"typo": (0.0, 1.0)})
    with pytest.raises(ValueError, match="spread"):
        ParameterDraw(np.random.default_rng(0), spread=1.5)


def test_spread_widens_the_proportions_of_a_plane():
    spans = []
    for spread in (0.0, 0.3):
        ext = [make_airplane("two_engine", np.random.default_rng(s), spread=spread).mesh.extents
               for s in range(60)]
        spans.append(np.ptp(np.array(ext)[:, 1] / np.array(ext)[:, 0]))  # span / length
    assert spans[1] > 1.8 * spans[0]


def test_the_benchmark_has_the_folders_the_issue_asks_for():
    kinds = [f.kind for f in TYPE_BENCHMARK.values()]
    assert len(PAIRS) >= 20 and kinds.count("one_type") >= 5
    assert set(kinds) == set(BENCHMARK_KINDS)
    assert {f.domain for f in TYPE_BENCHMARK.values()} == {"airplanes", "furniture",
                                                           "primitives"}
    for split in ("choose", "heldout", "fresh"):  # each part holds every kind and domain
        part = [f for f in TYPE_BENCHMARK.values() if f.split == split]
        assert {f.kind for f in part} == set(BENCHMARK_KINDS), split
        assert {f.domain for f in part} == {"airplanes", "furniture", "primitives"}, split
    assert all(f.spread >= 0.15 for f in TYPE_BENCHMARK.values())


@pytest.mark.parametrize("name", SHARED)
def test_a_pair_differs_only_in_its_masked_parts(name):
    """Both types built from identically seeded generators: every part outside both masks is
    bit-identical, and every type with a differing part has it in its mask."""
    spec = TYPE_BENCHMARK[name].spec
    for seed in range(3):
        shapes = [spec.build(cls, np.random.default_rng(seed)) for cls in spec.class_names]
        masked = set().union(*(pm.distinctive_parts for pm in shapes))
        assert masked, name
        for part in set(spec.part_names) - masked:
            verts = []
            for pm in shapes:
                faces = pm.mesh.faces[pm.part_mask([part])]
                verts.append(np.asarray(pm.mesh.vertices)[np.unique(faces)])
            assert len(verts[0]) == len(verts[1]) and np.array_equal(verts[0], verts[1]), \
                f"{name}: part {part!r} differs between the types but is not masked"


def test_a_folder_writes_and_samples_the_same_shapes(tmp_path):
    spec = TYPE_BENCHMARK["block_knob_place"].spec
    paths = write_mesh_folder(spec, tmp_path, 4, seed=5)
    assert sorted(p.parent.name for p in paths) == ["side", "side", "top", "top"]
    sampled = make_synthetic_set(spec, 4, 256, seed=5)
    assert sampled.family == "block_knob_place" and sampled.gt_mask.any(axis=1).all()
    one = make_synthetic_set(TYPE_BENCHMARK["one_blocks"].spec, 3, 64, seed=0)
    assert one.class_names == ["block"] and not one.gt_mask.any()


def test_the_benchmark_summary_judges_rows_with_the_current_thresholds(tmp_path, capsys):
    import csv

    bench = load_script("type_benchmark")
    thresholds = bench.default_thresholds()
    assert thresholds == {"cluster_silhouette": 0.25, "cluster_stability": 0.9,
                          "cluster_consensus": 0.9, "cluster_descriptor_support": 0.5}
    base = {"label": "default", "seed": "0", "num_clusters": "2", "cluster_sizes": "[50, 50]",
            "cluster_silhouette": "0.8", "cluster_stability": "1.0", "wall_s": "300"}
    rows = [
        {**base, "folder": "air_four_vs_two_engines", "kind": "small_part", "nmi": "0.95",
         "cluster_consensus": "1.0", "auroc_d": "0.9"},
        {**base, "folder": "chair_arms", "kind": "small_part", "nmi": "0.2",
         "cluster_consensus": "0.7", "auroc_d": "0.5"},
        {**base, "folder": "one_chairs", "kind": "one_type", "nmi": "0.0",
         "cluster_consensus": "0.5"},
        {**base, "folder": "one_tables", "kind": "one_type", "nmi": "0.0",
         "cluster_consensus": ""},  # a run from before consensus was reported
    ]
    assert bench.verdict(rows[0], thresholds) == "True"
    assert bench.verdict(rows[1], thresholds) == "False (cluster_consensus)"
    assert bench.verdict(rows[3], thresholds) == "- (no consensus)"
    held = {**rows[3], "types_figures": "cluster_silhouette 0.800 (>= 0.25), cluster_stability "
            "1.000 (>= 0.90), cluster_consensus nan (>= 0.90)"}  # reported, as NaN
    assert bench.verdict(held, thresholds) == "False (cluster_consensus)"
    # the descriptor support decides where a run measured it, and is dropped where not
    assert bench.verdict({**rows[0], "cluster_descriptor_support": "0.1"}, thresholds) == \
        "False (cluster_descriptor_support)"
    assert bench.verdict({**rows[0], "cluster_descriptor_support": "0.9"}, thresholds) == "True"
    path = tmp_path / "rows.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows + [{**rows[1], "seed": "1", "nmi": "0.95",
                                  "cluster_consensus": "1.0"}])
    bench.summary(path)
    lines = [r.split(" | ") for r in capsys.readouterr().out.splitlines() if "| heldout |" in r]
    # seed 0: 1 of 2 pairs at NMI >= 0.9 and found; the one-type folder judged is not
    # reported as types, the one without a consensus figure is not counted; seed 1 apart
    assert [line[2] for line in lines] == ["0", "1"]
    assert lines[0][3:7] == ["1/2", "1/2", "1/1", "1/1"]
    assert lines[1][3:7] == ["1/1", "1/1", "0/0", "0/1"]  # its d 0.5


def test_the_either_rule_keeps_the_run_that_reports_types(tmp_path, capsys):
    bench = load_script("type_benchmark")
    thresholds = bench.default_thresholds()
    base = {"seed": "0", "num_clusters": "2", "cluster_sizes": "[50, 50]",
            "cluster_silhouette": "0.8", "cluster_stability": "1.0", "kind": "small_part"}
    found = {"cluster_consensus": "1.0", "nmi": "1.0"}
    lost = {"cluster_consensus": "0.6", "nmi": "0.0"}
    rows = [  # chair_arms: only b finds it; mug_handle: both; chair_base: neither; b only
        {**base, **lost, "label": "a", "folder": "chair_arms", "wall_s": "300"},
        {**base, **found, "label": "b", "folder": "chair_arms", "wall_s": "360"},
        {**base, **found, "label": "a", "folder": "mug_handle", "wall_s": "300", "auroc_d": "1"},
        {**base, **found, "label": "b", "folder": "mug_handle", "wall_s": "200", "auroc_d": "0"},
        {**base, **lost, "label": "a", "folder": "chair_base", "wall_s": "300"},
        {**base, **lost, "label": "b", "folder": "chair_base", "wall_s": "300"},
        {**base, **found, "label": "b", "folder": "block_knob", "wall_s": "300"},
    ]
    either = {r["folder"]: r for r in bench.either_rows(rows, "a", "b", thresholds)}
    assert set(either) == {"chair_arms", "mug_handle", "chair_base"}  # runs both made
    assert either["chair_arms"]["nmi"] == "1.0" and either["chair_arms"]["wall_s"] == 360.0
    assert either["mug_handle"]["auroc_d"] == "1"  # both report types: the first
    assert either["chair_base"]["nmi"] == "0.0"
    assert {r["label"] for r in either.values()} == {"either(a,b)"}


def test_fill_takes_the_first_labels_run_and_the_fallbacks_elsewhere():
    bench = load_script("type_benchmark")
    base = {"seed": "0", "num_clusters": "2"}
    rows = [{**base, "label": "a", "folder": "chair_arms", "nmi": "1.0"},
            {**base, "label": "b", "folder": "chair_arms", "nmi": "0.0"},
            {**base, "label": "b", "folder": "mug_handle", "nmi": "0.5"},
            {**base, "label": "c", "folder": "chair_base", "nmi": "0.7"}]
    filled = {r["folder"]: r for r in bench.fill_rows(rows, "a", "b")}
    assert set(filled) == {"chair_arms", "mug_handle"}  # c is neither
    assert filled["chair_arms"]["nmi"] == "1.0" and filled["mug_handle"]["nmi"] == "0.5"
    assert {r["label"] for r in filled.values()} == {"a+b"}
    # three labels: a, else b, else c, in that order
    chained = {r["folder"]: r for r in bench.fill_rows(rows, "a", "b", "c")}
    assert {f: r["nmi"] for f, r in chained.items()} == {"chair_arms": "1.0",
                                                          "mug_handle": "0.5",
                                                          "chair_base": "0.7"}
    assert {r["label"] for r in chained.values()} == {"a+b+c"}


@pytest.mark.parametrize("option", ["occupancy", "aligned_parts"])
def test_descriptor_rows_test_each_first_clusters_option_as_a_run_would(tmp_path, monkeypatch,
                                                                       option):
    """``--descriptors``: the first clusters of a (shrunk) folder through
    ``descriptor_clusters`` with the option's descriptor, clustering and null, and the
    embedding saved beside the row."""
    bench = load_script("type_benchmark")
    monkeypatch.setattr(bench, "TRAIN_SHAPES", 12)
    monkeypatch.setattr(bench, "HELDOUT_SHAPES", 2)
    monkeypatch.setenv("HOME", str(tmp_path))  # the mesh cache
    row = bench.descriptor_row(tmp_path, "block_knob_place", option)
    assert row["first_clusters"] == option and row["split"] == "choose"
    assert 0.0 <= row["nmi"] <= 1.0 and 0.0 < row["p_value"] <= 1.0
    assert isinstance(row["trusted"], bool)
    assert (row["gap_ratio"] is None) == (option == "occupancy")
    saved = np.load(tmp_path / "first_clusters" / f"{option}_block_knob_place.npz")
    assert saved["embedding"].shape[0] == 12 == len(saved["clusters"]) == len(saved["labels"])


def test_support_rows_judge_finished_runs_in_their_saved_descriptor(tmp_path, capsys):
    """``--support``: a seed-0 run's final clusters measured in the embedding ``--descriptors``
    saved, against that embedding's own first clusters; a run whose first clusters are not
    the saved ones, or of another seed, is left out."""
    import csv

    from distinct.cluster_quality import descriptor_support
    from distinct.clustering import bank_silhouette

    bench = load_script("type_benchmark")
    rng = np.random.default_rng(0)
    labels = np.repeat([0, 1], 10)
    embedding = np.c_[labels * 4.0, rng.normal(0, 1, 20)]  # types along x, a continuum along y
    (tmp_path / "first_clusters").mkdir()
    np.savez(tmp_path / "first_clusters" / "aligned_parts_chair_arms.npz",
             embedding=embedding, clusters=labels, labels=labels)
    np.savez(tmp_path / "first_clusters" / "aligned_parts_one_chairs.npz",
             embedding=embedding, clusters=labels, labels=np.zeros(20, int))
    continuum = (embedding[:, 1] > 0).astype(int)
    for folder, clusters in (("chair_arms", labels), ("one_chairs", continuum)):
        (tmp_path / "runs" / f"default_{folder}_s0").mkdir(parents=True)
        np.savez(tmp_path / "runs" / f"default_{folder}_s0" / "distinctiveness.npz",
                 clusters=clusters)
    base = {"label": "default", "seed": "0", "num_clusters": "2"}
    rows = [{**base, "folder": "chair_arms", "types": "2", "first_clustering_nmi": "1.0"},
            {**base, "folder": "one_chairs", "types": "1", "first_clustering_nmi": ""},
            {**base, "folder": "chair_arms", "types": "2", "first_clustering_nmi": "1.0",
             "seed": "1"},
            {**base, "folder": "chair_arms", "types": "2", "first_clustering_nmi": "0.5",
             "label": "other"}]
    path = tmp_path / "rows.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    out = {r["folder"]: r for r in bench.descriptor_support_rows(tmp_path, path, ["default"])}
    assert set(out) == {"chair_arms", "one_chairs"}
    assert out["chair_arms"]["cluster_descriptor_support"] == pytest.approx(1.0)
    reference = bank_silhouette(embedding, labels, metric="euclidean")
    expected = descriptor_support(continuum, (embedding, reference))
    assert out["one_chairs"]["cluster_descriptor_support"] == pytest.approx(expected, abs=1e-4)
    assert expected < bench.default_thresholds()["cluster_descriptor_support"]
    (tmp_path / "runs" / "other_chair_arms_s0").mkdir()
    np.savez(tmp_path / "runs" / "other_chair_arms_s0" / "distinctiveness.npz", clusters=labels)
    assert bench.descriptor_support_rows(tmp_path, path, ["other"]) == []
    assert "not the run's" in capsys.readouterr().out
