#!/bin/bash
# Acceptance runs of the evaluation suite (issue 5) on a shared 2-core CPU: every step runs
# under the shared lock in chunks < 10 min; re-running the script skips finished steps.
#   bash experiments/evaluation_acceptance.sh [distinct_ckpt]
# Steps: reference classifier (resumed chunk by chunk), default airplanes checkpoint + task=gt,
# task=downsample on ModelNet10 test, task=clusters of the ModelNet10 checkpoint.
set -u
cd "$(dirname "$0")/.."
export PYTHONPATH=$PWD/src
LOCK=/tmp/distinct-cpu.lock
DISTINCT=${1:-/work/main/outputs/modelnet10_c10/checkpoints/last.ckpt}
CLS=outputs/classifier/modelnet10
AIR=outputs/train/airplanes_default
OUT=outputs/evaluate
STOP_TRAINING_AT=${STOP_TRAINING_AT:-}   # e.g. 03:15: evaluate a partly trained classifier
stamp() { echo "[$(date +%H:%M:%S)] $*"; }

classifier_done() {
  [ -f $CLS/metrics.json ] && return 0
  [ -n "$STOP_TRAINING_AT" ] && [ "$(date +%H:%M)" \> "$STOP_TRAINING_AT" ] && \
    [ -f $CLS/checkpoints/last.ckpt ] && return 0
  return 1
}

# 1. classifier chunks; the first one also trains the default airplanes checkpoint + task=gt
for chunk in 1 2 3 4 5 6; do
  classifier_done && break
  resume=""; [ -f $CLS/checkpoints/last.ckpt ] && resume="ckpt_path=$CLS/checkpoints/last.ckpt"
  stamp "classifier chunk $chunk $resume"
  flock $LOCK bash -c "
    t_lock=\$(date +%s)
    if [ ! -f $OUT/gt_airplanes/metrics.json ]; then
      t0=\$(date +%s)
      [ -f $AIR/checkpoints/last.ckpt ] || python train.py trainer.enable_progress_bar=false \
        hydra.run.dir=$AIR > /tmp/eval_air_train.log 2>&1
      echo \"default airplanes training: \$(( \$(date +%s) - t0 )) s\"
      python evaluate.py task=gt task.checkpoints={distinct:$AIR/checkpoints/last.ckpt} \
        task.providers=[curvature,random] hydra.run.dir=$OUT/gt_airplanes > /tmp/eval_gt.log 2>&1
      echo \"task=gt done: \$(( \$(date +%s) - t0 )) s in all\"
    fi
    timeout \$(( 570 - \$(date +%s) + t_lock )) python train.py experiment=classifier \
      data=modelnet10 trainer.enable_progress_bar=false hydra.run.dir=$CLS $resume
  "
  stamp "chunk $chunk rc=$?"
done
grep -h "epoch .*/" $CLS/train.log | tail -2

# 2. the downsampling table (one locked run; the distinct row if its checkpoint exists)
if [ ! -f $OUT/downsample_modelnet10/metrics.json ]; then
  extra=""; [ -f "$DISTINCT" ] && extra="task.checkpoints={distinct_c10:$DISTINCT}"
  stamp "downsample $extra"
  flock $LOCK timeout 590 python evaluate.py task=downsample \
    classifier.ckpt=$CLS/checkpoints/last.ckpt $extra hydra.run.dir=$OUT/downsample_modelnet10
  stamp "downsample rc=$?"
fi

# 3. the distinct row alone when its checkpoint arrived after step 2; clusters of it
if [ -f "$DISTINCT" ]; then
  if ! grep -q distinct_c10 $OUT/downsample_modelnet10/downsample.csv 2>/dev/null && \
     [ ! -f $OUT/downsample_modelnet10_distinct/metrics.json ]; then
    stamp "downsample (distinct only)"
    flock $LOCK timeout 590 python evaluate.py task=downsample task.providers=[] \
      classifier.ckpt=$CLS/checkpoints/last.ckpt task.checkpoints={distinct_c10:$DISTINCT} \
      hydra.run.dir=$OUT/downsample_modelnet10_distinct
  fi
  if [ ! -f $OUT/clusters_modelnet10/metrics.json ]; then
    stamp "clusters"
    flock $LOCK timeout 590 python evaluate.py task=clusters task.ckpt=$DISTINCT \
      hydra.run.dir=$OUT/clusters_modelnet10
  fi
fi
stamp "all done"
