# The paper's 500 m x 500 m evaluation ("Mission Planning Evaluation") with both robot types on
# the truck: 4 wheeled robots and 4 quadrupeds, some of them part charged. The paper answers
# with two missions, one per type: 1 wheeled robot, 2 quadrupeds. Here one mission gives both:
# the answer (the fewest robots) and, in the table, the least fleet of the other type.
# Grid and conventions as examples/paper-500m-wheeled.yaml (10 x 10 cells of 50 m, epochs of
# 10 s, the paper's move rule); see docs/fleet.md.
name: paper-500m-mixed
timing: epochs
area:
  width_m: 500
  height_m: 500
  cell_size_m: 50
epoch_s: 10
speed_mps: 1.0
err_percent: 70
trt_epochs: 180
tfs: 8
fleet:
  - profile: wheeled
    overrides:
      max_speed_mps: 1.0      # the paper moves both robot types at 1 m/s in this evaluation
    robots:
      - {name: wheeled-1}
      - {name: wheeled-2, charge_percent: 50}
      - {name: wheeled-3, charge_percent: 30}
      - {name: wheeled-4, available_from_s: 300}   # still on its way: free to move 5 minutes in
  - profile: quadruped
    overrides:
      max_speed_mps: 1.0
    robots:
      - {name: quadruped-1}
      - {name: quadruped-2}
      - {name: quadruped-3, charge_percent: 60}
      - {name: quadruped-4, charge_J: 100000}
start:
  cell: [0, 0]
battery:
  reserve_percent: 0
conventions:
  moves: paper
  start_explored: false
sizing:
  prefer: time
