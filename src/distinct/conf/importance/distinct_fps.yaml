# Coverage + distinctiveness: FPS order weighted by 1 + strength * d of a checkpoint
# (importance.ckpt=...; strength 0 = plain FPS); the downsampling test keeps its first n
_target_: distinct.evaluation.importance.DistinctFPSImportance
name: distinct_fps
ckpt: ???
strength: 1.0
max_points: 1024
reduce: null               # null: the checkpoint's d settings (its scoring block)
batch_size: 16
device: ${device}
passes: null
smooth_k: null
