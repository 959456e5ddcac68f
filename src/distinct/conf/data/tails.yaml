# T-tail vs low tail, same two wing engines: the curvature trap (engines are curved, not
# distinctive; the horizontal stabilizer is).
defaults:
  - airplanes
  - _self_
family: tails
