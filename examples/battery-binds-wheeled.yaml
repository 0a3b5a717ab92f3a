# The paper's 50 m x 50 m wheeled mission with small batteries (1.5 kJ instead of 72 kJ):
# here the battery binds. Without it 3 robots meet ERR 75 % in 7 epochs; with it each robot
# can pay for only a few explored cells, so sarplan needs more robots (4, in 5 epochs).
name: battery-binds-wheeled
timing: epochs            # the paper's model: every move a whole number of epochs (docs/timing.md)
area:
  width_m: 50
  height_m: 50
epoch_s: 10
speed_mps: 1.0
err_percent: 75
trt_s: 90
tfs: 10
fleet:
  - profile: wheeled
    overrides:
      max_speed_mps: 1.0
      battery_J: 1500
start:
  cell: [0, 0]
battery:
  reserve_percent: 0
conventions:
  moves: paper
  start_explored: false
