# ekf-rio with x-RIO's published defaults, the multi-radar filter of the same code base: every option
# of estimators.ekf_rio with its value and its source. Loading this file yields exactly
# xRioPublishedOptions() (test_ekf_rio checks it). A run config with `published_defaults: auto` (the
# default when a config does not say) runs these values, plus the keys it sets, on a rig with more
# than one radar; config/ekf_rio_published.yaml lists EKF-RIO's, used on one radar.
#
# Sources:
#   [X]  christopherdoer/rio (Doer & Trommer, "x-RIO: Radar Inertial Odometry with Multiple Radar
#        Sensors and Yaw Aiding", Gyroscopy and Navigation 2021), x_rio/config/x_rio_demo_params.yaml
#        at commit e4c6327, the file x_rio/launch/x_rio_demo.launch loads, and the filter and node:
#        x_rio_filter.cpp, x_rio_ros.cpp (iterateRadarTrigger, iterateRadarScan), data_types.h.
#   [XC] x_rio/cfg/cfg_x_rio/x_rio.py: dynamic-reconfigure defaults of keys the params file does
#        not set
#   [R]  christopherdoer/reve radar_ego_velocity_estimator.cpp (6c4d97e), the ego-velocity estimator
#        x_rio calls with C_stab_r; its ODR refinement only runs above min_speed_odr: 4.0 m/s
#   [D]  the EKF-RIO sources of config/ekf_rio_published.yaml, where x_rio does the same
#   [K]  Kim et al. 2025, EKF-RIO-TC (x_rio has no time-offset state)
#   [M]  this repository (no published counterpart)
# The demo launch file also switches altimeter_update on for its recordings and sets b_0_w_z_deg /
# yaw_0_deg for them; the params file's values are kept here.
# Published radar axes are the TI sensor's native x right / y boresight / z up; MRIO's radar frame
# is x boresight / y left / z up (core/conventions.h): x_rio's per-axis values are equal on all axes.
estimator: ekf-rio
estimators:
  ekf_rio:
    published_defaults: x_rio           # [M] these values on any rig
    radar:                              # radar ego-velocity front end, per radar scan
      min_dist: 0.5                     # [X] min_dist [m]
      max_dist: 100.0                   # [X] max_dist [m]
      min_db: 3.0                       # [X] min_db: intensity (SNR, dB) must exceed it
      azimuth_thresh_deg: 60.0          # [X] azimuth_thresh_deg, off boresight
      elevation_thresh_deg: 45.0        # [X] elevation_thresh_deg
      filter_min_z: -1.0                # [X] filter_min_z [m]: the point's z must exceed it
      filter_max_z: 1.0                 # [X] filter_max_z [m]: and be below this
      filter_z_level: true              # [X] that z is C_stab_r p = C_n_b C_b_r p, the point in world
                                        #     axes at the radar (a height band), not the radar's z
      doppler_correction_factor: 1.0    # [R] doppler_velocity_correction_factor (the params file's
                                        #     radar_velocity_correction_factor: 1.0 names no key)
      thresh_zero_velocity: 0.05        # [R] thresh_zero_velocity (params file: thresh_median_zero_velocity: 0.05)
      allowed_outlier_percentage: 0.25  # [X] allowed_outlier_percentage
      sigma_zero_velocity: [0.025, 0.025, 0.025]  # [X] sigma_zero_velocity_* [m/s]
      sigma_offset: [0.05, 0.05, 0.05]            # [X] sigma_offset_radar_* [m/s]
      max_sigma: [0.25, 0.25, 0.25]               # [X] max_sigma_* [m/s]
      use_diagonal_noise: false         # [X] use_diagonal_noise: R is the full least-squares covariance
      max_r_cond: 1000.0                # [X] max_r_cond
      use_ransac: true                  # [X] use_ransac
      outlier_prob: 0.5                 # [X] outlier_prob
      success_prob: 0.99999             # [X] success_prob (N_ransac_points: 3)
      inlier_thresh: 0.15               # [X] inlier_thresh [m/s]
      ransac_seed: 42                   # [M] [R] seeds from std::random_device; fixed for repeatable runs
    standstill:                         # [M] the detector mrio-ekf uses (init_mode: standstill)
      window_s: 0.4
      gyro_std_max: 0.02
      accel_std_max: 0.15
      moving_speed: 0.08
      static_speed: 0.04
      max_rate: 0.005
      max_rate_uncalibrated: 0.05
      radar_memory_s: 0.35
      init_static_s: 0.5                # shortest standstill accepted for initialisation
      accel_shift_max: 0.0              # off: no creep test (mrio-ekf's 0.04 m/s^2), as published
      accel_shift_hold_s: 2.0
    outlier_percentil_radar: 0.05       # [X] chi-square(3) gate at the 95 % quantile (<= 0.001: off)
    outlier_percentil_radar_slow_divisor: 100.0  # [X] x_rio_ros.cpp: at |v_r| <= 0.05 m/s the
                                        #     percentile / 100 ("adaptive threshold, very low on ZUPTs")
    yaw_aiding:                         # [X] yaw_aiding_manhattan_world.cpp, see estimators/README.md
      enabled: true                     # [X] radar_yaw_update: True
      min_snr: 5.0                      # [X] yaw_aiding_min_snr_detection [dB]
      min_dist: 0.25                    # [X] yaw_aiding_min_dist [m]
      max_dist: 3.0                     # [X] yaw_aiding_max_dist [m]
      elevation_thresh_deg: 10.0        # [X] yaw_aiding_ele_thresh_deg: horizontal within it (world)
      min_v_xy: 0.25                    # [X] yaw_aiding_min_v_xy [m/s]: horizontal speed needed
      n_init: 300                       # [X] yaw_aiding_N_init: scans before the angle is sought
      min_n_peak: 60                    # [X] yaw_aiding_min_N_peak
      n_gaussian: 21                    # [X] yaw_aiding_N_gaussian [deg]
      gaussian_sigma: 3.0               # [X] yaw_aiding_gaussian_sigma [deg]
      init_inlier_thresh_deg: 2.0       # [X] yaw_aiding_init_inlier_thresh_deg
      yaw_inlier_thresh_deg: 50.0       # [X] yaw_aiding_yaw_inlier_thresh_deg (>= 45: any detection)
      outlier_percentil: 0.5            # [X] outlier_percentil_radar_yaw: chi-square(1) gate at its median
      sigma_yaw_deg: 3.0                # [X] sigma_radar_yaw_deg
    use_w: true                         # [X] use_w: lever arm omega x l_br in the measurement
    radar_frame_ms: 0.0                 # [XC] radar_frame_ms (not in the params file): the clone at the
                                        #     trigger, omega from the IMU sample there
    clone_timing: imu_sample            # [X] iterateRadarTrigger() clones at an IMU sample within half
                                        #     an interval of the trigger; here the first sample less
                                        #     than one interval before it, as for [D]
    estimate_extrinsics: true           # [XC] estimate_extrinsics (the demo launch file: true)
    estimate_time_offset: false         # [X] no time-offset state; true: the [K] extension
    altimeter_update: false             # [X] altimeter_update (the demo launch file sets true for its
                                        #     recordings, which carry a barometer)
    sigma_altimeter: 5.0                # [X] sigma_altimeter [m]
    init_mode: standstill               # [M] published: fixed (the first T_init of the recording);
                                        #     the fair-comparison exception of issue 4, see notes
    init_duration_s: 10.0               # [X] T_init [s]: fixed period, or the longest standstill used
    calib_gyro: true                    # [X] calib_gyro
    g_n: 9.81                           # [X] g_n [m/s^2]
    b_0_a: [0.0, 0.0, 0.0]              # [X] b_0_a_* [m/s^2]
    b_0_w_deg: [0.0, 0.0, 0.0]          # [X] b_0_w_*_deg [deg/s]
    t_d_0: 0.0                          # [K] t_d_0 [s]
    b_0_alt: 0.0                        # [X] b_0_alt [m] ([D]: b_alt starts at the mean reading)
    sigma_p: 0.0                        # [X] sigma_p [m]
    sigma_v: 0.0                        # [X] sigma_v [m/s]
    sigma_roll_pitch_deg: 2.0           # [X] sigma_roll_pitch_deg
    sigma_yaw_deg: 0.0                  # [X] sigma_yaw_deg
    sigma_b_a: 0.1                      # [X] sigma_b_a [m/s^2]
    sigma_b_w_deg: 0.000003             # [X] sigma_b_w_deg [deg/s]
    sigma_l_b_r: [0.0151, 0.0151, 0.0151]  # [X] sigma_l_b_r_* [m]
    sigma_eul_b_r_deg: [0.15, 0.15, 0.15]  # [X] sigma_eul_b_r_{roll,pitch,yaw}_deg
    sigma_t_d: 0.05                     # [K] sigma_t_d [s]
    sigma_b_alt: 0.0                    # [X] sigma_b_alt [m]
    noise_psd_a: 0.03                   # [X] noise_psd_a [m/s^2/sqrt(Hz)]
    noise_psd_w_deg: 0.2                # [X] noise_psd_w_deg [deg/s/sqrt(Hz)]
    noise_psd_b_a: 0.00001              # [X] noise_psd_b_a (psd^2 / dt per IMU sample, data_types.h getQ)
    noise_psd_b_w_deg: 0.000005         # [X] noise_psd_b_w_deg (likewise)
    noise_psd_t_d: 0.000005             # [K] noise_psd_t_d (likewise)
    noise_psd_b_alt: 0.00001            # [X] noise_psd_b_alt [m] (likewise)
    static_accel_thresh: 0.15           # [K] time offset frozen while static (no time offset here)
    static_gyro_thresh: 0.015           # [K]
    max_imu_gap_s: 0.1                  # [M] longer IMU gaps are counted in the run summary
