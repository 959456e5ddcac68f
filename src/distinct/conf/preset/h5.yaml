# @package _global_
# Any PointNet-style HDF5 file: python train.py preset=h5 data.path=<train.h5> num_clusters=<C>
defaults:
  - modelnet10
  - override /data: h5
  - _self_
