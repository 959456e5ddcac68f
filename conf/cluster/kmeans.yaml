defaults:
  - spectral
  - _self_
method:
  _target_: distinct.clustering.kmeans
  _partial_: true
  n_init: 10
