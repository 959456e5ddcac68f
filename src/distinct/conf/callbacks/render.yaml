# TensorBoard images of a few shapes coloured by d (every_n_epochs: 0 = only the final d)
render:
  _target_: distinct.callbacks.DistinctivenessRenderCallback
  every_n_epochs: 10
  num_shapes: 4
