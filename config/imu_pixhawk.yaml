# PX4 Cube Orange (Pixhawk) as in the paper's IMU table, in a cold tunnel. Densities from the table:
# gyro 4 mdps/sqrt(Hz), accel 100 ug/sqrt(Hz); bias stability is not specified there, so the values
# below are typical of its MEMS parts. The unit carries no temperature compensation: powered up warm
# and driven into the cold tunnel, its accelerometer bias settles by tenths of m/s^2 over minutes
# (exponential with time constant thermal.time_constant, plus a slow oscillation), which is what
# breaks single-stage EKF-RIO in the paper. Units: rad/s and m/s^2, densities per sqrt(Hz).
name: pixhawk
description: "PX4 Cube Orange (Pixhawk), no thermal compensation, cold tunnel"
rate_hz: 200
gyro:
  noise_density: 6.98e-5        # 4 mdps/sqrt(Hz)
  bias_turn_on: 1.5e-3          # [rad/s] ~0.09 deg/s left after the factory calibration
  bias_instability: 5.0e-5      # [rad/s] ~10 deg/h
  bias_time_constant: 300
  bias_random_walk: 2.0e-6      # [rad/s/sqrt(s)]
  thermal_amplitude: [3.0e-4, 3.0e-4, 2.0e-4]       # [rad/s] the paper saw no appreciable gyro drift
  thermal_sine_amplitude: [5.0e-5, 5.0e-5, 5.0e-5]
accel:
  noise_density: 9.81e-4        # 100 ug/sqrt(Hz)
  bias_turn_on: 0.05            # [m/s^2]
  bias_instability: 5.0e-3      # [m/s^2]
  bias_time_constant: 300
  bias_random_walk: 1.0e-4      # [m/s^2/sqrt(s)]
  thermal_amplitude: [0.30, 0.22, 0.15]             # [m/s^2] per axis, random sign
  thermal_sine_amplitude: [0.05, 0.04, 0.03]
thermal:
  time_constant: 150            # [s]
  sine_period: 240              # [s]
  amplitude_spread: 0.3
ahrs:                           # the autopilot's attitude estimate (no usable magnetometer in a tunnel)
  enabled: true
  tilt_sigma_deg: 0.5
  tilt_time_constant: 20
  accel_coupling: 0.2
  yaw_drift_deg_per_min: 1.5
  yaw_random_walk_deg_per_sqrt_s: 0.03
  random_yaw_offset: true
