# Spectral clustering of the memory bank on a sparse kNN affinity (linear memory; same
# quality as dense RBF); callbacks/recluster.yaml runs it
_target_: distinct.clustering.spectral_knn
_partial_: true
n_neighbors: 10
eigen_solver: auto         # auto (by size) | dense | arpack | lobpcg | amg
neighbor_search: auto      # auto (exact below 20,000 shapes, then ivf) | exact | ivf
