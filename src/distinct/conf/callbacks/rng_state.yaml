# Python / NumPy / torch RNG states in every checkpoint: a resumed run draws as an
# uninterrupted one
rng_state:
  _target_: distinct.callbacks.RNGStateCallback
