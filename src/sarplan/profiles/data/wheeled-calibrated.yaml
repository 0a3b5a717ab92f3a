# wheeled-calibrated: the 'wheeled' profile (wheeled) with its motion constants fitted to
# reference runs in sarplan's MuJoCo engine (`sarplan physics wheeled --calibrate`,
# docs/physics.md). Engine: drive efficiency 0.8 (an assumption), tyre rolling
# resistance 0.0800, wheel torque limit 2 N m, electrical power limit
# 8 W.
# Steady stretches measured (speed, electrical motion energy per metre, power):
#    0.0 deg: 0.399 m/s, 7.434 J/m, 2.96 W
#    5.0 deg: 0.398 m/s, 15.476 J/m, 6.15 W
#   10.0 deg: 0.341 m/s, 23.456 J/m, 8.00 W
#   15.0 deg: 0.255 m/s, 31.399 J/m, 8.00 W
#   20.0 deg: 0.204 m/s, 39.272 J/m, 8.00 W
# Fit: e(theta) = m g (a cos + b sin), m = 7.51 kg: flat ground 7.416 J/m,
# b = 1.2715; largest error of the fit on the runs 0.70 %.
# Written as motion.efficiency = 1 / b and mu = a / b with the robot's real masses: the
# planner's E = (mu m g cos + m g sin) d / efficiency is then the engine's e(theta) exactly.
# motor_power_W: mean electrical motion power of the runs the power limit slowed
# (measured).
# max_climb_deg: the steepest incline the engine's robot climbs from rest (23.9 deg, measured to 0.5 deg;
# steeper, its driven wheels slip: traction, not torque or power)
name: wheeled-calibrated
kind: wheeled
description: Wheeled rover (paper's wheeled profile) (motion constants fitted to the
  MuJoCo engine)
battery_J: 72000.0
mass_kg: 6.51
payload_kg: 1.0
max_speed_mps: 0.4
power_W:
  reception: 4.0
  transmission: 4.95
  sensing: 12.0
  idle: 0.29
motion:
  model: wheeled_physics
  mu: 0.07919
  regen_efficiency: 0.0
  efficiency: 0.7865
max_climb_deg: 23.9
max_tilt_deg: 30.0
motor_power_W: 8.0
dwell_s: 0.0
components_W:
  motion_1_mps: 7.4
