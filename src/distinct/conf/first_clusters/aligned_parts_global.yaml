# @package callbacks.recluster
# aligned_parts without the regional shifts: every pair aligned by one per-axis scale and
# measured against the same sparse points it was aligned with.
defaults:
  - aligned_parts
  - _self_
descriptor:
  regions: 1
  target_points: null
