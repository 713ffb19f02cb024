# VectorNav VN-100 IMU/AHRS as in the paper's IMU table: gyro ~0.0035 deg/sqrt(s) and < 3.5 deg/h bias
# stability, accel ~0.14 mg/sqrt(Hz) and < 0.04 mg bias stability, 400 Hz, pitch/roll 0.5 deg. Factory
# temperature compensation leaves only a small thermal drift. Units: rad/s and m/s^2.
name: vn100
description: "VectorNav VN-100, temperature compensated"
rate_hz: 400
gyro:
  noise_density: 6.11e-5        # 0.0035 deg/sqrt(s)
  bias_turn_on: 2.0e-4          # [rad/s]
  bias_instability: 1.7e-5      # [rad/s] 3.5 deg/h
  bias_time_constant: 300
  bias_random_walk: 5.0e-7
  thermal_amplitude: [2.0e-5, 2.0e-5, 2.0e-5]
  thermal_sine_amplitude: [5.0e-6, 5.0e-6, 5.0e-6]
accel:
  noise_density: 1.37e-3        # 0.14 mg/sqrt(Hz)
  bias_turn_on: 0.01            # [m/s^2]
  bias_instability: 3.9e-4      # [m/s^2] 0.04 mg
  bias_time_constant: 300
  bias_random_walk: 1.0e-5
  thermal_amplitude: [0.010, 0.010, 0.008]
  thermal_sine_amplitude: [0.003, 0.003, 0.002]
thermal:
  time_constant: 150
  sine_period: 240
  amplitude_spread: 0.3
ahrs:
  enabled: true
  tilt_sigma_deg: 0.5
  tilt_time_constant: 30
  accel_coupling: 0.1
  yaw_drift_deg_per_min: 0.5
  yaw_random_walk_deg_per_sqrt_s: 0.01
  random_yaw_offset: true
