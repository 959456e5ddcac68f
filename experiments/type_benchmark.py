"""The type benchmark: does ``preset=meshes`` find the types of folders it was not tuned on, and
say "no types" on folders of one type?

Writes the folders of :data:`distinct.data.synthetic.benchmark.TYPE_BENCHMARK` (22 pairs from
airplanes, furniture and primitives that differ in a small part, a placement, a shape or
several parts, and 6 one-type folders; every proportion drawn over at least +-20 % of its
mean) with :func:`~distinct.data.synthetic.write_mesh_folder` as ``<root>/folders/<name>/train``
(100 meshes, 50 per type, generator seed 0) and ``heldout`` (40 meshes, seed 1000), trains on
each as a user would::

    python train.py preset=meshes data.root=<train> num_clusters=2 seed=<s>

and writes one csv row per (folder, seed): the run's clustering (bank NMI against the types,
``clustered``, the test that decided and its figures, the first clusters), and on the held-out
shapes of each type that has a differing part the mean per-shape AUROC of d against it (the
checkpoint's rule), of PCA curvature and of the geometric contrast.

    python experiments/type_benchmark.py --write                  # folders only (seconds)
    python experiments/type_benchmark.py --figure docs/figures/type_benchmark.png
    python experiments/type_benchmark.py --split choose --seeds 0 --label default
    python experiments/type_benchmark.py --split heldout --seeds 0 1 2 --csv docs/results/type_benchmark.csv
    python experiments/type_benchmark.py --folders air_four_vs_two_engines --clusters 4 --label c4
    python experiments/type_benchmark.py --summary docs/results/type_benchmark.csv
    python experiments/type_benchmark.py --descriptors --csv docs/results/type_benchmark_first_clusters.csv
    python experiments/type_benchmark.py --support docs/results/type_benchmark.csv --labels default
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

import numpy as np

from distinct.experiment_runs import train_run
from distinct.runtime import cpu_name

ROOT = Path(__file__).resolve().parents[1]
TRAIN_SHAPES, HELDOUT_SHAPES, HELDOUT_SEED = 100, 40, 1000
METRIC_KEYS = ("epochs", "nmi", "cluster_silhouette", "cluster_stability", "cluster_consensus",
               "cluster_view_agreement", "cluster_descriptor_support", "cluster_sizes",
               "clustered", "types_test",
               "types_figures", "first_clustering_nmi", "first_clustering_silhouette",
               "first_clustering_p_value", "first_clustering_held_epochs",
               "first_clustering_released", "first_clustering_uncertain", "d_rule")


def write_folders(root: Path, name: str) -> tuple[Path, Path]:
    from distinct.data.synthetic import write_mesh_folder
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK

    spec = TYPE_BENCHMARK[name].spec
    train, heldout = root / "folders" / name / "train", root / "folders" / name / "heldout"
    for folder, count, seed in ((train, TRAIN_SHAPES, 0), (heldout, HELDOUT_SHAPES, HELDOUT_SEED)):
        if not (folder / ".complete").exists():
            write_mesh_folder(spec, folder, count, seed=seed)
            (folder / ".complete").touch()
    return train, heldout


def held_out_auroc(ckpt: Path, name: str) -> dict[str, float]:
    """Per type with a differing part: AUROC of d (checkpoint rule), curvature and geometric
    contrast on the held-out shapes of that type; ``auroc_d`` is their mean over types."""
    from distinct.data.synthetic import make_synthetic_set
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK
    from distinct.detector import Detector
    from distinct.evaluation.baselines import surface_variation
    from distinct.evaluation.metrics import gt_auroc

    spec = TYPE_BENCHMARK[name].spec
    held = make_synthetic_set(spec, HELDOUT_SHAPES, num_points=2048, seed=HELDOUT_SEED,
                              frame="unit_sphere")
    det = Detector.from_checkpoint(ckpt)
    out = det.predict_batch(held.points, all_rules=True)
    curv = surface_variation(held.points, 16)
    row: dict[str, float] = {}
    per_type = {"d": [], "curvature": [], "geometric_contrast": []}
    for c, cls in enumerate(spec.class_names):
        sel = held.labels == c
        if not held.gt_mask[sel].any():
            continue
        for key, scores in (("d", out["d"]), ("curvature", curv),
                            ("geometric_contrast", out.get("d_geometric_contrast"))):
            if scores is None:
                continue
            value = gt_auroc(scores[sel], held.gt_mask[sel])
            row[f"auroc_{key}_{cls}"] = value
            per_type[key].append(value)
    for key, values in per_type.items():
        if values:
            row[f"auroc_{key}"] = float(np.mean(values))
    return row


def purity(arrays: Path) -> float | None:
    """Share of the training shapes in their cluster's majority type (with C larger than the
    number of types, whether the clusters split the types further or mix them)."""
    if not arrays.exists():
        return None
    data = np.load(arrays)
    if "labels" not in data or (data["labels"] < 0).any():
        return None
    clusters, labels = data["clusters"], data["labels"]
    majority = sum(np.bincount(labels[clusters == k]).max() for k in np.unique(clusters))
    return round(float(majority) / len(labels), 3)


def run(name: str, seed: int, root: Path, label: str, clusters: int | None,
        overrides: list[str]) -> dict:
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK

    folder = TYPE_BENCHMARK[name]
    train, heldout = write_folders(root, name)
    num_clusters = clusters or max(2, folder.num_types)
    runs = root / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    run_dir = runs / f"{label}_{name}_s{seed}"
    row = {"label": label, "folder": name, "domain": folder.domain, "kind": folder.kind,
           "split": folder.split, "types": folder.num_types, "num_clusters": num_clusters,
           "seed": seed}
    metrics_path = run_dir / "metrics.json"
    row.update(train_run(ROOT / "train.py", [
        "preset=meshes", f"data.root={train}", f"data.eval_root={heldout}",
        f"num_clusters={num_clusters}", f"seed={seed}", *overrides],
        run_dir, runs / f"{label}_{name}_s{seed}.log"))
    row.update(overrides=" ".join(overrides), cpu=cpu_name(), cores=os.cpu_count())
    if metrics_path.exists():
        m = json.loads(metrics_path.read_text())
        row.setdefault("wall_s", m.get("wall_time_s"))
        row.update({key: m.get(key) for key in METRIC_KEYS})
        row["purity"] = purity(run_dir / "distinctiveness.npz")
        row.update(held_out_auroc(run_dir / "checkpoints" / "last.ckpt", name))
    return row


def descriptor_row(root: Path, name: str, first_clusters: str = "occupancy",
                   scale_axes: bool = False) -> dict:
    """The training-free first clustering of a folder's training meshes, as ``init_bank=
    descriptor`` with ``first_clusters=<first_clusters>`` computes it
    (:func:`~distinct.first_clusters.descriptor_clusters`; with ``scale_axes``: of the shapes
    scaled per axis, as ``data.scale_axes=true`` trains on them), against the types and
    against that option's null."""
    import time

    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate
    from sklearn.metrics import normalized_mutual_info_score

    from distinct.config import CONFIG_DIR
    from distinct.data.sources import load_mesh_folder
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK
    from distinct.data.unit_sphere import scale_axes_to_extent
    from distinct.first_clusters import descriptor_clusters, trusted

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        option = compose("train", overrides=["preset=meshes", f"first_clusters={first_clusters}"]
                         ).callbacks.recluster
    threshold = option.trusted_silhouette
    folder = TYPE_BENCHMARK[name]
    train, _ = write_folders(root, name)
    collection = load_mesh_folder(train, pool_size=2048,
                                  cache_dir=Path.home() / ".cache/distinct/meshes")
    points = scale_axes_to_extent(collection.points) if scale_axes else collection.points
    start = time.perf_counter()
    embedding, labels, _, null = descriptor_clusters(
        instantiate(option.descriptor), instantiate(option.descriptor_method), points, 2, 32,
        0, instantiate(option.descriptor_null))
    saved = root / "first_clusters" / f"{first_clusters}{'_scaled' if scale_axes else ''}_{name}.npz"
    saved.parent.mkdir(parents=True, exist_ok=True)
    np.savez(saved, embedding=embedding, clusters=labels, labels=collection.labels)
    types = folder.num_types > 1
    return {"folder": name, "domain": folder.domain, "kind": folder.kind, "split": folder.split,
            "first_clusters": first_clusters, "scale_axes": scale_axes,
            "nmi": (round(normalized_mutual_info_score(collection.labels, labels), 3)
                    if types else None),
            "silhouette": round(null["silhouette"], 3),
            "statistic": round(null["statistic"], 4), "null_mean": round(null["null_mean"], 4),
            "null_q95": round(null["null_q95"], 3) if "null_q95" in null else None,
            "null_q05": round(null["null_q05"], 4) if "null_q05" in null else None,
            "p_value": null["p_value"], "beats_null": null["p_value"] <= 0.05,
            "gap_ratio": round(null["gap_ratio"], 3) if "gap_ratio" in null else None,
            "trusted": trusted(null, threshold),
            "wall_s": round(time.perf_counter() - start, 1), "cpu": cpu_name()}


