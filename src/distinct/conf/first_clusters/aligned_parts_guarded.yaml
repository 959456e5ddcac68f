# @package callbacks.recluster
# aligned_parts, and the first clusters the bank reproduced are kept where a later re-clustering
# has a descriptor support more than 0.1 below theirs: types the descriptor and the network
# agreed on do not drift into a split of a continuum after the hand-over.
defaults:
  - aligned_parts
  - _self_
guard_hand_over: 0.1
