# The authors' setting: SpectralClustering(gamma=1), dense RBF affinity (quadratic memory)
_target_: distinct.clustering.spectral_rbf
_partial_: true
gamma: 1.0
