# ShapeNetPart airplanes, four- vs two-engine (README beside the data): the paper's Fig. 8 pair
# on real shapes; labels, part ids and the engine masks are for scoring only
defaults:
  - h5
  - _self_
name: shapenet_airplanes
path: ${paths.data_dir}/shapenet_airplanes/train.h5
eval_path: ${paths.data_dir}/shapenet_airplanes/test.h5
num_classes: 2
up_axis: y                 # ShapeNet's frame: x along the fuselage, y up, z along the wings
