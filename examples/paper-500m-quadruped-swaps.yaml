# The paper's 500 m x 500 m quadruped evaluation at full resolution (10 m cells, 2,500 cells,
# a 10 m move in one 10 s epoch at 1 m/s): without swaps no fleet of 10 reaches ERR 70 %
# (battery, docs/large-areas.md). Here every robot must be back at the start by TRT with its
# reserve, and a battery swap at the start takes 60 s, so a robot flies several sorties
# (docs/return.md shows what sarplan answers with and without the return section).
name: paper-500m-quadruped-swaps
timing: epochs
area:
  width_m: 500
  height_m: 500
  cell_size_m: 10
epoch_s: 10
speed_mps: 1.0
err_percent: 70
trt_epochs: 180
tfs: 10
fleet:
  - profile: quadruped
    overrides:
      max_speed_mps: 1.0
start:
  cell: [0, 0]
battery:
  reserve_percent: 0
conventions:
  moves: physical
  start_explored: false
solver:
  time_limit_s: 20
return:
  to: base          # the start cell (no base_station given)
  swap_s: 60        # a battery swap at the base takes one minute
