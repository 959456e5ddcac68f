# The memory bank and its clusters: the clustering method is the cluster group's
recluster:
  _target_: distinct.recluster.ReclusterCallback
  num_clusters: ${num_clusters}
  method: ${cluster}
  every_n_epochs: 1
  init_bank: random        # random (the code: random unit vectors) | descriptor (first
                           # clusters from occupancy grids) | network (g of the
                           # untrained network)
  # descriptor, descriptor_method, descriptor_null: the first_clusters group (conf/first_clusters/)
  trusted_silhouette: 0.3  # init_bank=descriptor: first clusters this well separated
                           # (Euclidean silhouette in the descriptor space) and beating the
                           # Gaussian null are trained until the bank reproduces them; others
                           # are only reported and the run starts from the random bank
  release_silhouette: null # held first clusters are released once the bank's own clusters are
                           # other types this well separated (null: never; first_clusters sets it)
  core_silhouette: null    # held first clusters give no cluster target to shapes whose
                           # descriptor silhouette is below it and place them by g (null: none;
                           # first_clusters=aligned_parts_core)
  guard_hand_over: null     # a margin: handed-over first clusters stay where a re-clustering the
                           # descriptor supports more than it less would replace them (null: never;
                           # first_clusters=aligned_parts_guarded)
  bank_batch_size: 64
  embedding_every_n_epochs: 5
  seed: ${seed}
  clustered_thresholds:    # a run has found types when every figure reaches its threshold
    cluster_silhouette: 0.25   # cosine silhouette of the final bank clustering
    cluster_stability: 0.9     # NMI with the clustering before it
    cluster_consensus: 0.9     # mean NMI with the clusterings of the last 5 epochs: a split
                               # of a continuum drifts (docs/RESULTS.md, "Does a folder have types?")
