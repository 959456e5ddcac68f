# w/o contrastive: cluster softmax only
_target_: distinct.losses.ClusterOnlyLoss
tau: 0.07
dropout: 0.2
local_weight: 1.0         # the local views' cluster term (only with local_views=...)
point_weight: 0.0         # the per-point cluster term (0: off, the paper)
point_tau: 0.07
point_normalize: true     # false: on the raw refined features (their contrast read-out)
