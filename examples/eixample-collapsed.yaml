# An area explored from its edge (docs/zones.md) on real ground: 200 m x 200 m of Barcelona's
# Eixample (bundled DEM and 2012 OpenStreetMap buildings). The apartment building of OSM way
# 123198316 has collapsed: nobody enters the rubble, but it must be searched, with a camera
# and a thermal sensor from the street round it (15 m of useful range). Its cells, which the
# buildings had blocked, count toward ERR, and are explored by robots passing along its edge.
# The gas-leak cordon of eixample-zones.yaml is still a no-go zone.
name: eixample-collapsed
timing: continuous
area:
  width_m: 200
  height_m: 200
  centre: {lat: 41.3838, lon: 2.1520}
terrain:
  dem: ../data/barcelona_dem_1arcsec.tif
  osm: ../data/barcelona_eixample_2012.osm
zones:
  areas:
    - name: collapsed building
      reason: collapsed apartment building (OSM way 123198316)
      explore_from_edge: true
      sensing_range_m: 15
      lonlat:              # WGS84 [lon, lat], the building's footprint
        - [2.152352, 41.384020]
        - [2.152277, 41.383964]
        - [2.152043, 41.383769]
        - [2.151898, 41.383877]
        - [2.151942, 41.384016]
        - [2.152124, 41.384142]
    - name: gas-leak cordon
      reason: police cordon round a gas leak
      lonlat:
        - [2.151040, 41.384045]
        - [2.151518, 41.384076]
        - [2.151490, 41.384391]
        - [2.151012, 41.384360]
epoch_s: 10
speed_mps: 0.7
err_percent: 50
trt_s: 3000
tfs: 2
fleet:
  - profile: wheeled
    count: 1
    overrides:
      max_speed_mps: 0.7
  - profile: quadruped
    count: 1
start:
  cell: [19, 15]           # a street cell near the north-east corner
battery:
  reserve_percent: 10
solver:
  method: large            # the large-area planner (docs/large-areas.md)
  time_limit_s: 60
