# The full method with the contrastive term on a learnt projection of g (SimCLR's projection
# head), so g keeps the regions whose features vary between subsets (distinct.losses)
defaults:
  - joint
  - _self_
_target_: distinct.losses.ProjectedJointLoss
feature_dim: ${backbone.out_channels}
projection_dim: 128
