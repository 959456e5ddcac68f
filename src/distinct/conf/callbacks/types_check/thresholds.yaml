# After at_epoch epochs: are the clusters types (the recluster thresholds, on the clustering
# of the fresh bank)? With restarts left, a run whose clusters are not is restarted from
# seed + k * seed_stride; the last attempt is trained to the end
_target_: distinct.callbacks.TypesCheckCallback
at_epoch: 15
max_restarts: 0          # 0: the check is only logged
seed_stride: 1000
thresholds: null         # {figure: threshold} the check needs; null: recluster's
