#!/bin/bash
# Acceptance runs of the evaluation suite (issue 5) on a shared 2-core CPU. Every step is one
# command under the shared lock (< 10 min); re-running the script skips finished steps.
#   bash experiments/evaluation_acceptance.sh [distinct_modelnet10_ckpt]
# A. reference classifier for TRAIN_S seconds (resumes a previous run; last finished epoch
#    kept), then task=downsample on ModelNet10 test in the rest of the same locked command;
# B. default airplanes checkpoint (python train.py) + task=gt; task=clusters of the ModelNet10
#    checkpoint (and the full test suite in the rest of that command when RUN_TESTS=1).
set -u
cd "$(dirname "$0")/.."
export PYTHONPATH=$PWD/src
LOCK=/tmp/distinct-cpu.lock
DISTINCT=${1:-/work/main/outputs/modelnet10_c10/checkpoints/last.ckpt}
TRAIN_S=${TRAIN_S:-330}
CLS=outputs/classifier/modelnet10
AIR=outputs/train/airplanes_default
OUT=outputs/evaluate
stamp() { echo "[$(date +%H:%M:%S)] $*"; }

if [ ! -f $OUT/downsample_modelnet10/metrics.json ]; then
  stamp "A: classifier ${TRAIN_S}s + downsample"
  flock $LOCK bash -c "
    t0=\$(date +%s); echo \"lock at \$(date +%H:%M:%S)\"
    resume=''; [ -f $CLS/checkpoints/last.ckpt ] && resume=ckpt_path=$CLS/checkpoints/last.ckpt
    [ -f $CLS/metrics.json ] || timeout $TRAIN_S python train.py experiment=classifier \
      data=modelnet10 trainer.enable_progress_bar=false hydra.run.dir=$CLS \$resume
    echo \"classifier: \$(( \$(date +%s) - t0 )) s\"
    distinct_row=''
    [ -f $DISTINCT ] && distinct_row='task.checkpoints={distinct_c10:$DISTINCT}'
    timeout \$(( 590 - \$(date +%s) + t0 )) python evaluate.py task=downsample \
      classifier.ckpt=$CLS/checkpoints/last.ckpt \$distinct_row \
      hydra.run.dir=$OUT/downsample_modelnet10
    echo \"downsample rc=\$?: \$(( \$(date +%s) - t0 )) s in all\"
  "
  grep -h "epoch .*/" $CLS/train.log | tail -1
fi

if [ ! -f $OUT/gt_airplanes/metrics.json ] || [ ! -f $OUT/clusters_modelnet10/metrics.json ]; then
  stamp "B: default airplanes + gt; clusters"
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
    echo \"B: \$(( \$(date +%s) - t0 )) s in all\"
    [ -n \"\${RUN_TESTS:-}\" ] && timeout \$(( 595 - \$(date +%s) + t0 )) python -m pytest -q \
      -p no:warnings > $OUT/pytest.log 2>&1; echo \"pytest rc=\$?: \$(( \$(date +%s) - t0 ))s\"
  "
fi
stamp "done"
