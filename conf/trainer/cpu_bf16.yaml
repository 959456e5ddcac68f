# EXPERIMENTAL (quality vs float32 not measured yet). CPU training under bfloat16 autocast
# (Lightning "bf16-mixed"): matmuls in bf16, weights,
# BatchNorm statistics and the loss in float32. Needs a CPU with AVX512-BF16 / AMX to be
# faster; measured quality and speed: README "Performance" and benchmarks/README.md.
defaults:
  - cpu
  - _self_
precision: bf16-mixed
