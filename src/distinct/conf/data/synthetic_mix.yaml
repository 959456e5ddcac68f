# Inter-class mix: chairs, tables, lamps, mugs; mask = class-specific parts.
defaults:
  - airplanes
  - _self_
family: synthetic_mix
num_shapes: 96
num_classes: 4
