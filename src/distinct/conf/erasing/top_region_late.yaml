# Erasing once the network has its first cue: 60 % of the points it scores highest taken out
# of half of the anchor clouds from epoch 14 on (after the hand-over from the first clusters),
# so it learns more of the parts that tell the types apart. On the airplane folders it lifts d
# where the types differ in several parts and can cost a pair that differs in one part a few
# of its shapes' clusters, so it is not a default (docs/RESULTS.md, "Your own collection")
defaults:
  - top_region
  - _self_
fraction: 0.6
start_epoch: 14
