# g = normalize(mean over points of F_r): the paper
_target_: distinct.models.pooling.MeanPooling
