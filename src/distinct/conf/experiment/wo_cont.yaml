# @package _global_
# Ablation: w/o contrastive loss (cluster softmax only)
defaults:
  - override /loss: no_contrastive
task_name: wo_cont
