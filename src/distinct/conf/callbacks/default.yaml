# The training callbacks; each is one file of this group (null drops one, e.g.
# callbacks.render=null). Order matters: the bank is refreshed before the checkpoint.
defaults:
  - recluster
  - types_check: thresholds
  - checkpoint
  - rng_state
  - epoch_summary
  - render
  - lr_monitor
  - _self_
