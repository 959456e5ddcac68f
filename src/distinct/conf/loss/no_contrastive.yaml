# w/o contrastive: cluster softmax only
_target_: distinct.losses.ClusterOnlyLoss
tau: 0.07
dropout: 0.2
