# @package _global_
# Adaptive Poisson-disk sampling guided by d, beside uniform Poisson-disk sampling.
app:
  name: sampling
  run: distinct.apps.sampling.run

sampling:
  input: ???               # mesh or point file; or an HDF5 file / mesh folder + sampling.shape
  shape: null              # shape name inside an HDF5 file / folder (null = the first)
  n: 256                   # samples, exactly
  strength: 0.6            # disk radius 1 - strength * d: 0 = uniform, -> 1 = strongly adaptive
  num_candidates: 8192     # dense area samples of a mesh (a point file keeps all its points)
  high_d: 0.5              # "high-d" threshold of the coverage statistics
  render: true             # comparison.png: candidates by d | adaptive | uniform
