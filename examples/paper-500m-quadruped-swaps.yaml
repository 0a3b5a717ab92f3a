# The paper's 500 m x 500 m quadruped evaluation at full resolution (10 m cells, 2,500 cells,
# a 10 m move in one 10 s epoch at 1 m/s): without swaps no fleet of 10 reaches ERR 70 %
# (battery, docs/large-areas.md), whatever the TRT. Here every robot must be back at the base
# by TRT, and a battery swap there takes 60 s, so a robot flies several sorties. Two changes
# from the paper's case, both needed by the physics of returning: the base is in the middle of
# the area (from the corner a GO1 cannot reach the far half and come back on one battery) and
# the TRT is one hour (docs/return.md shows the answers with and without them).
name: paper-500m-quadruped-swaps
timing: epochs
area:
  width_m: 500
  height_m: 500
  cell_size_m: 10
epoch_s: 10
speed_mps: 1.0
err_percent: 70
trt_epochs: 360         # one hour (the paper: 180 epochs)
tfs: 10
fleet:
  - profile: quadruped
    overrides:
      max_speed_mps: 1.0
start:
  cell: [25, 25]          # the middle of the area (the paper: the south-west corner)
battery:
  reserve_percent: 0
conventions:
  moves: physical
  start_explored: false
solver:
  time_limit_s: 120
return:
  to: base          # the base station, which is the start (no base_station given)
  swap_s: 60        # a battery swap at the base takes one minute