def descriptor_support_rows(root: Path, path: Path, labels: list[str]) -> list[dict]:
    """The rows of ``labels``' seed-0 runs in ``path`` with ``cluster_descriptor_support`` of
    their final clusters (``distinctiveness.npz``) in the embedding ``--descriptors`` saved
    for ``first_clusters=aligned_parts`` (seed 0, as the run's), as a run now reports it:
    judges runs made before the figure existed. A row whose saved embedding's first clusters
    are not the run's (another NMI against the types) is left out."""
    from sklearn.metrics import normalized_mutual_info_score

    from distinct.cluster_quality import descriptor_silhouette, descriptor_support

    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["label"] in labels and r["seed"] == "0"]
    out = []
    for r in rows:
        saved = root / "first_clusters" / f"aligned_parts_{r['folder']}.npz"
        arrays = root / "runs" / f"{r['label']}_{r['folder']}_s0" / "distinctiveness.npz"
        if not (saved.exists() and arrays.exists()):
            continue
        first, clusters = np.load(saved), np.load(arrays)["clusters"]
        if r.get("first_clustering_nmi") and int(r["types"]) > 1 and abs(
                normalized_mutual_info_score(first["labels"], first["clusters"])
                - float(r["first_clustering_nmi"])) > 1e-6:
            print(f"{r['folder']}: the saved first clusters are not the run's; left out")
            continue
        reference = descriptor_silhouette(first["embedding"], first["clusters"])
        out.append({**r, "cluster_descriptor_support": round(descriptor_support(
            clusters, (first["embedding"], reference)), 4)})
    return out


