# @package _global_
# Ablation version (b): no attention and no contrastive loss
defaults:
  - override /attention: none
  - override /loss: no_contrastive
task_name: hier_b
