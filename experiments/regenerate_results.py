"""Regenerate every table and figure of docs/RESULTS.md from scratch (issue 9).

    python experiments/regenerate_results.py --list            # the steps and their commands
    python experiments/regenerate_results.py                   # run every unfinished step
    python experiments/regenerate_results.py --only ablations downsample
    python experiments/regenerate_results.py --dry-run         # print, run nothing

Each step is a list of shell commands run from the repository root, in order; a step whose
``done`` file exists is skipped (``--force`` reruns it), so an interrupted regeneration
resumes where it stopped. Trainings write under ``outputs/`` (fixed run folders, so the
evaluation steps find them); the evaluation steps copy their raw tables into
``docs/results/``. On the 2-core CPU the whole list takes about 6 hours (the ModelNet10
trainings dominate: ~15-45 min each); every step is one process and uses both cores, so run
nothing else beside it when the wall times matter.
"""

from __future__ import annotations

import argparse
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = "python"  # the environment the project is installed in

# ModelNet10 budget shared by the full pipeline and every ablation / backbone row.
# scoring.rule=network: the published ModelNet10 tables score the network's read-out (the
# session-6 default, the geometric contrast, would be stored in the checkpoints otherwise)
MN10 = ("preset=modelnet10 data.max_shapes=1000 trainer.max_epochs=7 "
        "trainer.enable_progress_bar=false callbacks.render.every_n_epochs=0 scoring.rule=network")
# the setting the synthetic-airplane tables of docs/RESULTS.md (experiments 3, 4, 6) were
# measured in, before session 6 (unit-sphere frame, 30 epochs, the network's d); the current
# default's figures: `python experiments/core_acceptance.py` without it
SESSION5_SYNTHETIC = "data.frame=unit_sphere trainer.max_epochs=30 scoring.rule=network"
MN10_RUNS = {  # run name -> overrides; outputs/mn10/<name>
    "full": "",
    "wo_atten": "experiment=wo_atten",
    "wo_cont": "experiment=wo_cont",
    "center_cont": "experiment=center_cont",
    "hier_b": "experiment=hier_b",
    "weak_sup": "experiment=weak_sup",
    "pointnet": "backbone=pointnet",
    "pointnet2": "backbone=pointnet2",
}
CLASSIFIER = "outputs/classifier/modelnet10/checkpoints/last.ckpt"
EFFECT_OF_C = (2, 5, 10, 20)
AIRPLANE_BACKBONES = ("pointnet", "pointnet2", "pointnet2_local", "pointcnn")


def ckpt(name: str) -> str:
    return f"outputs/mn10/{name}/checkpoints/last.ckpt"


@dataclass
class Step:
    """``commands``: shell lines, or ``(line, file)`` pairs skipped when ``file`` exists (one
    training of several); ``done``: a file the step writes last."""

    name: str
    what: str
    commands: list[str | tuple[str, str]]
    done: str
    needs: list[str] = field(default_factory=list)


