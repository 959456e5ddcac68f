"""The evaluation tasks of ``python evaluate.py task=<name>``; each writes into ``run_dir``.

Every task returns its summary metrics; tables go to ``<task>.csv`` and ``<task>.md``,
plots to ``<task>.png`` and scalars/figures/tables to TensorBoard (``run_dir/tensorboard``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from sklearn.metrics import average_precision_score  # noqa: E402

from distinct.checkpointing import CheckpointError, read_checkpoint, read_clustering  # noqa: E402
from distinct.data.sources import ShapeCollection, resolve_path  # noqa: E402
from distinct.detector import Detector  # noqa: E402
from distinct.evaluation.downsample import classify, downsample_accuracy  # noqa: E402
from distinct.evaluation.importance import ImportanceProvider  # noqa: E402
from distinct.evaluation.keypoints import detector_fne_fpe  # noqa: E402
from distinct.evaluation.metrics import cluster_metrics, gt_auroc, per_shape_auroc  # noqa: E402
from distinct.evaluation.quality import quality_row  # noqa: E402
from distinct.evaluation.tables import markdown_table, mean_std  # noqa: E402
from distinct.evaluation.task_inputs import (  # noqa: E402
    _clouds,
    _require_labels,
    _subset_shapes,
)
from distinct.outputs import write_csv  # noqa: E402
from distinct.viewer import add_point_clouds  # noqa: E402

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- downsample

def run_downsample(
    collection: ShapeCollection,
    providers: list[ImportanceProvider],
    classifier,
    run_dir: Path,
    writer=None,
    sizes: Sequence[int] = (1024, 512, 256, 128, 64, 32),
    seeds: Sequence[int] = (0, 1, 2),
    rule: str | None = None,
    num_shapes: int | None = None,
    batch_size: int = 64,
    device: str = "cpu",
) -> dict[str, float]:
    """Accuracy of the reference classifier on clouds reduced by each provider.

    Writes ``downsample.csv`` (one row per provider, n, seed), ``downsample.md`` (mean ± std
    over seeds, %) and ``downsample.png``. ``rule`` overrides every provider's own rule.
    """
    _require_labels(collection, "downsample")
    shapes = _subset_shapes(collection, num_shapes, seeds[0])
    points, _ = _clouds(collection, None, 0, shapes)
    labels = collection.labels[shapes]
    sizes = [int(n) for n in sizes]
    full = float((classify(classifier, points, batch_size, device) == labels).mean())
    log.info("reference classifier on the full %d-point clouds: %.2f %% (%d shapes)",
             points.shape[1], 100 * full, len(points))
    rows: list[dict] = []
    notes: dict[str, str] = {}
    timing: dict[str, float] = {}
    for provider in providers:
        t0 = time.perf_counter()
        importance = None
        for seed in seeds:
            if importance is None or provider.seeded:
                importance = provider(points, labels, seed=seed)
            acc = downsample_accuracy(classifier, points, labels, importance, sizes, seed,
                                      rule or provider.rule, batch_size, device)
            rows += [{"provider": provider.label(), "supervised": provider.supervised,
                      "rule": rule or provider.rule, "n": n, "seed": seed, "accuracy": a}
                     for n, a in acc.items()]
        if provider.circular and (rule or provider.rule) == "proportional":
            positive = np.median((importance > 0).sum(1))
            notes[provider.label()] = (
                f"{provider.name}: reads the reference classifier itself. Points of importance "
                f"0 are drawn last, so at n >= its {positive:.0f} positive points per shape "
                "(median) every one is kept: circular (marked *)")
            notes[provider.label() + "#"] = str(positive)
        timing[provider.name] = round(time.perf_counter() - t0, 1)
        write_csv(run_dir / "downsample.csv", rows)  # after every provider: a cut run keeps it
        log.info("%s: %s (%.1f s)", provider.label(), {
            n: round(100 * float(np.mean([r["accuracy"] for r in rows if r["n"] == n
                                          and r["provider"] == provider.label()])), 1)
            for n in sizes}, timing[provider.name])

    header = ["importance", f"all {points.shape[1]}", *map(str, sizes)]
    table, summary = [], {"full_accuracy": full}
    for provider in providers:
        name = provider.label()
        circular = float(notes.get(name + "#", np.inf))
        cells = [name, f"{100 * full:.1f}"]
        for n in sizes:
            acc = [r["accuracy"] for r in rows if r["provider"] == name and r["n"] == n]
            cells.append(mean_std(acc) + (" *" if n >= circular else ""))
            summary[f"{provider.name}/{n}"] = float(np.mean(acc))
            if writer is not None:
                writer.add_scalar(f"downsample/{provider.name}", float(np.mean(acc)), n)
        table.append(cells)
    text = (f"Accuracy (%) of the reference classifier on {len(points)} test clouds reduced "
            f"to n points, mean ± std over seeds {list(seeds)}.\n\n"
            + markdown_table(header, table) + "".join(
                f"\n{v}" for k, v in notes.items() if not k.endswith("#")) + "\n")
    (run_dir / "downsample.md").write_text(text)
    log.info("\n%s", text)

    fig, ax = plt.subplots(figsize=(6, 4))
    for provider in providers:
        name = provider.label()
        acc = np.array([[r["accuracy"] for r in rows if r["provider"] == name and r["n"] == n]
                        for n in sizes])
        ax.errorbar(sizes, 100 * acc.mean(1), yerr=100 * acc.std(1), marker="o", capsize=3,
                    label=name, linestyle="--" if provider.supervised else "-")
    ax.axhline(100 * full, color="gray", linewidth=0.8, label=f"all {points.shape[1]} points")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("points kept (n)")
    ax.set_ylabel("accuracy (%)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(run_dir / "downsample.png", dpi=120)
    if writer is not None:
        writer.add_figure("downsample/plot", fig)
        writer.add_text("downsample/table", text)
    plt.close(fig)
    summary.update({f"time_s/{k}": v for k, v in timing.items()})
    return summary


# --------------------------------------------------------------------------- gt

def run_gt(
    collection: ShapeCollection,
    providers: list[ImportanceProvider],
    run_dir: Path,
    writer=None,
    num_points: int | None = 1024,
    num_shapes: int | None = None,
    seed: int = 0,
) -> dict[str, float]:
    """AUROC and average precision of each provider against the ground-truth part masks.

    Writes ``gt.csv`` (per provider and shape) and ``gt.md`` (per shape type and overall).
    """
    if collection.gt_mask is None:
        raise ValueError("task=gt: task.collection has no ground-truth masks (use a synthetic "
                         "part-labelled set, distinct.data.sources.load_synthetic)")
    shapes = _subset_shapes(collection, num_shapes, seed)
    points, idx = _clouds(collection, num_points, seed, shapes)
    masks = np.take_along_axis(collection.gt_mask[shapes], idx, axis=1)
    labels = collection.labels[shapes] if collection.labels is not None else None
    types = [collection.class_names[int(c)] if labels is not None and collection.class_names
             else "all" for c in (labels if labels is not None else np.zeros(len(shapes)))]
    rows, summary = [], {}
    for provider in providers:
        t0 = time.perf_counter()
        scores = provider(points, labels, seed=seed)
        if writer is not None:  # a few shapes' importance as coloured clouds (mesh plugin)
            shown = range(min(4, len(shapes)))
            add_point_clouds(writer, f"gt_3d/{provider.name}", points[:len(shown)],
                             scores[:len(shown)], [collection.names[shapes[s]] for s in shown],
                             normalize=True)
        auroc = per_shape_auroc(scores, masks)
        for s in range(len(shapes)):
            has_both = 0 < masks[s].sum() < masks.shape[1]
            ap = average_precision_score(masks[s], scores[s]) if has_both else float("nan")
            rows.append({"provider": provider.label(), "shape": collection.names[shapes[s]],
                         "type": types[s], "auroc": auroc[s], "ap": ap,
                         "positive_fraction": float(masks[s].mean())})
        log.info("%s: gt AUROC %.3f (%.1f s)", provider.label(), np.nanmean(auroc),
                 time.perf_counter() - t0)
    write_csv(run_dir / "gt.csv", rows)
    valid_types = sorted({r["type"] for r in rows if not np.isnan(r["auroc"])})
    header = ["importance", "AUROC", "AP", *[f"AUROC {t}" for t in valid_types], "AP chance"]
    table = []
    for provider in providers:
        mine = [r for r in rows if r["provider"] == provider.label() and not np.isnan(r["auroc"])]
        auroc = [r["auroc"] for r in mine]
        ap = [r["ap"] for r in mine]
        summary[f"{provider.name}/auroc"] = float(np.mean(auroc))
        summary[f"{provider.name}/ap"] = float(np.mean(ap))
        per_type = [mean_std([r["auroc"] for r in mine if r["type"] == t], 1, 3)
                    for t in valid_types]
        chance = np.mean([r["positive_fraction"] for r in mine])
        table.append([provider.label(), mean_std(auroc, 1, 3), mean_std(ap, 1, 3), *per_type,
                      f"{chance:.3f}"])
        if writer is not None:
            writer.add_scalar(f"gt/auroc/{provider.name}", float(np.mean(auroc)))
            writer.add_scalar(f"gt/ap/{provider.name}", float(np.mean(ap)))
    text = (f"Per-shape AUROC / average precision (mean ± std over shapes with a non-trivial "
            f"mask) of importance vs the ground-truth distinctive parts, {len(shapes)} shapes, "
            f"{points.shape[1]} points each. AP chance = the mean positive fraction.\n\n"
            + markdown_table(header, table))
    (run_dir / "gt.md").write_text(text)
    if writer is not None:
        writer.add_text("gt/table", text)
    log.info("\n%s", text)
    return summary


# --------------------------------------------------------------------------- fne_fpe

def run_fne_fpe(
    collection: ShapeCollection,
    tested: ImportanceProvider,
    reference: ImportanceProvider,
    run_dir: Path,
    writer=None,
    radii: Sequence[float] = tuple(np.round(np.linspace(0, 0.1, 11), 3)),
    threshold: float = 0.2,
    num_points: int | None = None,
    num_shapes: int | None = 400,
    seed: int = 0,
) -> dict[str, float]:
    """FNE / FPE of ``tested`` against ``reference`` over r, averaged over shapes.

    Writes ``fne_fpe.csv`` (r, mean FNE, mean FPE, shapes used) and ``fne_fpe.png``.
    """
    shapes = _subset_shapes(collection, num_shapes, seed)
    points, _ = _clouds(collection, num_points, seed, shapes)
    labels = collection.labels[shapes] if collection.labels is not None else None
    res = detector_fne_fpe(points, tested(points, labels, seed), reference(points, labels, seed),
                           [float(r) for r in radii], threshold)
    rows = []
    for i, r in enumerate(radii):
        rows.append({"r": float(r), "fne": float(np.nanmean(res["fne"][:, i])),
                     "fpe": float(np.nanmean(res["fpe"][:, i])),
                     "shapes_fne": int(np.isfinite(res["fne"][:, i]).sum()),
                     "shapes_fpe": int(np.isfinite(res["fpe"][:, i]).sum())})
        if writer is not None:
            writer.add_scalar("fne_fpe/fne", rows[-1]["fne"], i)
            writer.add_scalar("fne_fpe/fpe", rows[-1]["fpe"], i)
    write_csv(run_dir / "fne_fpe.csv", rows)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot([r["r"] for r in rows], [r["fne"] for r in rows], "o-", label="FNE")
    ax.plot([r["r"] for r in rows], [r["fpe"] for r in rows], "s-", label="FPE")
    ax.set_xlabel("r (fraction of the bounding-sphere diameter)")
    ax.set_ylabel("error")
    ax.set_ylim(0, 1)
    ax.set_title(f"{tested.label()} vs {reference.label()} (d > {threshold})", fontsize=8)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(run_dir / "fne_fpe.png", dpi=120)
    if writer is not None:
        writer.add_figure("fne_fpe/plot", fig)
    plt.close(fig)
    text = markdown_table(["r", "FNE", "FPE"], [[f"{r['r']:.2f}", f"{r['fne']:.3f}",
                                                 f"{r['fpe']:.3f}"] for r in rows])
    (run_dir / "fne_fpe.md").write_text(
        f"{tested.label()} (Q) vs {reference.label()} (Q^, reference), threshold {threshold}, "
        f"{len(shapes)} shapes; mean |Q| {res['tested_size'].mean():.0f}, mean |Q^| "
        f"{res['reference_size'].mean():.0f} of {points.shape[1]} points.\n\n" + text)
    log.info("\n%s", text)
    return {"fne@0.1": rows[-1]["fne"], "fpe@0.1": rows[-1]["fpe"], "fne@0": rows[0]["fne"],
            "fpe@0": rows[0]["fpe"]}


# --------------------------------------------------------------------------- clusters

def run_clusters(
    ckpt: str | Path,
    collection: ShapeCollection,
    run_dir: Path,
    writer=None,
    eval_collection: ShapeCollection | None = None,
    device: str = "cpu",
    batch_size: int = 16,
) -> dict[str, float]:
    """NMI / ARI / Hungarian accuracy of a checkpoint's final clusters against the labels.

    ``collection`` must be the training set of the checkpoint (same shapes, same order).
    With ``eval_collection``, held-out shapes are assigned to the nearest centroid (cosine on
    g) and scored as well. Writes ``clusters.md``.
    """
    path = resolve_path(ckpt)
    clustering = read_clustering(read_checkpoint(path))
    if clustering is None or clustering.assignments is None:
        raise CheckpointError(f"{path}: no final clustering stored")
    assignments = clustering.assignments
    _require_labels(collection, "clusters")
    if len(assignments) != len(collection):
        raise ValueError(f"task=clusters: {path} has clusters of {len(assignments)} shapes but "
                         f"task.collection has {len(collection)}: give the checkpoint's "
                         "training set")
    rows = [["train (final clusters)", len(assignments),
             *cluster_metrics(collection.labels, assignments).values()]]
    summary = {f"train/{k}": v for k, v in cluster_metrics(collection.labels,
                                                           assignments).items()}
    if eval_collection is not None:
        _require_labels(eval_collection, "clusters")
        det = Detector.from_checkpoint(path, device=device)
        nearest = det.predict_batch(eval_collection.points, batch_size=batch_size,
                                    rule="network")["clusters"]
        m = cluster_metrics(eval_collection.labels, nearest)
        rows.append(["held-out (nearest centroid)", len(nearest), *m.values()])
        summary.update({f"eval/{k}": v for k, v in m.items()})
    table = markdown_table(["shapes", "count", "NMI", "ARI", "cluster acc (Hungarian)"],
                           [[r[0], r[1], *(f"{v:.3f}" for v in r[2:])] for r in rows])
    (run_dir / "clusters.md").write_text(f"Clusters of {path}\n\n" + table)
    if writer is not None:
        for k, v in summary.items():
            writer.add_scalar(f"clusters/{k}", v)
        writer.add_text("clusters/table", table)
    log.info("\n%s", table)
    return summary


# --------------------------------------------------------------------------- quality

def run_quality(
    collection: ShapeCollection,
    providers: list[ImportanceProvider],
    run_dir: Path,
    writer=None,
    classifier=None,
    sizes: Sequence[int] = (512, 256, 128, 64, 32),
    seeds: Sequence[int] = (0, 1, 2),
    num_shapes: int | None = 100,
    up_axis: int = 2,
    seed: int = 0,
    batch_size: int = 64,
    device: str = "cpu",
) -> dict[str, float]:
    """One quality row per provider (:mod:`distinct.evaluation.quality`): seed and rotation
    stability and peak fraction on ``num_shapes`` shapes, the AUROC against ground-truth
    parts where the collection has them, and with a reference ``classifier`` the Table-1
    accuracy at each n in ``sizes`` (:func:`run_downsample`, on the same shapes).

    Writes ``quality.csv`` and ``quality.md``.
    """
    shapes = _subset_shapes(collection, num_shapes, seed)
    pools = collection.points[shapes]
    labels = None if collection.labels is None else collection.labels[shapes]
    masks = None if collection.gt_mask is None else np.asarray(collection.gt_mask)[shapes]
    rows: list[dict] = []
    for provider in providers:
        t0 = time.perf_counter()
        row, first, d = quality_row(lambda p, s, pr=provider: pr(p, labels, seed=s), pools,
                                    up_axis, seed)
        row = {"provider": provider.label(), **row}
        if masks is not None:
            row["gt_auroc"] = gt_auroc(d, np.take_along_axis(masks, first, axis=1))
        row["time_s"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
        log.info("%s: %s", provider.label(), {k: round(v, 3) if isinstance(v, float) else v
                                              for k, v in row.items()})
    if classifier is not None:
        accuracy = run_downsample(ShapeCollection(points=pools, labels=labels,
                                                  names=[collection.names[i] for i in shapes]),
                                  providers, classifier, run_dir, writer, sizes, seeds,
                                  batch_size=batch_size, device=device)
        for row, provider in zip(rows, providers, strict=True):
            row.update({f"acc_{n}": accuracy[f"{provider.name}/{n}"] for n in sizes})
    write_csv(run_dir / "quality.csv", rows)
    keys = [k for k in rows[0] if k != "provider"]
    text = (f"d quality on {len(shapes)} shapes (seed {seed}; stability = mean per-shape "
            "Spearman between two disjoint half-samplings / a random rotation about the up "
            "axis; peak fraction = share of points with d > 0.5).\n\n"
            + markdown_table(["provider", *keys],
                             [[r["provider"], *(f"{r[k]:.3f}" for k in keys)] for r in rows])
            + "\n")
    (run_dir / "quality.md").write_text(text)
    log.info("\n%s", text)
    if writer is not None:
        writer.add_text("quality/table", text)
    return {f"{r['provider']}/{k}": r[k] for r in rows for k in keys}
