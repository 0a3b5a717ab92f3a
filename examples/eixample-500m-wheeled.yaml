# A real urban area: 500 m x 500 m of Barcelona's Eixample on the bundled DEM (a surface
# model) with the 2012 OpenStreetMap buildings as obstacles. 10 m cells (50 x 50, of which
# about 1,500 are streets and courtyards that can be explored), wheeled robots at 1 m/s.
# Planned by the large-area planner (docs/large-areas.md) in continuous timing (docs/timing.md):
# every move takes its real travel time on this (surface-model) terrain; epoch_s is only the
# step of the coverage table and plot.
name: eixample-500m-wheeled
timing: continuous
area:
  width_m: 500
  height_m: 500
  centre: {lat: 41.3838, lon: 2.1547}
terrain:
  dem: ../data/barcelona_dem_1arcsec.tif
  osm: ../data/barcelona_eixample_2012.osm
  # the 2012 extract's bounds end at lon 2.15647: the eastern 100 m (500 cells) lie outside
  # it, so buildings there are unknown and those cells are planned as free ground
  allow_partial_osm: true
epoch_s: 10
speed_mps: 1.0
err_percent: 60
trt_s: 4000
tfs: 10
fleet:
  - profile: wheeled
    overrides:
      max_speed_mps: 1.0
start:
  cell: [0, 6]             # a street cell near the south-west corner
battery:
  reserve_percent: 10
solver:
  time_limit_s: 60
