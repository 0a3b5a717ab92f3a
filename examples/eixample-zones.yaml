# Zones on real ground (docs/zones.md): 200 m x 200 m of Barcelona's Eixample (bundled DEM and
# 2012 OpenStreetMap buildings), one wheeled robot and one quadruped. A police cordon round a
# gas leak is a no-go zone given inline in lon/lat; a collapsed facade has strewn rubble
# across a street, which only the quadruped climbs (eixample-zones-rubble.geojson,
# its reason and passable_to in the feature's properties). The 2012 extract has no steps or
# construction sites here, so the default OpenStreetMap tag rules add no zone.
name: eixample-zones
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
    - name: gas-leak cordon
      reason: police cordon round a gas leak
      lonlat:              # WGS84 [lon, lat]
        - [2.151040, 41.384045]
        - [2.151518, 41.384076]
        - [2.151490, 41.384391]
        - [2.151012, 41.384360]
    - geojson: eixample-zones-rubble.geojson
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
