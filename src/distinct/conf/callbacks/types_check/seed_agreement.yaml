# Types are what independent starts agree on: train at_epoch epochs from up to max_seeds
# seeds (seed + k * seed_stride) until two cluster the collection alike (NMI >=
# min_agreement), then continue the first of the best-agreeing pair to the end
# (docs/RESULTS.md, "Real airplanes")
_target_: distinct.callbacks.SeedAgreementCheck
at_epoch: 20
max_seeds: 3
min_agreement: 0.3
seed_stride: 1000
