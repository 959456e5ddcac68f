# The thresholds check that restarts: a start whose clusters separate less than silhouette 0.9
# after 20 epochs restarts once from seed + seed_stride; the last start is trained to the end
# (preset=shapenet_airplanes; docs/RESULTS.md, "Real airplanes")
defaults:
  - thresholds
  - _self_
at_epoch: 20
max_restarts: 1
thresholds:
  cluster_silhouette: 0.9
