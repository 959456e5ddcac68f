# PointNet critical points: max-pool channels each point wins in the reference classifier
_target_: distinct.evaluation.importance.CriticalImportance
name: critical
classifier: ${classifier.ckpt}
batch_size: 32
device: ${device}
