# Uniform random importance (the chance reference)
_target_: distinct.evaluation.importance.RandomImportance
name: random
