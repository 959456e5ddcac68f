# Exponential decay over the run: the rate ends at final_factor x optim.lr whatever the
# collection's size, so the clusters settle before the last epoch (small folders of meshes,
# where 200k samples would never be reached)
_target_: distinct.optim.decay_over_run
_partial_: true
final_factor: 0.03