def steps() -> list[Step]:
    """Every step, in dependency order."""
    train = f"{PY} train.py"
    evaluate = f"{PY} evaluate.py"
    distinct_rows = ",".join(f"{n}:{ckpt(n)}" for n in MN10_RUNS if n != "weak_sup")
    return [
        Step("classifier", "reference PointNet classifier for the downsampling test (39 min)",
             [f"{train} experiment=classifier data=modelnet10 trainer.enable_progress_bar=false "
              "hydra.run.dir=outputs/classifier/modelnet10"],
             "outputs/classifier/modelnet10/metrics.json"),
        Step("ablations", "ModelNet10: full pipeline, the five ablations, two more backbones "
             "(Table 1 rows, item 6)",
             [(f"{train} {MN10} {over} hydra.run.dir=outputs/mn10/{name}".replace("  ", " "),
               f"outputs/mn10/{name}/metrics.json") for name, over in MN10_RUNS.items()],
             "outputs/mn10/pointnet2/metrics.json"),
        Step("downsample", "Table 1: baselines + one row per unsupervised checkpoint + weak-sup",
             [f"{evaluate} task=downsample classifier.ckpt={CLASSIFIER} "
              f"'task.checkpoints={{{distinct_rows},weak_sup:{ckpt('weak_sup')}}}' "
              "hydra.run.dir=outputs/evaluate/downsample_ablations",
              "cp outputs/evaluate/downsample_ablations/downsample.csv "
              "docs/results/downsample_modelnet10.csv"]
             + [f"{evaluate} task=downsample classifier.ckpt={CLASSIFIER} importance=distinct_fps "
                f"importance.ckpt={ckpt('full')} importance.strength={s} "
                f"importance.name=distinct_fps_s{s} "
                f"hydra.run.dir=outputs/evaluate/downsample_distinct_fps_s{s}" for s in (1, 3)],
             "outputs/evaluate/downsample_ablations/metrics.json", ["classifier", "ablations"]),
        Step("fne_fpe", "FNE / FPE vs r: unsupervised (tested) vs weakly supervised (reference)",
             [f"{evaluate} task=fne_fpe task.tested={ckpt('full')} "
              f"task.reference={ckpt('weak_sup')} task.num_shapes=400 "
              "hydra.run.dir=outputs/evaluate/fne_fpe_unsup_vs_weak",
              "cp outputs/evaluate/fne_fpe_unsup_vs_weak/fne_fpe.csv "
              "docs/results/fne_fpe_modelnet10.csv",
              "cp outputs/evaluate/fne_fpe_unsup_vs_weak/fne_fpe.png "
              "docs/figures/fne_fpe_modelnet10.png"],
             "outputs/evaluate/fne_fpe_unsup_vs_weak/metrics.json", ["ablations"]),
        Step("clusters", "clustering algorithms on one ModelNet10 embedding (item 5)",
             [f"{PY} experiments/clustering_modelnet10.py --checkpoint {ckpt('full')} "
              "--max-shapes 1000 --out docs/results/clustering_modelnet10.json"],
             "docs/results/clustering_modelnet10.json", ["ablations"]),
        Step("airplanes", "intra-class airplanes (item 3): the three synthetic pairs, seed 0",
             [f"{PY} experiments/core_acceptance.py --seeds 0 --extra {SESSION5_SYNTHETIC}",
              "cp outputs/acceptance/summary.csv docs/results/core_acceptance_summary.csv",
              f"{PY} experiments/airplane_figures.py "
              "--checkpoint outputs/acceptance/airplanes_s0/checkpoints/last.ckpt "
              "--out docs/figures/airplanes_default.png",
              f"{PY} experiments/airplane_figures.py --family airplanes_two "
              "--checkpoint outputs/acceptance/airplanes_two_s0/checkpoints/last.ckpt "
              "--out docs/figures/airplanes_two.png"],
             "docs/figures/airplanes_two.png"),
        Step("effect_of_c", "effect of C (item 4) on the default airplanes",
             [(f"{train} num_clusters={c} trainer.enable_progress_bar=false "
               f"callbacks.render.every_n_epochs=0 {SESSION5_SYNTHETIC} "
               f"hydra.run.dir=outputs/effect_of_c/c{c}",
               f"outputs/effect_of_c/c{c}/metrics.json") for c in EFFECT_OF_C]
             + [f"{PY} experiments/airplane_figures.py --checkpoint "
                + " ".join(f"outputs/effect_of_c/c{c}/checkpoints/last.ckpt" for c in EFFECT_OF_C)
                + " --labels " + " ".join(f"C={c}" for c in EFFECT_OF_C)
                + " --out docs/figures/effect_of_c.png",
                f"{PY} experiments/collect_metrics.py outputs/effect_of_c/c* "
                "--out docs/results/effect_of_c.csv"],
             "docs/results/effect_of_c.csv"),
        Step("backbones", "backbones on the default airplanes (item 6)",
             [(f"{train} backbone={b} trainer.enable_progress_bar=false callbacks.render.every_n_epochs=0 "
               f"{SESSION5_SYNTHETIC} hydra.run.dir=outputs/backbones_airplanes/{b}",
               f"outputs/backbones_airplanes/{b}/metrics.json") for b in AIRPLANE_BACKBONES]
             + [f"{PY} experiments/collect_metrics.py "
                + " ".join(f"outputs/backbones_airplanes/{b}" for b in AIRPLANE_BACKBONES)
                + " --out docs/results/backbones_airplanes.csv",
                f"{evaluate} task=gt 'task.checkpoints={{"
                + ",".join(f"{b}:{{ckpt:outputs/backbones_airplanes/{b}/checkpoints/last.ckpt,"
                           "passes:8,smooth_k:16}" for b in AIRPLANE_BACKBONES)
                + "}' task.collection.frame=unit_sphere hydra.run.dir=outputs/evaluate/gt_backbones",
                "cp outputs/evaluate/gt_backbones/gt.md docs/results/gt_backbones_airplanes.md"],
             "docs/results/gt_backbones_airplanes.md"),
        Step("gallery", "gallery of the 150 real meshes (item 7) with the shipped model",
             [f"{PY} experiments/gallery.py --samplings 4"], "docs/gallery.md"),
        Step("type_benchmark", "does a folder have types? the type benchmark's first clusters "
             "and the default on every folder, seeds 0-2, C = 2, 4, 8 (about 6 min a run)",
             [f"{PY} experiments/type_benchmark.py --descriptors "
              "--csv docs/results/type_benchmark_descriptors.csv",
              f"{PY} experiments/type_benchmark.py --seeds 0 1 2 --label default "
              "--csv docs/results/type_benchmark.csv",
              f"{PY} experiments/type_benchmark.py --folders air_two_vs_no_engines --seeds 0 "
              "--clusters 4 --label c4 --csv docs/results/type_benchmark.csv",
              f"{PY} experiments/type_benchmark.py --folders air_two_vs_no_engines "
              "one_four_engine_planes --seeds 0 --clusters 8 --label c8 "
              "--csv docs/results/type_benchmark.csv",
              f"{PY} experiments/type_benchmark.py --summary docs/results/type_benchmark.csv"],
             "docs/results/type_benchmark.csv"),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="print the steps and their commands")
    ap.add_argument("--only", nargs="+", metavar="STEP", help="run these steps only")
    ap.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    ap.add_argument("--force", action="store_true", help="rerun finished steps")
    args = ap.parse_args()
    todo = steps()
    names = [s.name for s in todo]
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            raise SystemExit(f"--only: unknown step(s) {unknown}; steps are {names}")
        todo = [s for s in todo if s.name in args.only]
    for step in todo:
        finished = (ROOT / step.done).exists()
        if args.list or args.dry_run:
            state = "done" if finished else "todo"
            print(f"## {step.name} [{state}]: {step.what}"
                  + (f" (needs {', '.join(step.needs)})" if step.needs else ""))
            print("\n".join(f"  {c if isinstance(c, str) else c[0]}" for c in step.commands))
            continue
        if finished and not args.force:
            print(f"skip {step.name}: {step.done} exists", flush=True)
            continue
        missing = [n for n in step.needs
                   if not (ROOT / next(s.done for s in steps() if s.name == n)).exists()]
        if missing:
            raise SystemExit(f"step {step.name} needs {missing} first")
        t0 = time.time()
        for cmd in step.commands:
            if not isinstance(cmd, str):
                cmd, output = cmd
                if (ROOT / output).exists() and not args.force:
                    print(f"skip: {output} exists", flush=True)
                    continue
            print(f"$ {cmd}", flush=True)
            if subprocess.run(cmd, shell=True, cwd=ROOT).returncode != 0:
                raise SystemExit(f"step {step.name} failed at: {cmd}")
        print(f"{step.name}: {time.time() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
