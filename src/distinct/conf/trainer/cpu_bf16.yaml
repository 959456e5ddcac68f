# CPU training under bfloat16 autocast (Lightning "bf16-mixed"): matmuls in bf16, weights,
# BatchNorm statistics and the loss in float32; the bank refresh runs under it too. Faster
# only on a CPU with AVX512-BF16 / AMX; without them oneDNN emulates bf16 and the step is much
# slower (train.py warns at the start on such a CPU). Speed and quality against float32:
# docs/performance.md.
defaults:
  - cpu
  - _self_
precision: bf16-mixed
