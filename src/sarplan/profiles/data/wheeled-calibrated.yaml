# wheeled-calibrated: the 'wheeled' profile (wheeled) with its motion constants fitted to
# reference runs in sarplan's MuJoCo engine (`sarplan physics wheeled --calibrate`,
# docs/physics.md). Engine: drive efficiency 0.8 (an assumption), tyre rolling
# resistance 0.0800, wheel torque limit 2 N m, electrical power limit
# 8 W.
# Steady stretches measured (speed, electrical motion energy per metre, power):
#    0.0 deg: 0.399 m/s, 7.432 J/m, 2.96 W
#    5.0 deg: 0.398 m/s, 15.477 J/m, 6.15 W
#   10.0 deg: 0.341 m/s, 23.460 J/m, 8.00 W
#   15.0 deg: 0.255 m/s, 31.417 J/m, 8.00 W
#   20.0 deg: 0.203 m/s, 39.367 J/m, 8.00 W
# Fit: e(theta) = m g (a cos + b sin), m = 7.51 kg: flat ground 7.412 J/m,
# b = 1.2734; largest error of the fit on the runs 0.83 %.
# Written as motion.efficiency = 1 / b and mu = a / b with the robot's real masses: the
# planner's E = (mu m g cos + m g sin) d / efficiency is then the engine's e(theta) exactly.
# motor_power_W: mean electrical motion power of the runs the power limit slowed
# (measured).
# max_climb_deg: the steepest incline up to which the engine's robot climbs every one from rest (24.0 deg,
# in steps of 0.5 deg; steeper, its driven wheels slip: traction, not torque or power)
# Along the contour of side slopes (speed, electrical motion energy per metre):
#   10.0 deg: 0.399 m/s, 7.410 J/m
#   15.0 deg: 0.399 m/s, 7.366 J/m
#   20.0 deg: 0.399 m/s, 7.310 J/m
#   25.0 deg: 0.399 m/s, 7.238 J/m
# motion.side_slip: what they cost beyond rolling resistance on the normal load (m g cos(phi)),
# fitted as side_slip m g sin^2(phi) / efficiency (lateral tyre slip; least squares).
# max_tilt_deg: the steepest side slope on which the engine's robot drives along the contour and turns on
# the spot to reverse (24.5 deg, every one up to it in steps of 0.5 deg), its body within max_attitude_deg 30
# (the profile's tilt limit); steeper, facing up or down the slope its driven wheels slip and it slides
# move_overhead_s: the flat 20 m leg from rest to rest took 0.34 s more than its
# length at 0.4 m/s (speeding up, slowing down to the centre); turning on the spot is not in it.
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
  mu: 0.07903
  regen_efficiency: 0.0
  efficiency: 0.7853
  side_slip: 0.0315
max_climb_deg: 24.0
max_tilt_deg: 24.5
max_attitude_deg: 30.0
motor_power_W: 8.0
dwell_s: 0.0
move_overhead_s: 0.34
components_W:
  motion_1_mps: 7.4
