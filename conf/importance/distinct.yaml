# Our detector: d of a train.py checkpoint (importance.ckpt=outputs/.../last.ckpt)
_target_: distinct.evaluation.importance.DistinctImportance
name: distinct
ckpt: ???
d_rule: null               # geometric_contrast | network; null: the checkpoint's (train.py's
                           # evaluate.rule when it stored its clustered clouds, else network)
reduce: max                # the network rule's channel reduction
batch_size: 16
device: ${device}
passes: 1                  # > 1: mean d over rotated views / fresh subsets of the cloud
smooth_k: 1                # > 1: then over each point's k nearest neighbours (train: 8 / 16)
