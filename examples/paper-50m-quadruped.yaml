# The paper's 50 m x 50 m evaluation with quadruped robots ("Mission Planning Evaluation"):
# TFS 10, ERR 75 %, TRT 90 s, epochs of 10 s, robots moving at 1 m/s, no obstacles.
# The paper's answer: 3 robots.
name: paper-50m-quadruped
timing: epochs            # the paper's model: every move a whole number of epochs (docs/timing.md)
area:
  width_m: 50
  height_m: 50            # cell size defaults to speed x epoch = 10 m: 5 x 5 cells
epoch_s: 10
speed_mps: 1.0
err_percent: 75
trt_s: 90
tfs: 10
fleet:
  - profile: quadruped
    overrides:
      max_speed_mps: 1.0  # the paper moves both robot types at 1 m/s in this evaluation
start:
  cell: [0, 0]            # all robots start in the south-west corner cell
battery:
  reserve_percent: 0      # the paper's RP only asks 0 <= b
conventions:
  moves: paper            # the paper's RP: any 8-neighbour move takes one epoch
  start_explored: false   # the paper's answer (3 robots) needs the start cell not counted at epoch 0