def rebank_row(root: Path, run_name: str, views: list[int]) -> dict:
    """A finished run's last network, its bank recomputed with each number of ``views`` (the
    scorer's views: rotations about z, fresh 1024-point subsets of each pool) and clustered
    as the run clusters its bank: NMI against the types. Shows whether the final network
    tells the types apart where a single-view bank does not."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf
    from sklearn.metrics import normalized_mutual_info_score

    from distinct.data.sources import load_mesh_folder
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK
    from distinct.data.triplets import FixedSampleDataset
    from distinct.detector import Detector

    label, name, seed = parse_run_name(run_name)
    folder = TYPE_BENCHMARK[name]
    run_dir = root / "runs" / run_name
    collection = load_mesh_folder(write_folders(root, name)[0], pool_size=2048,
                                  cache_dir=Path.home() / ".cache/distinct/meshes")
    detector = Detector.from_checkpoint(run_dir / "checkpoints" / "last.ckpt")
    bank_clouds = detector.training_frame(FixedSampleDataset(collection, 1024, seed).all_points())
    pools = detector.training_frame(collection.points)
    method = instantiate(OmegaConf.load(ROOT / "conf" / "cluster" / "spectral.yaml"))
    num_clusters = len(json.loads((run_dir / "metrics.json").read_text())["cluster_sizes"])
    row = {"label": label, "folder": name, "kind": folder.kind, "split": folder.split,
           "seed": seed, "num_clusters": num_clusters, "cpu": cpu_name()}
    for count in views:
        g = detector.scorer.score(bank_clouds, pools=pools, passes=count)["g"]
        clusters = method(g, num_clusters, seed=seed)
        row[f"nmi_views{count}"] = round(normalized_mutual_info_score(collection.labels,
                                                                      clusters), 3)
    return row


def parse_run_name(run_name: str) -> tuple[str, str, int]:
    """``<label>_<folder>_s<seed>`` -> (label, folder, seed); labels may hold underscores."""
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK

    stem, seed = run_name.rsplit("_s", 1)
    for name in sorted(TYPE_BENCHMARK, key=len, reverse=True):
        if stem.endswith("_" + name):
            return stem[: -len(name) - 1], name, int(seed)
    raise ValueError(f"{run_name}: not a type benchmark run folder")


def figure(path: Path) -> None:
    """One held-out shape of every type of every folder, its differing parts in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from distinct.data.synthetic import make_synthetic_set
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK

    panels = []
    for name, folder in TYPE_BENCHMARK.items():
        shapes = make_synthetic_set(folder.spec, folder.num_types, 1500, seed=HELDOUT_SEED,
                                    frame="unit_sphere")
        panels += [(f"{name}\n{cls}", shapes.points[c], shapes.gt_mask[c])
                   for c, cls in enumerate(shapes.class_names)]
    cols = 8
    rows = -(-len(panels) // cols)
    fig = plt.figure(figsize=(2.2 * cols, 2.3 * rows))
    for i, (title, points, mask) in enumerate(panels):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        ax.scatter(*points.T, s=0.4, c=np.where(mask, "#d62728", "#7f7f7f"))
        ax.set_title(title, fontsize=6)
        ax.view_init(elev=25, azim=-60)
        ax.set_box_aspect((1, 1, 1))
        ax.set_axis_off()
        lim = np.abs(points).max()
        ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=70)
    plt.close(fig)


