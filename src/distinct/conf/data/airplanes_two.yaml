# Four-engine vs two-engine airplanes, identical tails: only the outer two engines differ.
defaults:
  - airplanes
  - _self_
family: airplanes_two
