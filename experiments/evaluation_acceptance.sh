#!/bin/bash
# Acceptance runs of the evaluation suite (issue 5) on a shared 2-core CPU. Every step runs
# under the shared lock in one command of < 10 min; re-running the script skips finished steps.
#   bash experiments/evaluation_acceptance.sh [distinct_modelnet10_ckpt]
# 1. reference classifier (CLASSIFIER_EPOCHS, resumed if a chunk is cut);
# 2. default airplanes checkpoint + task=gt, then task=downsample on ModelNet10 test;
# 3. the distinct row and task=clusters once the ModelNet10 checkpoint exists.
set -u
cd "$(dirname "$0")/.."
export PYTHONPATH=$PWD/src
LOCK=/tmp/distinct-cpu.lock
DISTINCT=${1:-/work/main/outputs/modelnet10_c10/checkpoints/last.ckpt}
EPOCHS=${CLASSIFIER_EPOCHS:-12}
CHUNKS=${CLASSIFIER_CHUNKS:-4}      # locked training commands at most (1: keep what fits)
CLS=outputs/classifier/modelnet10
AIR=outputs/train/airplanes_default
OUT=outputs/evaluate
stamp() { echo "[$(date +%H:%M:%S)] $*"; }

for chunk in $(seq 1 "$CHUNKS"); do
  [ -f $CLS/metrics.json ] && break
  resume=""; [ -f $CLS/checkpoints/last.ckpt ] && resume="ckpt_path=$CLS/checkpoints/last.ckpt"
  stamp "classifier chunk $chunk $resume"
  flock $LOCK timeout 575 python train.py experiment=classifier data=modelnet10 \
    trainer.max_epochs="$EPOCHS" trainer.enable_progress_bar=false hydra.run.dir=$CLS $resume
  stamp "chunk $chunk rc=$?"
done
grep -h "epoch .*/" $CLS/train.log | tail -2

distinct_row=""; [ -f "$DISTINCT" ] && distinct_row="task.checkpoints={distinct_c10:$DISTINCT}"
if [ ! -f $OUT/downsample_modelnet10/metrics.json ]; then
  stamp "default airplanes + gt + downsample $distinct_row"
  flock $LOCK bash -c "
    t0=\$(date +%s)
    if [ ! -f $OUT/gt_airplanes/metrics.json ]; then
      [ -f $AIR/checkpoints/last.ckpt ] || python train.py trainer.enable_progress_bar=false \
        hydra.run.dir=$AIR > $OUT/airplanes_train.log 2>&1
      echo \"default airplanes training: \$(( \$(date +%s) - t0 )) s\"
      python evaluate.py task=gt task.checkpoints={distinct:$AIR/checkpoints/last.ckpt} \
        'task.providers=[curvature,random]' hydra.run.dir=$OUT/gt_airplanes
    fi
    timeout \$(( 590 - \$(date +%s) + t0 )) python evaluate.py task=downsample \
      classifier.ckpt=$CLS/checkpoints/last.ckpt $distinct_row \
      hydra.run.dir=$OUT/downsample_modelnet10
  "
  stamp "downsample rc=$?"
fi

if [ -f "$DISTINCT" ]; then
  if ! grep -q distinct_c10 $OUT/downsample_modelnet10/downsample.csv 2>/dev/null && \
     [ ! -f $OUT/downsample_modelnet10_distinct/metrics.json ]; then
    stamp "downsample, distinct row only; clusters"
    flock $LOCK bash -c "
      t0=\$(date +%s)
      python evaluate.py task=downsample 'task.providers=[]' \
        classifier.ckpt=$CLS/checkpoints/last.ckpt task.checkpoints={distinct_c10:$DISTINCT} \
        hydra.run.dir=$OUT/downsample_modelnet10_distinct
      timeout \$(( 590 - \$(date +%s) + t0 )) python evaluate.py task=clusters \
        task.ckpt=$DISTINCT hydra.run.dir=$OUT/clusters_modelnet10
    "
  elif [ ! -f $OUT/clusters_modelnet10/metrics.json ]; then
    stamp "clusters"
    flock $LOCK timeout 590 python evaluate.py task=clusters task.ckpt=$DISTINCT \
      hydra.run.dir=$OUT/clusters_modelnet10
  fi
fi
stamp "done"
