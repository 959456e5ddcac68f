# Spectral clustering on a sparse kNN affinity (linear memory; same quality as dense RBF)
_target_: distinct.callbacks.ReclusterCallback
num_clusters: ${data.num_clusters}
every_n_epochs: 1
init_bank: random          # random (the code) | network (g of the untrained network)
bank_batch_size: 64
embedding_every_n_epochs: 5
seed: ${seed}
method:
  _target_: distinct.clustering.spectral_knn
  _partial_: true
  n_neighbors: 10
  eigen_solver: auto       # auto (by size) | dense | arpack | lobpcg | amg
  neighbor_search: auto    # auto (exact below 20,000 shapes, then ivf) | exact | ivf
