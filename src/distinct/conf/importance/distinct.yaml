# Our detector: d of a train.py checkpoint (importance.ckpt=outputs/.../last.ckpt)
_target_: distinct.evaluation.importance.DistinctImportance
name: distinct
ckpt: ???
d_rule: null               # geometric_contrast | network; null: the checkpoint's (train.py's
                           # scoring.rule when it stored its clustered clouds, else network)
reduce: null               # the network rule's channel reduction; null: the checkpoint's
batch_size: 16
device: ${device}
passes: null               # views averaged (rotations, fresh subsets); null: the checkpoint's
smooth_k: null             # neighbours d is averaged over; null: the checkpoint's