def write_csv(path: Path, rows: list[dict], append: bool) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    if append and path.exists():
        with open(path, newline="") as f:
            old = list(csv.DictReader(f))
        keys = list(dict.fromkeys([*(old[0].keys() if old else []), *keys]))
        rows = old + rows
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def default_thresholds() -> dict[str, float]:
    """The ``clustered_thresholds`` of the current default (``preset=meshes``)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from distinct.config import CONFIG_DIR

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        conf = compose("train", overrides=["preset=meshes"])
    return dict(OmegaConf.to_container(conf.callbacks.recluster.clustered_thresholds))


def verdict(row: dict, thresholds: dict[str, float]) -> str:
    """The current default's verdict on a csv row's figures (rows of runs made before a
    threshold was added are judged again): ``True``, ``False (<test>)``, or ``- (no <figure>)``
    for a run made before that figure was reported. A row without the descriptor support
    (a run without first clusters from a descriptor, or made before the figure) is judged
    without it, as such a run judges itself."""
    from distinct.cluster_evidence import types_verdict
    from distinct.cluster_quality import DESCRIPTOR_FIGURE, measured_thresholds

    thresholds = measured_thresholds(thresholds, row.get(DESCRIPTOR_FIGURE) not in (None, ""))
    reported = row.get("types_figures") or ""  # a figure the run reported as NaN is in it
    missing = [k for k in thresholds if row.get(k) in (None, "") and k not in reported]
    if missing:  # a run made before the figure existed
        return f"- (no {missing[0].removeprefix('cluster_')})"
    figures = {k: float(row[k]) if row.get(k) not in (None, "") else float("nan")
               for k in thresholds}
    sizes = json.loads(row["cluster_sizes"]) if row.get("cluster_sizes") else []
    result = types_verdict(figures, thresholds, empty_clusters=sum(s == 0 for s in sizes))
    return "True" if result.has_types else f"False ({result.test})"


def either_rows(rows: list[dict], first: str, second: str,
                thresholds: dict[str, float]) -> list[dict]:
    """The rule "train ``first`` and ``second`` side by side, keep the run that reports types"
    on the runs both labels made: ``first`` where it reports types (or neither does), else
    ``second``; its wall is the longer of the two (one thread each on two cores, as the
    benchmark's runs are timed)."""
    by_label: dict[str, dict] = {first: {}, second: {}}
    for r in rows:
        if r["label"] in by_label:
            by_label[r["label"]][(r["folder"], r["seed"], r["num_clusters"])] = r
    out = []
    for key, a in by_label[first].items():
        b = by_label[second].get(key)
        if b is None:
            continue
        keep = b if verdict(a, thresholds) != "True" and verdict(b, thresholds) == "True" else a
        walls = [float(r["wall_s"]) for r in (a, b) if r.get("wall_s")]
        out.append({**keep, "label": f"either({first},{second})",
                    "wall_s": max(walls) if walls else ""})
    return out


def fill_rows(rows: list[dict], first: str, *fallbacks: str) -> list[dict]:
    """Rows labelled ``<first>+<fallback>...``: ``first``'s run of each (folder, seed, C),
    else the first of ``fallbacks`` that has one. For a label run only where it differs from
    another: where its first clusters were trusted (untrusted, ``init_bank=descriptor``
    starts exactly as ``init_bank=random``), or where they have uncertain shapes (without,
    ``core_silhouette`` trains as the default)."""
    labels = (first, *fallbacks)
    by_label = {label: {(r["folder"], r["seed"], r["num_clusters"]): r for r in rows
                        if r["label"] == label} for label in labels}
    keys = sorted(set().union(*by_label.values()))
    return [{**next(by_label[label][key] for label in labels if key in by_label[label]),
             "label": "+".join(labels)} for key in keys]


def summary(path: Path, either: list[str] | None = None,
            fill: list[str] | None = None) -> None:
    """Per label, split and seed: share of pairs at NMI >= 0.9 and reported clustered, share of
    one-type folders reported as having no types, AUROC of d where clustered, median wall
    (the verdicts count only runs that report every thresholded figure); ``either``: two
    labels, also summarised as :func:`either_rows` combines them; ``fill``: labels, also
    summarised as :func:`fill_rows` combines them."""
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK

    with open(path, newline="") as f:
        latest = {(r["label"], r["folder"], r["seed"], r["num_clusters"]): r
                  for r in csv.DictReader(f)}  # a rescored run: its last row
    rows = list(latest.values())
    if either:
        rows += either_rows(rows, *either, default_thresholds())
    if fill:
        rows += fill_rows(rows, *fill)
    groups: dict[tuple[str, str, int], list[dict]] = {}
    for r in rows:  # the benchmark's split, also for rows written before a folder moved
        key = (r["label"], TYPE_BENCHMARK[r["folder"]].split, int(r["seed"]))
        groups.setdefault(key, []).append(r)
    print("| label | split | seed | pairs NMI >= 0.9 | pairs clustered | one-type: no types "
          "| AUROC d >= 0.85 (clustered pairs) | median AUROC d | median wall (min) |")
    print("|---|---|---|---|---|---|---|---|---|")
    thresholds = default_thresholds()
    for (label, split, seed), rs in sorted(groups.items()):
        pairs = [r for r in rs if r["kind"] != "one_type"]
        ones = [r for r in rs if r["kind"] == "one_type"]
        nmi_ok = sum(float(r["nmi"] or 0) >= 0.9 for r in pairs)
        judged = [r for r in pairs if not verdict(r, thresholds).startswith("-")]
        ones = [r for r in ones if not verdict(r, thresholds).startswith("-")]
        clus = [r for r in judged if verdict(r, thresholds) == "True"]
        none = sum(verdict(r, thresholds) != "True" for r in ones)
        aur = [float(r["auroc_d"]) for r in clus if r.get("auroc_d")]
        walls = [float(r["wall_s"]) / 60 for r in rs if r.get("wall_s")]
        print(f"| {label} | {split} | {seed} | {nmi_ok}/{len(pairs)} | {len(clus)}/{len(judged)} | "
              f"{none}/{len(ones)} | {sum(a >= 0.85 for a in aur)}/{len(aur)} | "
              f"{np.median(aur) if aur else float('nan'):.2f} | "
              f"{np.median(walls) if walls else float('nan'):.1f} |")


def table(path: Path, labels: list[str] | None = None) -> None:
    """One markdown row per run of ``path`` (the last row of a rescored run)."""
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK

    with open(path, newline="") as f:
        latest = {(r["label"], r["folder"], r["seed"], r["num_clusters"]): r
                  for r in csv.DictReader(f)}

    def num(r: dict, key: str) -> str:
        return f"{float(r[key]):.2f}" if r.get(key) not in (None, "") else "-"

    thresholds = default_thresholds()
    print("| folder | kind | split | label | C | seed | NMI | purity | types found (failed test) | stability | "
          "consensus | view agreement | AUROC d | curvature | geometric contrast | wall (min) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    order = list(TYPE_BENCHMARK)
    for r in sorted(latest.values(), key=lambda r: (order.index(r["folder"]), r["label"],
                                                    int(r["num_clusters"]), int(r["seed"]))):
        if labels and r["label"] not in labels:
            continue
        wall = f"{float(r['wall_s']) / 60:.1f}" if r.get("wall_s") else "-"
        print(f"| {r['folder']} | {r['kind']} | {TYPE_BENCHMARK[r['folder']].split} | "
              f"{r['label']} | {r['num_clusters']} | {r['seed']} | {num(r, 'nmi')} | "
              f"{num(r, 'purity')} | "
              f"{verdict(r, thresholds)} | {num(r, 'cluster_stability')} | "
              f"{num(r, 'cluster_consensus')} | {num(r, 'cluster_view_agreement')} | "
              f"{num(r, 'auroc_d')} | {num(r, 'auroc_curvature')} | "
              f"{num(r, 'auroc_geometric_contrast')} | {wall} |")


def main() -> None:
    from distinct.data.synthetic.benchmark import TYPE_BENCHMARK

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--folders", nargs="+", default=None, choices=list(TYPE_BENCHMARK))
    parser.add_argument("--split", choices=("choose", "heldout", "fresh", "all"), default="all")
    parser.add_argument("--kinds", nargs="+", default=None)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--root", type=Path,
                        default=Path.home() / ".cache/distinct-runs/type_benchmark")
    parser.add_argument("--label", default="default")
    parser.add_argument("--clusters", type=int, default=None,
                        help="num_clusters (default: the folder's types, at least 2)")
    parser.add_argument("--overrides", nargs="*", default=[])
    parser.add_argument("--csv", type=Path, default=None)
    parser.add_argument("--write", action="store_true", help="write the folders and stop")
    parser.add_argument("--summary", type=Path, default=None, help="summarise a csv and stop")
    parser.add_argument("--either", nargs=2, default=None, metavar=("FIRST", "SECOND"),
                        help="with --summary: also the rule that trains both labels and "
                             "keeps the one that reports types")
    parser.add_argument("--fill", nargs="+", default=None, metavar="LABEL",
                        help="with --summary: also the first label's runs, the next label's "
                             "where it has none, and so on (a label run only where it "
                             "differs from the next)")
    parser.add_argument("--table", type=Path, default=None,
                        help="one markdown row per run of a csv and stop")
    parser.add_argument("--labels", nargs="+", default=None, help="with --table: only these")
    parser.add_argument("--figure", type=Path, default=None,
                        help="draw one shape of every type of every folder and stop")
    parser.add_argument("--rebank", nargs="+", type=int, default=None, metavar="VIEWS",
                        help="recluster finished runs' banks with these numbers of views "
                             "(with --labels: only these labels' runs) and stop")
    parser.add_argument("--support", type=Path, default=None, metavar="CSV",
                        help="append the rows of the --labels' seed-0 runs in CSV again with "
                             "the descriptor support of their final clusters (runs made "
                             "before it was reported; needs --descriptors' embeddings) and stop")
    parser.add_argument("--descriptors", action="store_true",
                        help="the first clusters of init_bank=descriptor against the null, "
                             "one row per folder, as loaded and with its axes scaled "
                             "(seconds; no training)")
    parser.add_argument("--first-clusters", nargs="+",
                        default=["occupancy", "aligned_parts_global", "aligned_parts"],
                        help="with --descriptors: these first_clusters options (conf/"
                             "first_clusters/); occupancy also with its axes scaled")
    args = parser.parse_args()
    if args.summary:
        summary(args.summary, args.either, args.fill)
        return
    if args.figure:
        figure(args.figure)
        return
    if args.table:
        table(args.table, args.labels)
        return
    if args.support:
        rows = descriptor_support_rows(args.root, args.support, args.labels or ["default"])
        for r in rows:
            print(r["label"], r["folder"], r["cluster_descriptor_support"])
        write_csv(args.support, rows, append=True)
        return
    names = args.folders or [n for n, f in TYPE_BENCHMARK.items()
                             if args.split in ("all", f.split)
                             and (args.kinds is None or f.kind in args.kinds)]
    if args.rebank:
        runs = sorted(p.parent.parent.name for p in (args.root / "runs").glob(
            "*/checkpoints/last.ckpt") if (p.parent.parent / "metrics.json").exists())
        rows = []
        for run_name in runs:
            label, name, _ = parse_run_name(run_name)
            if (args.labels and label not in args.labels) or name not in names or \
                    TYPE_BENCHMARK[name].num_types < 2:
                continue
            rows.append(rebank_row(args.root, run_name, args.rebank))
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "cpu"}), flush=True)
        if args.csv:
            write_csv(args.csv, rows, append=False)
        return
    if args.descriptors:
        rows = []
        if args.csv and args.csv.exists():
            args.csv.unlink()  # written afresh, row by row
        for option in args.first_clusters:
            for scale_axes in ((False, True) if option == "occupancy" else (False,)):
                for name in names:
                    rows.append(descriptor_row(args.root, name, option, scale_axes))
                    print(json.dumps({k: v for k, v in rows[-1].items() if k != "cpu"}),
                          flush=True)
                    if args.csv:
                        write_csv(args.csv, [rows[-1]], append=True)
        return
    if args.write:
        for name in names:
            print(name, *write_folders(args.root, name))
        return
    rows = []
    for seed in args.seeds:
        for name in names:
            row = run(name, seed, args.root, args.label, args.clusters, args.overrides)
            rows.append(row)
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v)
                              for k, v in row.items() if k not in ("cpu", "overrides")}),
                  flush=True)
            if args.csv:  # row by row: a stopped benchmark keeps what it finished
                write_csv(args.csv, [row], append=True)


if __name__ == "__main__":
    main()
