# Unitree GO1 EDU quadruped, as profiled in the source paper
# (Romero et al., "Enhancing Cellular-enabled Collaborative Robots Planning through
# GNSS data for SAR Scenarios"): tables "Power consumption breakdown of the GO1 robot",
# "GO1 robot average Power Consumption by slope scenario at 1 m/s" and
# "Power consumption comparison" (quadruped column).
name: quadruped
kind: quadruped
description: Unitree GO1 EDU quadruped (paper's own energy profiling)
battery_J: 350000          # paper: 350 kJ
mass_kg: 12.0              # paper: base weight 12 kg
payload_kg: 1.0            # paper: 1.0 kg sensor payload
max_speed_mps: 0.7         # paper: maximum linear speed 0.7 m/s
power_W:                   # paper, "Power consumption comparison", quadruped column
  reception: 15.77         # cellular reception, always on
  transmission: 16.72      # cellular transmission, while exploring (at the reference distance)
  sensing: 76.09           # camera, LiDAR, processor, while exploring
  idle: 80.33              # idle up (standing), always paid
motion:
  model: slope_regression  # power = linear regression of the slope table, per metre at speed v
  slope_table_deg_W:       # paper, "GO1 average power by slope at 1 m/s"
    - [-11.0, 91.01]
    - [-5.3, 122.87]
    - [0.0, 142.95]
    - [5.3, 160.35]
    - [11.0, 203.38]
  table_speed_mps: 1.0
  speed_table_mps_W:       # paper, breakdown table: walking 0.5, 1 and 2 m/s on flat ground
    - [0.5, 53.26]
    - [1.0, 142.95]
    - [2.0, 211.22]
max_climb_deg: 30.0        # assumption (the paper measured up to 11 deg); steeper arcs are impassable
max_tilt_deg: 30.0         # assumption (not in the paper; no Unitree GO1 figure was found):
                           # the steepest ground it stands on in any heading, taken equal to its
                           # climb limit; steeper ground under it (full DEM gradient, e.g. a side
                           # slope crossed along the contour) is impassable
motor_power_W: 211.22      # highest walking power the paper measured (2 m/s): caps the speed uphill
components_W:              # paper, "Power consumption breakdown of the GO1 robot" (informative)
  cellular_peripheral: 15.77
  cameras_and_nano: 19.25
  human_recognition: 29.38
  lidar_3d_and_slam: 56.84
  idle_down: 21.62
  flexing_down: 75.79
  idle_up: 80.33
  flexing_up: 93.14
  walking_circles_0.76_rad_s: 73.86
  walking_0.5_mps: 53.26
  walking_1_mps: 142.95
  walking_2_mps: 211.22
pose_transition_s: 1.0     # paper: "it takes about 1 s for the robot to transit from up to down,
                           # and viceversa" (with idle_up/idle_down/flexing_* above this gives the
                           # paper's 2.14 s break-even of lying down when idle; see docs/execution.md)
