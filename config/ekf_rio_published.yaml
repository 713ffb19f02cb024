# ekf-rio with the published defaults: every option of estimators.ekf_rio with its value and its
# source. Loading this file yields exactly the struct defaults (test_ekf_rio_config checks it), so
# it documents the code and cannot drift from it. Use it as a run config (`mrio run BAG -c
# config/ekf_rio_published.yaml`) or copy the estimators section into a rig's config.
#
# Sources:
#   [D]  christopherdoer/rio (Doer & Trommer, ENC 2020), ekf_rio/config/ekf_rio_default.yaml at
#        commit 9d57b3cbeefdfc157cd5fbcf9ebca92ed72b9827, the version the TI demo launch file
#        (ekf_rio/launch/ti_mmwave_ekf-rio_rosbag.launch, same commit) loads; the filter from
#        ekf_rio_filter.cpp (dcf0bc9), ekf_rio_ros.cpp (initImu, iterate; c62c027) and
#        baro_altimeter.h. (The older 18bf30d default file differs in sigma_b_alt, noise_psd_b_alt,
#        sigma_eul_b_r_*, max_sigma_y, outlier_prob and success_prob, and its ekf_rio_ros.cpp
#        never fills the barometer start-up average.)
#   [C]  christopherdoer/rio, demo_datasets/*/calib_*.yaml (both published calibrations say the same)
#   [R]  christopherdoer/reve, radar_ego_velocity_estimator/src/radar_ego_velocity_estimator.cpp
#        (6c4d97e), the ego-velocity estimator ekf_rio uses at 9d57b3c. Its ODR refinement (use_odr:
#        True) is not reproduced: it only runs above min_speed_odr: 4.0 m/s with more than 10
#        inliers (the shared handheld bag stays below 1.7 m/s). use_cholesky_instead_of_bdcsvd only
#        picks the linear solver.
#   [K]  Kim et al. 2025, EKF-RIO-TC: ekf_rio_tc/config/*/..._param.yaml and ekf_rio_filter.cpp
#   [X]  christopherdoer/rio x_rio/config/x_rio_demo_params.yaml (commit e4c6327): the values of
#        x-RIO's yaw aid, which EKF-RIO does not have (off here)
#   [M]  this repository (no published counterpart)
# Published radar axes are the TI sensor's native x right / y boresight / z up; MRIO's radar frame
# is x boresight / y left / z up (core/conventions.h), so *_x / *_y values swap places below.
estimator: ekf-rio
estimators:
  ekf_rio:
    published_defaults: ekf_rio         # [M] these values (auto, a run config's default: x-RIO's,
                                        #     config/x_rio_published.yaml, on more than one radar)
    radar:                              # radar ego-velocity front end, per radar scan
      min_dist: 0.25                    # [D] min_dist [m]
      max_dist: 100.0                   # [D] max_dist [m]
      min_db: 3.0                       # [D] min_db: intensity (SNR, dB) must exceed it
      azimuth_thresh_deg: 60.0          # [D] azimuth_thresh_deg, off boresight
      elevation_thresh_deg: 60.0        # [D] elevation_thresh_deg
      filter_min_z: -3.0                # [D] filter_min_z [m]: radar-frame z must exceed it
      filter_max_z: 3.0                 # [D] filter_max_z [m]: and be below this
      filter_z_level: false             # [R] that z is the radar frame's (ekf_rio passes no C_stab_r)
      doppler_correction_factor: 1.0    # [D] radar_velocity_correction_factor
      thresh_zero_velocity: 0.05        # [D] thresh_zero_velocity [m/s]
      allowed_outlier_percentage: 0.25  # [D] allowed_outlier_percentage: zero velocity when the
                                        #     (1 - p) quantile of |Doppler| is below the threshold
      sigma_zero_velocity: [0.025, 0.025, 0.025]  # [D] sigma_zero_velocity_{y,x,z} [m/s]
      sigma_offset: [0.025, 0.05, 0.05]           # [D] sigma_offset_radar_{y,x,z} [m/s]; [R] its square
                                                  #     is added to each axis' variance
      max_sigma: [0.2, 0.2, 0.2]                  # [D] max_sigma_{y,x,z} [m/s]: [R] a least-squares
                                                  #     sigma (before the offset) not below it: rejected
      use_diagonal_noise: true          # [D] ekf_rio_ros.cpp takes reve's per-axis sigmas, so R is diagonal
      max_r_cond: 1000.0                # [D] max_r_cond (= the 1e3 [R] hard-codes for H^T H)
      use_ransac: true                  # [D] use_ransac
      outlier_prob: 0.4                 # [D] outlier_prob
      success_prob: 0.9999              # [D] success_prob (N_ransac_points: 3; [R] truncates
                                        #     the iteration count to 37, here it rounds up: 38)
      inlier_thresh: 0.15               # [D] inlier_thresh [m/s]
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
    outlier_percentil_radar: 0.05       # [D] chi-square(3) gate at the 95 % quantile (<= 0.001: off)
    outlier_percentil_radar_slow_divisor: 1.0  # [D] the same gate at |v_r| <= 0.05 m/s (x_rio: 100)
    yaw_aiding:                         # x-RIO's Manhattan-world yaw aid; EKF-RIO has none
      enabled: false                    # [D] (x_rio: radar_yaw_update: True); the values below are
                                        #     x_rio_demo_params.yaml's ([X] of x_rio_published.yaml)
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
    use_w: true                         # [D] use_w: lever arm omega x l_br in the measurement
    radar_frame_ms: 18.5                # [C] radar_frame_ms: clone at trigger + half the frame
    clone_timing: imu_sample            # [D] ekf_rio_ros.cpp iterate(): the clone is taken at the
                                        #     first IMU sample with |t - trigger - frame / 2| < dt,
                                        #     up to one sample early (exact: propagated to that time)
    estimate_extrinsics: true           # [D] EKF-RIO calibrates l_b_r and q_b_r online
    estimate_time_offset: false         # [D] has no time-offset state; true: the [K] extension
                                        #     (use_temp_calib: True there)
    altimeter_update: true              # [D] altimeter_update: pressure as the negative height
                                        #     h_neg = b_alt - p_z, applied once the filter time
                                        #     reaches the reading, no gate
    sigma_altimeter: 5.0                # [D] sigma_altimeter [m]
    init_mode: standstill               # [M] published: fixed (the first T_init of the recording);
                                        #     the fair-comparison exception of issue 4, see notes
    init_duration_s: 10.0               # [D] T_init [s]: fixed period, or the longest standstill used
    calib_gyro: true                    # [D] calib_gyro
    g_n: 9.81                           # [D] g_n [m/s^2]
    b_0_a: [0.0, 0.0, 0.0]              # [D] b_0_a_* [m/s^2]
    b_0_w_deg: [0.0, 0.0, 0.0]          # [D] b_0_w_*_deg [deg/s] (the TI demo launch file sets z to
                                        #     -0.05: end yaw -1.6 deg on the shared bag, not -3.0)
    t_d_0: 0.0                          # [K] t_d_0 [s]
    b_0_alt: 0.0                        # [D] b_0_alt [m], read but never applied there: b_alt
                                        #     starts at the mean reading before initialisation
                                        #     ([M] added to it; [M] without a reading then, the
                                        #     first one after sets it)
    sigma_p: 0.0                        # [D] sigma_p [m]
    sigma_v: 0.0                        # [D] sigma_v [m/s]
    sigma_roll_pitch_deg: 0.0           # [D] sigma_roll_pitch_deg
    sigma_yaw_deg: 0.0                  # [D] sigma_yaw_deg
    sigma_b_a: 0.02                     # [D] sigma_b_a [m/s^2]
    sigma_b_w_deg: 0.000003             # [D] sigma_b_w_deg [deg/s]
    sigma_l_b_r: [0.01, 0.01, 0.01]     # [D] sigma_l_b_r_* [m]
    sigma_eul_b_r_deg: [0.25, 0.25, 0.25]  # [D] sigma_eul_b_r_{roll,pitch,yaw}_deg
    sigma_t_d: 0.05                     # [K] sigma_t_d [s]
    sigma_b_alt: 0.1                    # [D] sigma_b_alt [m]
    noise_psd_a: 0.03                   # [D] noise_psd_a [m/s^2/sqrt(Hz)]
    noise_psd_w_deg: 0.2                # [D] noise_psd_w_deg [deg/s/sqrt(Hz)]
    noise_psd_b_a: 0.00001              # [D] noise_psd_b_a (applied as psd^2 / dt per IMU sample, as [D]'s filter)
    noise_psd_b_w_deg: 0.00001          # [D] noise_psd_b_w_deg (likewise)
    noise_psd_t_d: 0.000005             # [K] noise_psd_t_d (likewise)
    noise_psd_b_alt: 0.000001           # [D] noise_psd_b_alt [m] (likewise)
    static_accel_thresh: 0.15           # [K] ekf_rio_filter.cpp propagate(): |a_hat - g| < 0.15 m/s^2 and
    static_gyro_thresh: 0.015           # [K] |w_hat| < 0.015 rad/s: static; [M] or the standstill detector
                                        #     says static: time offset frozen (no noise, no update)
    max_imu_gap_s: 0.1                  # [M] longer IMU gaps are counted in the run summary
