# Coverage + distinctiveness: FPS order weighted by 1 + strength * d of a checkpoint
# (importance.ckpt=...; strength 0 = plain FPS); the downsampling test keeps its first n
_target_: distinct.evaluation.importance.DistinctFPSImportance
name: distinct_fps
ckpt: ???
strength: 1.0
max_points: 1024
reduce: max
batch_size: 16
device: ${device}
passes: 1
smooth_k: 1
