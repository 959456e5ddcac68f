# The memory bank and its clusters: the clustering method is the cluster group's
recluster:
  _target_: distinct.recluster.ReclusterCallback
  num_clusters: ${data.num_clusters}
  method: ${cluster}
  every_n_epochs: 1
  init_bank: random        # random (the code: random unit vectors) | descriptor (first
                           # clusters from occupancy grids; data=meshes) | network (g of the
                           # untrained network)
  descriptor:              # init_bank=descriptor: training-free embedding of the pools
    _target_: distinct.descriptors.occupancy_embedding
    _partial_: true
    resolution: 16
    sigma: 0.7
    dims: 32
  descriptor_method:       # and its clustering
    _target_: distinct.clustering.agglomerative
    _partial_: true
  hold_epochs: 0           # at most this many epochs first clusters below trusted_silhouette
                           # are trained before the bank of g takes over (earlier once the
                           # bank reproduces them); 0: not at all, the run starts from the
                           # random bank (holding unclear clusters cost a folder its types:
                           # docs/RESULTS.md, "Your own collection")
  trusted_silhouette: 0.3  # first clusters this well separated (Euclidean silhouette in the
                           # descriptor space) are clear types: held until the bank reproduces
  trusted_hold_epochs: ${trainer.max_epochs}  # them, at most this many epochs
  bank_batch_size: 64
  embedding_every_n_epochs: 5
  seed: ${seed}
  clustered_thresholds:    # a run has found types when every figure reaches its threshold
    cluster_silhouette: 0.25   # cosine silhouette of the final bank clustering
    cluster_stability: 0.9     # NMI with the clustering before it
    cluster_consensus: 0.9     # mean NMI with the clusterings of the last 5 epochs: a split
                               # of a continuum drifts (docs/RESULTS.md, "Does a folder have types?")
