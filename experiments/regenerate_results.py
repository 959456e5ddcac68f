"""Regenerate every table and figure of docs/RESULTS.md from scratch (issue 9).

    python experiments/regenerate_results.py --list            # the steps and their commands
    python experiments/regenerate_results.py                   # run every unfinished step
    python experiments/regenerate_results.py --only ablations downsample
    python experiments/regenerate_results.py --dry-run         # print, run nothing

Each step is a list of shell commands run from the repository root, in order; a step whose
``done`` file (the csv or figure it writes last) exists is skipped (``--force`` reruns it), so
an interrupted regeneration resumes where it stopped; within a step, a ``(command, file)``
pair is skipped when its file exists. Trainings write under ``outputs/`` (fixed run folders,
so the evaluation steps find them; the folder benchmarks and the real airplanes keep their
scripts' run folders under ``~/.cache/distinct-runs``); the evaluation steps copy their raw
tables into ``docs/results/``. Every RESULTS section names its step (or says which csv of
another step it summarises). On the 2-core CPU the whole list takes about a day (the
learning-curve run, the folder benchmarks and the ModelNet10 trainings dominate); every step
is one process and uses both cores, so run nothing else beside it when the wall times matter.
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
# scoring.rule=network: the published ModelNet10 tables score the network's read-out
MN10 = ("preset=modelnet10 data.max_shapes=1000 trainer.max_epochs=7 "
        "trainer.enable_progress_bar=false callbacks.render.every_n_epochs=0 scoring.rule=network")
# the setting the synthetic-airplane tables of docs/RESULTS.md (sections 3, 4, 6) are
# measured in (unit-sphere frame, 30 epochs, the network's d); the default's figures:
# `python experiments/core_acceptance.py` without it
UNIT_SPHERE_SYNTHETIC = "data.frame=unit_sphere trainer.max_epochs=30 scoring.rule=network"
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
# the learning curve's run (all 3,928 shapes, every epoch kept); the shipped model is its
# epoch 11 (checkpoints/epoch010.ckpt: Lightning counts epochs from 0)
LC = "outputs/learning_curve/lc"
SHIPPED = "pretrained/modelnet10_pointcnn_c10.ckpt"
# the synthetic airplanes' PointCNN in the unit-sphere setting (the views application's $AIR)
AIR = "outputs/backbones_airplanes/pointcnn/checkpoints/last.ckpt"
# the learning curve at epoch 14: views and neighbours do not set the seed-stability ceiling
VIEWS_EPOCH14 = {"base": "", "p16": "passes:16", "k32": "smooth_k:32", "k128": "smooth_k:128",
                 "p16_k128": "passes:16,smooth_k:128"}
# "Your own collection": the four folders and their seeds (label final15: first clusters
# from occupancy grids held until the bank reproduces them, and the proportions kept: neither is
# the default now)
OWN_SEEDS = {"airplanes tails synthetic_mix": "0 1 2", "airplanes_two": "0 1 2 4 5"}
OWN = ("--root outputs/own_collection --label final15 "
       "--overrides callbacks.recluster.init_bank=descriptor data.scale_axes=false")
# "Does a folder have types?" as its tables: (label, folders, extra arguments[, seeds]; seed 0
# unless given)
SCALED = "data.scale_axes=true"  # every shape scaled per axis to its extent
RANDOM_BANK = "callbacks.recluster.init_bank=random"  # the rows measured before aligned parts
GLOBAL_ALIGNMENT = "first_clusters=aligned_parts_global"  # the default before regional shifts
CORE = "first_clusters=aligned_parts_core"  # held first clusters without their uncertain shapes
CORE_KEPT = (f"{CORE} callbacks.recluster.release_silhouette=null "
             "callbacks.recluster.guard_hand_over=0.1")  # and never released, guarded
TYPE_RUNS = [
    ("default", "--split choose", ""),
    ("default", "--split heldout", ""),
    ("default", "--split heldout", "", "1"),
    ("default", "--split fresh", ""),
    ("guarded", "--folders block_knob_place table_leg_inset",
     "--overrides first_clusters=aligned_parts_guarded"),
    ("release", "--split choose", f"--overrides {GLOBAL_ALIGNMENT}"),
    ("release", "--split heldout", f"--overrides {GLOBAL_ALIGNMENT}"),
    ("release", "--split heldout", f"--overrides {GLOBAL_ALIGNMENT}", "1"),
    ("random_bank", "--split choose", f"--overrides {RANDOM_BANK}"),
    ("random_bank", "--split heldout", f"--overrides {RANDOM_BANK}"),
    ("scale_axes", "--split choose", f"--overrides {SCALED} {RANDOM_BANK}"),
    ("scale_axes", "--split heldout", f"--overrides {SCALED} {RANDOM_BANK}"),
    ("default", "--folders chair_arms", "", "2"),
    ("core", "--split choose", f"--overrides {CORE}"),
    ("core", "--split heldout", f"--overrides {CORE}"),
    ("core", "--split heldout", f"--overrides {CORE}", "1"),
    ("core", "--split fresh", f"--overrides {CORE}"),
    ("core_kept", "--folders air_engine_span air_wing_vs_rear_engines", f"--overrides {CORE_KEPT}"),
    ("core_kept", "--folders air_four_vs_two_engines air_wing_vs_rear_engines air_low_vs_t_tail",
     f"--overrides {CORE_KEPT}", "1"),
    # C > types: with the default, and with the global alignment (whose 4 first clusters of
    # block_handle are trusted)
    ("c4_default", "--folders air_two_vs_no_engines block_handle", "--clusters 4"),
    ("c8_default", "--folders air_two_vs_no_engines one_four_engine_planes", "--clusters 8"),
    ("release_c4", "--folders block_handle", f"--clusters 4 --overrides {GLOBAL_ALIGNMENT}"),
    ("e80", "--folders block_knob_and_handle lamp_bulb",
     f"--overrides trainer.max_epochs=80 {RANDOM_BANK}"),
    ("old_default", "--folders air_two_vs_no_engines",
     "--overrides first_clusters=occupancy callbacks.recluster.init_bank=descriptor"),
]
TYPE_CSV = "outputs/type_benchmark/type_benchmark.csv"
SHAPENET_RUNS = str(Path.home() / ".cache/distinct-runs/shapenet/runs")  # shapenet_airplanes.py's --runs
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
    epoch14 = f"{LC}/checkpoints/epoch013.ckpt"
    views14 = ",".join(f"{k}:{{ckpt:{epoch14}{',' + v if v else ''}}}"
                       for k, v in VIEWS_EPOCH14.items())
    learning_curve = (f"{PY} experiments/learning_curve.py --run {LC} --classifier {CLASSIFIER} "
                      "--num-shapes 100")
    return [
        Step("classifier", "Models: reference PointNet classifier for the downsampling test, "
             "the learning curve and section 8 (39 min)",
             [f"{train} experiment=classifier data=modelnet10 trainer.enable_progress_bar=false "
              "hydra.run.dir=outputs/classifier/modelnet10"],
             "outputs/classifier/modelnet10/metrics.json"),
        Step("ablations", "Models: ModelNet10 full pipeline, the five ablations, two more "
             "backbones (Table 1 rows, item 6); the full pipeline's clusters (task=clusters)",
             [(f"{train} {MN10} {over} hydra.run.dir=outputs/mn10/{name}".replace("  ", " "),
               f"outputs/mn10/{name}/metrics.json") for name, over in MN10_RUNS.items()]
             + [f"{evaluate} task=clusters task.ckpt={ckpt('full')} "
                "task.collection.max_shapes=1000 hydra.run.dir=outputs/evaluate/clusters_full"],
             "outputs/evaluate/clusters_full/metrics.json"),
        Step("downsample", "1. Table 1: baselines + one row per unsupervised checkpoint + "
             "weak-sup",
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
        Step("fne_fpe", "2. FNE / FPE vs r: unsupervised (tested) vs weakly supervised "
             "(reference)",
             [f"{evaluate} task=fne_fpe task.tested={ckpt('full')} "
              f"task.reference={ckpt('weak_sup')} task.num_shapes=400 "
              "hydra.run.dir=outputs/evaluate/fne_fpe_unsup_vs_weak",
              "cp outputs/evaluate/fne_fpe_unsup_vs_weak/fne_fpe.csv "
              "docs/results/fne_fpe_modelnet10.csv",
              "cp outputs/evaluate/fne_fpe_unsup_vs_weak/fne_fpe.png "
              "docs/figures/fne_fpe_modelnet10.png"],
             "outputs/evaluate/fne_fpe_unsup_vs_weak/metrics.json", ["ablations"]),
        Step("clusters", "5. clustering algorithms on one ModelNet10 embedding (item 5)",
             [f"{PY} experiments/clustering_modelnet10.py --checkpoint {ckpt('full')} "
              "--max-shapes 1000 --out docs/results/clustering_modelnet10.json"],
             "docs/results/clustering_modelnet10.json", ["ablations"]),
        Step("airplanes", "3. intra-class airplanes in the unit-sphere frame, 30 epochs, the "
             "network's d (item 3): the three synthetic pairs, seed 0",
             [f"{PY} experiments/core_acceptance.py --seeds 0 --extra {UNIT_SPHERE_SYNTHETIC}",
              "cp outputs/acceptance/summary.csv docs/results/core_acceptance_summary.csv",
              f"{PY} experiments/airplane_figures.py --frame unit_sphere "
              "--checkpoint outputs/acceptance/airplanes_s0/checkpoints/last.ckpt "
              "--out docs/figures/airplanes_default.png",
              f"{PY} experiments/airplane_figures.py --family airplanes_two --frame unit_sphere "
              "--checkpoint outputs/acceptance/airplanes_two_s0/checkpoints/last.ckpt "
              "--out docs/figures/airplanes_two.png"],
             "docs/figures/airplanes_two.png"),
        # after `airplanes`: core_acceptance.py trains into the same outputs/acceptance folders
        Step("default_airplanes", "3. intra-class airplanes and the default run, today's "
             "defaults: pointnet2_local on airplanes_two, separate_passes, seeds 0-2, the "
             "network-free baseline, the pictures",
             [(f"{PY} experiments/core_acceptance.py --pairs airplanes_two "
               "--extra backbone=pointnet2_local", "outputs/acceptance/summary_pointnet2_local.csv"),
              ("cp outputs/acceptance/summary.csv outputs/acceptance/summary_pointnet2_local.csv",
               "outputs/acceptance/summary_pointnet2_local.csv"),
              (f"{PY} experiments/core_acceptance.py --pairs airplanes --seeds 0 1 2 "
               "--extra separate_passes=true", "outputs/acceptance/summary_separate_passes.csv"),
              ("cp outputs/acceptance/summary.csv outputs/acceptance/summary_separate_passes.csv",
               "outputs/acceptance/summary_separate_passes.csv"),
              f"{PY} experiments/core_acceptance.py --seeds 0 1 2",
              "cp outputs/acceptance/summary.csv docs/results/core_acceptance_session6.csv",
              f"{PY} experiments/network_free_baseline.py "
              "> outputs/acceptance/network_free_baseline.jsonl",
              f"{PY} experiments/airplane_figures.py "
              "--checkpoint outputs/acceptance/airplanes_s0/checkpoints/last.ckpt "
              "--out docs/figures/airplanes_session6.png",
              f"{PY} experiments/airplane_figures.py --family tails "
              "--checkpoint outputs/acceptance/tails_s0/checkpoints/last.ckpt "
              "--out docs/figures/tails_session6.png"],
             "docs/figures/tails_session6.png"),
        Step("effect_of_c", "4. effect of C (item 4) on the airplanes, unit-sphere setting",
             [(f"{train} num_clusters={c} trainer.enable_progress_bar=false "
               f"callbacks.render.every_n_epochs=0 {UNIT_SPHERE_SYNTHETIC} "
               f"hydra.run.dir=outputs/effect_of_c/c{c}",
               f"outputs/effect_of_c/c{c}/metrics.json") for c in EFFECT_OF_C]
             + [f"{PY} experiments/airplane_figures.py --frame unit_sphere --checkpoint "
                + " ".join(f"outputs/effect_of_c/c{c}/checkpoints/last.ckpt" for c in EFFECT_OF_C)
                + " --labels " + " ".join(f"C={c}" for c in EFFECT_OF_C)
                + " --out docs/figures/effect_of_c.png",
                f"{PY} experiments/collect_metrics.py outputs/effect_of_c/c* "
                "--out docs/results/effect_of_c.csv"],
             "docs/results/effect_of_c.csv"),
        Step("backbones", "6. backbones on the airplanes (item 6), unit-sphere setting",
             [(f"{train} backbone={b} trainer.enable_progress_bar=false callbacks.render.every_n_epochs=0 "
               f"{UNIT_SPHERE_SYNTHETIC} hydra.run.dir=outputs/backbones_airplanes/{b}",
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
        Step("learning_curve", "Learning curve on ModelNet10: one all-shapes run keeping every "
             "epoch, each epoch's quality row and Table 1 (network_contrast; the paper's "
             "read-out), the earlier and a 4-epoch weakly supervised model beside; epoch 14 "
             "with more views and neighbours",
             [(f"{train} preset=modelnet10 callbacks.checkpoint.keep_all=true "
               f"trainer.enable_progress_bar=false hydra.run.dir={LC}", f"{LC}/metrics.json"),
              (f"{train} experiment=weak_sup preset=modelnet10 trainer.max_epochs=4 "
               "trainer.enable_progress_bar=false hydra.run.dir=outputs/learning_curve/weak_sup_4ep",
               "outputs/learning_curve/weak_sup_4ep/metrics.json"),
              f"{learning_curve} --scoring network_contrast "
              "--csv outputs/learning_curve/learning_curve_modelnet10.csv "
              f"--reference earlier={ckpt('full')} "
              "weak_sup_4ep=outputs/learning_curve/weak_sup_4ep/checkpoints/last.ckpt "
              "--out outputs/learning_curve/network_contrast",
              f"{learning_curve} --scoring paper "
              "--csv outputs/learning_curve/learning_curve_modelnet10_paper.csv "
              "--out outputs/learning_curve/paper",
              (f"{evaluate} task=quality 'task.providers=[]' 'task.checkpoints={{{views14}}}' "
               "hydra.run.dir=outputs/evaluate/quality_epoch014_views",
               "outputs/evaluate/quality_epoch014_views/metrics.json"),
              "cp outputs/learning_curve/learning_curve_modelnet10.csv "
              "docs/results/learning_curve_modelnet10.csv",
              "cp outputs/learning_curve/learning_curve_modelnet10_paper.csv "
              "docs/results/learning_curve_modelnet10_paper.csv"],
             "docs/results/learning_curve_modelnet10_paper.csv", ["classifier", "ablations"]),
        Step("shipped_model", "8. shipped model: epoch 11 of the learning curve's run exported "
             f"to {SHIPPED} with the network_contrast read-out; Table 1 beside the earlier model",
             [f"{PY} experiments/export_pretrained.py --run {LC} "
              f"--checkpoint {LC}/checkpoints/epoch010.ckpt --name modelnet10_pointcnn_c10 "
              "--command 'python train.py preset=modelnet10 callbacks.checkpoint.keep_all=true' "
              "--note 'Epoch 11 of the learning-curve run (docs/RESULTS.md, section 8).'",
              f"{PY} experiments/set_scoring.py {SHIPPED} network_contrast",
              f"{evaluate} task=downsample classifier.ckpt={CLASSIFIER} "
              "'task.providers=[random,curvature,fps]' "
              f"'task.checkpoints={{earlier:{ckpt('full')},epoch011:{SHIPPED}}}' "
              "hydra.run.dir=outputs/evaluate/downsample_shipped"],
             "outputs/evaluate/downsample_shipped/metrics.json", ["learning_curve"]),
        Step("gallery", "7. gallery of the 150 real meshes (item 7) with the shipped model",
             [f"{PY} experiments/gallery.py --samplings 4"], "docs/gallery.md"),
        Step("viewer_screenshot", "README: the 3-D viewer in headless Chromium (Debian package "
             "chromium), the shipped model",
             [f"{PY} experiments/gallery_screenshot.py --out docs/figures/viewer.png"],
             "docs/figures/viewer.png"),
        Step("real_shapes", "d on real shapes: read-out variants on the earlier model (test "
             "clouds, test meshes); the paper's pass beside the shipped model's",
             [(f"{PY} experiments/d_quality_causes.py --checkpoint {ckpt('full')} --shapes 100 "
               "--csv docs/results/d_quality_causes.csv", "docs/results/d_quality_causes.csv"),
              (f"{PY} experiments/d_quality_causes.py --checkpoint {ckpt('full')} --meshes 30 "
               "--mesh-csv docs/results/d_quality_meshes.csv", "docs/results/d_quality_meshes.csv"),
              f"{PY} experiments/d_real_sheet.py --out docs/figures/d_real_sheet.png"],
             "docs/figures/d_real_sheet.png", ["ablations"]),
        Step("applications", "Applications on the earlier model: retrieval, adaptive sampling "
             "(the reference classifier), best views of the synthetic scene ($AIR: the "
             "unit-sphere PointCNN airplanes)",
             [(f"{PY} experiments/retrieval_modelnet10.py --checkpoint {ckpt('full')} "
               "--out docs/results/retrieval_modelnet10.json",
               "docs/results/retrieval_modelnet10.json"),
              (f"{PY} experiments/sampling_accuracy.py --checkpoint {ckpt('full')} "
               f"--classifier-ckpt {CLASSIFIER} --max-shapes 300 "
               "--out docs/results/sampling_accuracy.json", "docs/results/sampling_accuracy.json"),
              f"{PY} experiments/views_synthetic.py --checkpoint {AIR} "
              "--out docs/results/views_synthetic.json"],
             "docs/results/views_synthetic.json", ["classifier", "ablations", "backbones"]),
        Step("own_collection", "Your own collection: the four folders (label final15: first "
             "clusters held, not the default); mean vs contrast read-out on the shipped model",
             [(f"{PY} experiments/own_collection.py --families {fams} --seeds {seeds} {OWN} "
               f"--csv outputs/own_collection/final15.csv{' --append' if k else ''}",
               f"outputs/own_collection/runs/final15_{fams.split()[-1]}_s{seeds.split()[-1]}"
               "/metrics.json") for k, (fams, seeds) in enumerate(OWN_SEEDS.items())]
             + [f"{PY} experiments/d_quality_causes.py --shapes 100 --only "
                "'mean passes=8 smooth_k=64' 'CAM soft (T=0.07) passes=8 smooth_k=64' "
                "--csv outputs/own_collection/d_quality_mean_vs_contrast.csv"],
             "outputs/own_collection/d_quality_mean_vs_contrast.csv"),
        Step("type_benchmark", "Does a folder have types? the benchmark's figure, first "
             "clusters against the null, the default and the other labels of its tables "
             "(seed 0; the default, the former default and the held core also seed 1; C = 2, 4, 8; "
             "about 10 min a run)",
             [f"{PY} experiments/type_benchmark.py --figure docs/figures/type_benchmark.png",
              f"{PY} experiments/type_benchmark.py --descriptors "
              "--csv docs/results/type_benchmark_first_clusters.csv"]
             + [f"{PY} experiments/type_benchmark.py {run[1]} --seeds {run[3] if len(run) > 3 else 0} "
                f"--label {run[0]} {run[2]} --csv {TYPE_CSV}".replace("  ", " ")
                for run in TYPE_RUNS]
             + [f"{PY} experiments/type_benchmark.py --rebank 1 2 4 8 --labels random_bank "
                "--csv docs/results/type_benchmark_rebank.csv",
                f"{PY} experiments/type_benchmark.py --summary {TYPE_CSV} --fill default random_bank",
                f"{PY} experiments/type_benchmark.py --summary {TYPE_CSV} "
                "--fill core default random_bank",
                f"cp {TYPE_CSV} docs/results/type_benchmark.csv"],
             "docs/results/type_benchmark.csv"),
        Step("shapenet_airplanes", "Real airplanes: ShapeNetPart four- vs two-engine planes, "
             "the default on seeds 0-2 and held-out seed 3, seed 3's first start continued, "
             "PointCNN, the starts' agreement (with a fresh start from seed 1003), the figure",
             [f"{PY} experiments/shapenet_airplanes.py --label default --seeds 0 1 2 3",
              f"{PY} train.py preset=shapenet_airplanes seed=3 "
              f"ckpt_path={SHAPENET_RUNS}/default_s3/checkpoints/attempt0.ckpt "
              f"hydra.run.dir={SHAPENET_RUNS}/first_start_s3 trainer.enable_progress_bar=false",
              f"{PY} experiments/shapenet_airplanes.py --label first_start --seeds 3",
              f"{PY} experiments/shapenet_airplanes.py --label pointcnn --seeds 0 --overrides "
              "backbone=pointcnn",
              # 1003*: a fresh start from seed 1003 (its stopped first attempt)
              f"{PY} train.py preset=shapenet_airplanes seed=1003 "
              f"hydra.run.dir={SHAPENET_RUNS}/fresh_s1003 trainer.enable_progress_bar=false",
              f"{PY} experiments/shapenet_airplanes.py --agreement "
              + " ".join(f"{SHAPENET_RUNS}/{run}" for run in ("default_s2", "default_s3",
                                                             "fresh_s1003", "pointcnn_s0")),
              f"{PY} experiments/shapenet_airplanes.py --figure "
              f"{SHAPENET_RUNS}/default_s0/checkpoints/last.ckpt"],
             "docs/results/shapenet_airplanes.csv"),
        Step("core_findings", "docs/core-findings.md: training-free first-cluster descriptors "
             "on the four folders; where d goes, per part, on the own-collection runs",
             [f"{PY} experiments/first_cluster_descriptors.py --root outputs/own_collection "
              "--csv docs/results/first_cluster_descriptors.csv"]
             + [f"{PY} experiments/d_by_part.py {family} outputs/own_collection/runs/"
                f"final15_{family}_s0/checkpoints/last.ckpt --reduce mean --features "
                f"--json docs/results/d_by_part_{family}_final15_s0.json"
                for family in ("airplanes", "tails")]
             + [f"{PY} experiments/d_by_part.py airplanes outputs/own_collection/runs/"
                "final15_airplanes_s0/checkpoints/last.ckpt --reduce mean --probes "
                "--json docs/results/d_by_part_airplanes_final15_probes_s0.json"],
             "docs/results/d_by_part_airplanes_final15_probes_s0.json", ["own_collection"]),
        Step("readme_commands", "docs/readme_commands.md: every README command at its default "
             "size, wall time and peak RSS (long trainings stopped after 10 min, projected)",
             [f"{PY} experiments/readme_commands.py --all --time-limit 600 --predict-limit 600 "
              "--label \"today's defaults\""],
             "docs/readme_commands.md"),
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
