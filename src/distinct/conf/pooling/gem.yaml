# generalised mean (mean F_r^p)^(1/p): between the mean (p=1) and the max (p -> inf)
_target_: distinct.models.pooling.GeMPooling
p: 4.0
eps: 1.0e-6
