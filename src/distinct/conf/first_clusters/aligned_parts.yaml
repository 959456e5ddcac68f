# @package callbacks.recluster
# First clusters from parts without a counterpart: every pair of shapes aligned by a per-axis
# scale, then each of its regions by a bounded shift (distinct.descriptors.aligned_part_distances),
# measured against every pool point; the distances embedded by classical
# scaling and cut by spectral clustering of their kNN graph; trusted when that graph falls
# apart into C pieces more nearly than the graph of Gaussian references does and much more
# nearly than into C + 1 (distinct.cluster_evidence.null_spectral_gap_test). Costs O(S^2)
# alignments.
init_bank: descriptor
trusted_silhouette: -1.0   # the spectral-gap test alone decides
release_silhouette: 0.9    # the network's own clear types (silhouette, stability, consensus over
                           # 5 epochs) override held first clusters they disagree with
clustered_thresholds:      # callbacks/recluster.yaml's, and: the network's clusters separate this
  cluster_descriptor_support: 0.5  # descriptor at least half as well as its own first clusters
                           # (a split of a continuum, whose proportions the alignment removes: ~0)
descriptor:
  _target_: distinct.descriptors.aligned_part_embedding
  _partial_: true
  num_points: 512
  quantile: 0.98
  dims: 20
  regions: 8               # k-means regions of each shape, each shifted by at most max_shift a step
  max_shift: 0.1           # in the bounding-box frame (extent 2)
  target_points: 2048      # aligned onto every pool point
  landmarks: 300           # larger collections: landmark MDS on this many shapes (O(S * 300))
descriptor_method:
  _target_: distinct.clustering.spectral_knn
  _partial_: true
  n_neighbors: 10
descriptor_null:
  _target_: distinct.cluster_evidence.null_spectral_gap_test
  _partial_: true
  n_neighbors: 10
  max_gap_ratio: 0.35      # between the pairs' and the one-type folders' ratios, choose part
