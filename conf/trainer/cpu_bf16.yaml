# CPU training under bfloat16 autocast (Lightning "bf16-mixed"): matmuls in bf16, weights,
# BatchNorm statistics and the loss in float32; the bank refresh runs under it too. Needs a
# CPU with AVX512-BF16 / AMX to be faster (pointnet2 step 1.35-1.37x, ModelNet10 epoch
# 11.3-12.4 -> 7.7-7.9 min on an AMX Xeon); without them oneDNN emulates bf16 and the step is
# ~10x SLOWER (AVX2 AMD EPYC: 1,202 vs 117 ms/cloud); train.py warns at the start on such a
# CPU. Quality on the synthetic default, seeds 0-4: gt_auroc 0.968 mean vs 0.980 in float32
# (equal within 0.005 on four seeds, lower on seed 2), NMI 0.93 vs 0.97 (README, 2026-12-18).
defaults:
  - cpu
  - _self_
precision: bf16-mixed
