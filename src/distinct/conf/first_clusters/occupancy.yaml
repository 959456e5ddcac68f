# @package callbacks.recluster
# First clusters of callbacks.recluster.init_bank=descriptor: blurred occupancy grids of the
# pools (distinct.descriptors.occupancy_embedding) cut by agglomerative clustering and tested
# by their silhouette against Gaussian references.
descriptor:
  _target_: distinct.descriptors.occupancy_embedding
  _partial_: true
  resolution: 16
  sigma: 0.7
  dims: 32
descriptor_method:
  _target_: distinct.clustering.agglomerative
  _partial_: true
descriptor_null:
  _target_: distinct.cluster_evidence.null_silhouette_test
  _partial_: true
