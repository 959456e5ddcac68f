# Any PointNet-style HDF5 file: python train.py data=h5 data.path=/path/train.h5
defaults:
  - modelnet10
  - _self_
name: h5
path: ???
eval_path: null
num_classes: 40
