# @package _global_
# Synthetic chairs, tables, lamps and mugs: python train.py preset=synthetic_mix
defaults:
  - override /data: synthetic_mix
num_clusters: 4
