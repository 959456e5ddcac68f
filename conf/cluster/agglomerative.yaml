# Ward agglomerative clustering
defaults:
  - spectral
  - _self_
method:
  _target_: distinct.clustering.agglomerative
  _partial_: true
