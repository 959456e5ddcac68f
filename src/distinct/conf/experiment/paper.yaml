# @package _global_
# The paper's full setting: PointCNN backbone (the authors' sizes, 0.48 M parameters with
# CBAM), joint loss, CBAM, spectral (RBF, the authors' gamma=1), 2,048 points, batch 50,
# 200 epochs, Adam 0.01 with the code's decay (x0.7 every 200k samples, conf/train.yaml),
# SO(3) augmentation, one network pass per cloud type (the code's per-type BatchNorm
# statistics).
defaults:
  - override /backbone: pointcnn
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
separate_passes: true
callbacks:
  checkpoint:
    every_n_epochs: 50
