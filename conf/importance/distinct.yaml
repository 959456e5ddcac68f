# Our detector: d of a train.py checkpoint (importance.ckpt=outputs/.../last.ckpt)
_target_: distinct.evaluation.importance.DistinctImportance
name: distinct
ckpt: ???
reduce: max
batch_size: 16
device: ${device}
