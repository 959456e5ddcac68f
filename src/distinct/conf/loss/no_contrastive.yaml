# w/o contrastive: cluster softmax only
_target_: distinct.losses.ClusterOnlyLoss
tau: 0.07
dropout: 0.2
local_weight: 1.0         # the local views' cluster term (only with local_views=...)
