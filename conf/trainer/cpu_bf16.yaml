# EXPERIMENTAL. CPU training under bfloat16 autocast (Lightning "bf16-mixed"): matmuls in
# bf16, weights, BatchNorm statistics and the loss in float32. Needs a CPU with AVX512-BF16 /
# AMX to be faster (1.3-1.5x per step here). Quality vs float32 measured on one seed only
# (pointnet2_local: gt_auroc 0.544 vs 0.556, within the seed spread): benchmarks/README.md.
defaults:
  - cpu
  - _self_
precision: bf16-mixed
