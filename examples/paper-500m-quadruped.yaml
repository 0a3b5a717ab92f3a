# The paper's 500 m x 500 m evaluation with quadruped robots ("Mission Planning Evaluation"):
# TFS 10, ERR 70 %, TRT 180 epochs, robots moving at 1 m/s, no obstacles.
# The paper's answer: 1 wheeled robot, 2 quadrupeds.
#
# The paper does not give its grid for this case. With its 50 m case's conventions
# (10 m cells, 10 s epochs) one robot explores at most 180 of 2,500 cells in 180 epochs,
# far from 70 %, so the paper's grid must be coarser. We use 50 m cells (10 x 10 cells)
# with the paper's RP conventions: any 8-neighbour move takes one 10 s epoch and the
# battery pays each epoch's powers for 10 s. See docs/large-areas.md for the other
# discretisations and what sarplan answers with each.
name: paper-500m-quadruped
timing: epochs            # the paper's model: every move a whole number of epochs (docs/timing.md)
area:
  width_m: 500
  height_m: 500
  cell_size_m: 50         # 10 x 10 cells (the paper does not state its grid; see above)
epoch_s: 10
speed_mps: 1.0
err_percent: 70
trt_epochs: 180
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
  start_explored: false   # as in the paper's 50 m examples
