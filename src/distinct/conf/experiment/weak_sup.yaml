# @package _global_
# Weakly-supervised variant: cross-entropy on class labels through a linear layer on g
defaults:
  - override /loss: supervised
task_name: weak_sup
