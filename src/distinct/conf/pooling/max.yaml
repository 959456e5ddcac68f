# g = normalize(max over points of F_r), per channel: an ablation of the paper's mean
# (docs/RESULTS.md, "What was tried")
_target_: distinct.models.pooling.MaxPooling
