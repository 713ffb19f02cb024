# The shared real recording (ROS 1 bag from the ekf_rio demo datasets): one TI IWR6843AOP radar
# and an ADIS16448 IMU on a handheld rig. Its clouds carry stamp 0 and no frame_id, so the scan
# time comes from the trigger topic (same seq) and the extrinsic is the published calibration
# (calib_ti_mmwave_rospkg_dataset.yaml: l_b_r_*, q_b_r_*, radar -> body). That calibration is
# for the sensor's native frame (x right, y boresight, z up) while ti_mmwave_rospkg publishes
# x boresight, y left; T_br below is q_b_r composed with that axis swap (native = (-y, x, z)).
# Checked by physics: with it the path is 23.9 m and the IMU agrees with the radar; with the raw
# q_b_r the radar velocity is rotated 90 deg and the path comes out 130 m.
input:
  imu_topic: /sensor_platform/imu
  ground_truth_topic: ""
  pressure_topic: /sensor_platform/baro   # sensor_msgs/FluidPressure, ~51 Hz (mrio-ekf, mrio-window, ekf-rio)
body_frame: base_link
imu:
  frame_id: base_link   # the IMU defines the body frame on this rig
radars:
  - name: right
    topic: /ti_mmwave/radar_scan_pcl
    trigger_topic: /sensor_platform/radar_right/trigger
    doppler_field: velocity
    # time_offset_s: 0.09768   # pairs each scan with the next trigger, as the published EKF-RIO
    #                          # node does on this bag: ekf-rio then ends where it does (0.156 m)
    T_br:
      translation: [0.03, 0.03, -0.06]
      rotation_xyzw: [-0.918681230966, 0.386946837458, 0.071757109422, 0.033880048171]
    filter:
      inner_radius: 0.25
      outer_radius: 10.0
estimator: mrio-ekf
estimators:
  mrio_window:
    # The radar's pitch (about its own y axis) calibrated online, from a 1 deg start prior. Without
    # the barometer every estimator drifts 1.3 m down over this 24 m walk: the radar reads a climb,
    # as a radar pitched by ~3 deg does; ekf-rio's online calibration moves the pitch the same way.
    # Off by default (estimators/README.md, session 24).
    radar_rotation_sigma: [0.0, 0.0175, 0.0]
  mrio_ekf:
    stage2:
      mode: 3d   # handheld: the rig pitches and rolls
  ekf_rio:
    # The published EKF-RIO's launch file for this recording (rio ekf_rio/launch/
    # ti_mmwave_ekf-rio_rosbag.launch) sets its initial yaw-rate bias; the static calibration refines it.
    b_0_w_deg: [0.0, 0.0, -0.05]
map:
  voxel_size: 0.1
