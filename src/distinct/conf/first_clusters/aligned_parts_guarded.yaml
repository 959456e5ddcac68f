# @package callbacks.recluster
# aligned_parts, and the first clusters the bank reproduced are kept where a later re-clustering
# separates the descriptor less than the descriptor-support threshold and they do not: types
# the network learnt do not drift into a split of a continuum after the hand-over.
defaults:
  - aligned_parts
  - _self_
guard_hand_over: true
