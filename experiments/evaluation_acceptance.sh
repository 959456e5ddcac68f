#!/bin/bash
# Acceptance runs of the evaluation suite (issue 5) on a shared 2-core CPU. Every step is one
# command under the shared lock (< 10 min); re-running the script skips finished steps.
#   bash experiments/evaluation_acceptance.sh [distinct_modelnet10_ckpt]
# 1. default airplanes checkpoint (python train.py) + task=gt; task=clusters of the ModelNet10
#    checkpoint (and the full test suite in the rest of that command when RUN_TESTS=1);
# 2. reference classifier in locked chunks of < 10 min (resumed from last.ckpt), then
#    task=downsample on ModelNet10 test (classifier baselines + the distinct checkpoint).
set -u
cd "$(dirname "$0")/.."
export PYTHONPATH=$PWD/src
LOCK=/tmp/distinct-cpu.lock
DISTINCT=${1:-/work/main/outputs/modelnet10_c10/checkpoints/last.ckpt}
CHUNKS=${CLASSIFIER_CHUNKS:-5}   # locked training commands at most (12 epochs: about 3)
CLS=outputs/classifier/modelnet10
AIR=outputs/train/airplanes_default
OUT=outputs/evaluate
stamp() { echo "[$(date +%H:%M:%S)] $*"; }

if [ ! -f $OUT/gt_airplanes/metrics.json ] || [ ! -f $OUT/clusters_modelnet10/metrics.json ]; then
  stamp "default airplanes + gt; clusters"
  flock $LOCK bash -c "
    t0=\$(date +%s); echo \"lock at \$(date +%H:%M:%S)\"
    [ -f $AIR/checkpoints/last.ckpt ] || python train.py trainer.enable_progress_bar=false \
      hydra.run.dir=$AIR > $OUT/airplanes_train.log 2>&1
    echo \"default airplanes training: \$(( \$(date +%s) - t0 )) s\"
    [ -f $OUT/gt_airplanes/metrics.json ] || python evaluate.py task=gt \
      task.checkpoints={distinct:$AIR/checkpoints/last.ckpt} 'task.providers=[curvature,random]' \
      hydra.run.dir=$OUT/gt_airplanes
    [ -f $DISTINCT ] && timeout \$(( 590 - \$(date +%s) + t0 )) python evaluate.py \
      task=clusters task.ckpt=$DISTINCT hydra.run.dir=$OUT/clusters_modelnet10
    echo \"gt + clusters: \$(( \$(date +%s) - t0 )) s in all\"
    [ -n \"\${RUN_TESTS:-}\" ] && timeout \$(( 595 - \$(date +%s) + t0 )) python -m pytest -q \
      -p no:warnings > $OUT/pytest.log 2>&1; echo \"pytest rc=\$?: \$(( \$(date +%s) - t0 ))s\"
  "
fi

for chunk in $(seq 1 "$CHUNKS"); do   # the reference classifier, resumed chunk by chunk
  [ -f $CLS/metrics.json ] && break
  resume=""; [ -f $CLS/checkpoints/last.ckpt ] && resume="ckpt_path=$CLS/checkpoints/last.ckpt"
  stamp "classifier chunk $chunk $resume"
  flock $LOCK timeout 575 python train.py experiment=classifier data=modelnet10 \
    trainer.enable_progress_bar=false hydra.run.dir=$CLS $resume
  stamp "chunk $chunk rc=$?"
done
grep -h "epoch .*/" $CLS/train.log | tail -1

if [ ! -f $OUT/downsample_modelnet10/metrics.json ]; then
  distinct_row=""; [ -f "$DISTINCT" ] && distinct_row="task.checkpoints={distinct_c10:$DISTINCT}"
  stamp "downsample $distinct_row"
  flock $LOCK timeout 590 python evaluate.py task=downsample \
    classifier.ckpt=$CLS/checkpoints/last.ckpt $distinct_row hydra.run.dir=$OUT/downsample_modelnet10
  stamp "downsample rc=$?"
fi

stamp "done"
