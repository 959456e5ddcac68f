# Erasing once the network has its first cue: 60 % of the points it scores highest taken out
# of half of the anchor clouds from epoch 14 on (after the hand-over from the first clusters),
# so it learns more of the parts that tell the types apart while keeping the clusters it has.
# The default of data=meshes (docs/RESULTS.md, "Your own collection")
defaults:
  - top_region
  - _self_
fraction: 0.6
start_epoch: 14
