# @package _global_
# Ablation A-Center-Cont: center loss replaces the cluster softmax, contrastive kept
defaults:
  - override /loss: center
task_name: center_cont
