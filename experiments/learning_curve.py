"""Quality of d against training compute, from the epoch checkpoints of one long run.

Each ``checkpoints/epoch<NNN>.ckpt`` of a ``train.py ... callbacks.checkpoint.keep_all=true``
run is scored with one read-out (``--scoring``, a ``conf/scoring/`` name, stored into a copy of
the file the way ``experiments/set_scoring.py`` does) by ``evaluate.py task=quality``: seed and
rotation stability, peak fraction and, with ``--classifier``, Table-1 accuracy at n = 512 ... 32
(3 seeds) on the same ``--num-shapes`` ModelNet10 test shapes. The baselines (curvature,
random, and fps when the classifier is given) are evaluated once on the same shapes;
``--reference label=ckpt`` adds other models (the weakly supervised one, the shipped one).
Rows go to ``--csv`` with the compute (epochs x training shapes) and the run's bank NMI of
that epoch (from its log); evaluated checkpoints are skipped, so it resumes, and ``--watch``
waits for new checkpoints until the run's ``metrics.json`` appears.

    python experiments/learning_curve.py --run ~/.cache/distinct-runs/lc \\
        --classifier <classifier last.ckpt> --csv docs/results/learning_curve_modelnet10.csv
"""

from __future__ import annotations

import argparse
import csv
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))
from set_scoring import store_scoring  # noqa: E402

EPOCH_LINE = re.compile(r"epoch (\d+)/\d+ \|.*?\| nmi ([\d.]+) \|")


def stamp_scoring(src: Path, dst: Path, scoring: str) -> None:
    """Copy ``src`` to ``dst`` with the ``conf/scoring/<scoring>.yaml`` read-out stored."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    store_scoring(dst, scoring)


def epoch_nmi(run: Path) -> dict[int, float]:
    """Bank NMI against the labels after each epoch, as the run logged it."""
    log = run / "train.log"
    text = log.read_text(errors="replace") if log.exists() else ""
    return {int(e): float(n) for e, n in EPOCH_LINE.findall(text)}


def quality(label: str, ckpt: Path | None, out: Path, args, providers: str) -> list[dict]:
    """Rows of ``evaluate.py task=quality`` for one checkpoint (or only the baselines)."""
    run_dir = out / label
    cmd = [sys.executable, str(ROOT / "evaluate.py"), "task=quality",
           f"task.providers={providers}", f"task.num_shapes={args.num_shapes}",
           f"hydra.run.dir={run_dir}"]
    if ckpt is not None:
        cmd.append(f"task.checkpoints={{{label}:{ckpt}}}")
    if args.classifier:
        cmd.append(f"classifier.ckpt={args.classifier}")
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    with open(run_dir / "quality.csv") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        row["eval_s"] = round(time.perf_counter() - t0, 1)
    return rows


def markdown(path: Path) -> str:
    """The curve's rows as a markdown table (accuracies in %)."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    sizes = [k[4:] for k in rows[0] if k.startswith("acc_")] if rows else []
    head = ["model", "shape-epochs", "bank NMI", "seed stab.", "rotation stab.", "d > 0.5",
            *(f"n = {n}" for n in sizes)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        name = r["provider"] if r["label"] == "baselines" else r["label"]
        cells = [name, r.get("shape_epochs") or "", f"{float(r['bank_nmi']):.3f}"
                 if r.get("bank_nmi") else "", f"{float(r['seed_stability']):.3f}",
                 f"{float(r['rotation_stability']):.3f}", f"{float(r['peak_fraction']):.3f}",
                 *(f"{100 * float(r['acc_' + n]):.1f}" if r.get("acc_" + n) else ""
                   for n in sizes)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, help="train.py run folder")
    ap.add_argument("--classifier", help="reference classifier last.ckpt (Table-1 columns)")
    ap.add_argument("--scoring", default="network_contrast", help="conf/scoring/ name")
    ap.add_argument("--num-shapes", type=int, default=100)
    ap.add_argument("--shapes", type=int, default=3928, help="training shapes of the run")
    ap.add_argument("--reference", nargs="*", default=[], help="label=ckpt (scored as stored)")
    ap.add_argument("--csv", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=Path("~/.cache/distinct-runs/learning_curve"))
    ap.add_argument("--watch", action="store_true", help="wait for new checkpoints")
    ap.add_argument("--table", action="store_true", help="print --csv as a markdown table")
    args = ap.parse_args()
    if args.table:
        print(markdown(args.csv))
        return
    if args.run is None:
        ap.error("--run is required (except with --table)")
    run, out = args.run.expanduser(), args.out.expanduser()
    done: list[dict] = []
    if args.csv.exists():
        with open(args.csv) as f:
            done = list(csv.DictReader(f))
    seen = {r["label"] for r in done}

    def save(rows: list[dict]) -> None:
        done.extend(rows)
        keys = list(dict.fromkeys(k for r in done for k in r))
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=keys)
            writer.writeheader()
            writer.writerows(done)

    baselines = "[curvature,random,fps]" if args.classifier else "[curvature,random]"
    if "baselines" not in seen:
        save([{"label": "baselines", **r} for r in quality("baselines", None, out, args,
                                                            baselines)])
    for item in args.reference:
        label, _, path = item.partition("=")
        if label not in seen:
            save([{"label": label, **r} for r in quality(label, Path(path), out, args, "[]")])
    while True:
        for ckpt in sorted((run / "checkpoints").glob("epoch*.ckpt")):
            epoch = int(re.findall(r"\d+", ckpt.stem)[0]) + 1
            label = f"epoch{epoch:03d}"
            if label in seen:
                continue
            scored = out / "checkpoints" / f"{label}.ckpt"
            stamp_scoring(ckpt, scored, args.scoring)
            rows = quality(label, scored, out, args, "[]")
            nmi = epoch_nmi(run).get(epoch)
            save([{"label": label, "epoch": epoch, "shape_epochs": epoch * args.shapes,
                   "bank_nmi": nmi, "scoring": args.scoring, **r} for r in rows])
            seen.add(label)
            scored.unlink()
        if not args.watch or (run / "metrics.json").exists():
            break
        time.sleep(60)
    print(f"rows: {args.csv}")


if __name__ == "__main__":
    main()
