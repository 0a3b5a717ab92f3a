# Three GO1 quadrupeds on 300 m x 300 m (900 cells of 10 m): no robot explores its share of
# ERR 50 % on one battery, so each flies home to the base, swaps (two minutes) and comes back
# out. The base has one swap bay: robots that come home together queue for it (the wait is
# powered, paid from the battery, and part of the route). docs/return.md shows the answers with
# one bay, two and unlimited bays (drop `capacity`).
name: depot-bays
timing: epochs
area:
  width_m: 300
  height_m: 300
  cell_size_m: 10
epoch_s: 10
speed_mps: 1.0
err_percent: 50
trt_s: 3000
tfs: 3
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
  to: base
  swap_s: 120       # a battery swap at the base takes two minutes
  capacity: 1       # one swap bay: one robot swaps at a time, the others wait
