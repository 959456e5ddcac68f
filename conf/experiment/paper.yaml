# @package _global_
# The paper's full setting: joint loss, CBAM, spectral (RBF, the authors' gamma=1), 2,048
# points, batch 50, 200 epochs, Adam 0.01 with the code's decay, SO(3) augmentation.
# Backbone: PointNet++ until the PointCNN backbone lands (it becomes this file's default).
defaults:
  - override /backbone: pointnet2
  - override /attention: cbam
  - override /loss: joint
  - override /cluster: spectral_rbf
task_name: paper
data:
  num_points: 2048
  batch_size: 50
  augmentation:
    rotation: so3
trainer:
  max_epochs: 200
checkpoint_every_n_epochs: 50
