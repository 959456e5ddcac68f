# Weakly-supervised: linear layer on g + cross-entropy on class labels
_target_: distinct.losses.SupervisedLoss
feature_dim: ${backbone.out_channels}
num_classes: ${data.num_classes}
