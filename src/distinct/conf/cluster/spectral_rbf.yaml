# The authors' setting: SpectralClustering(gamma=1), dense RBF affinity (quadratic memory)
_target_: distinct.callbacks.ReclusterCallback
num_clusters: ${data.num_clusters}
every_n_epochs: 1
init_bank: random          # random (the code) | network (g of the untrained network)
bank_batch_size: 64
embedding_every_n_epochs: 5
seed: ${seed}
method:
  _target_: distinct.clustering.spectral_rbf
  _partial_: true
  gamma: 1.0
