# @package _global_
# Ablation: w/o attention (F_r = F)
defaults:
  - override /attention: none
task_name: wo_atten
