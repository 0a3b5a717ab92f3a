# The paper's "Uneven Terrain Evaluation" (tibidabo): a fleet of 5 wheeled robots, 50 m x 50 m,
# ERR 75 %, TRT 10 epochs of 35 s, max speed 0.4 m/s, mass 6.51 + 1 kg, mu = 0.1.
# The paper reports 3 robots on flat ground and 5 on uneven ground (docs/terrain-experiment.md).
name: paper-terrain-tibidabo-wheeled
timing: epochs            # the paper's model: every move a whole number of epochs (docs/timing.md)
area:
  width_m: 50
  height_m: 50
  centre: {lat: 41.4245, lon: 2.1135}
  cell_size_m: 8.3333333   # 6 x 6 cells (see docs/terrain-experiment.md)
terrain:
  dem: ../data/barcelona_dem_1arcsec.tif
epoch_s: 35
speed_mps: 0.4
err_percent: 75
trt_epochs: 10
tfs: 5
fleet:
  - profile: wheeled
start:
  cell: [0, 0]
battery:
  reserve_percent: 0
conventions:
  moves: physical
  start_explored: false
