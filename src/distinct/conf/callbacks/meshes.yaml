# The callbacks of a user's folder (data=meshes): the first clusters come from occupancy
# grids of the shapes (docs/RESULTS.md, "Your own collection")
defaults:
  - default
  - _self_
recluster:
  init_bank: descriptor
