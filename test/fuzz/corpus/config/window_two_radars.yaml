estimator: mrio-window
input:
  imu_topic: /imu/data
  ground_truth_topic: ""
imu:
  T_bi: {translation: [0.05, -0.03, 0.18], rotation_xyzw: [0, 0, -0.7071067812, 0.7071067812]}
radars:
  - topic: /radar_front/points
    T_br: {translation: [0.3, 0, 0.3], rotation_xyzw: [0, 0, 0, 1]}
    filter: {inner_radius: 0.3, outer_radius: 10}
  - topic: /radar_left/points
    time_offset_s: 0.01
    T_br: {translation: [0, 0.25, 0.3], rotation_xyzw: [0, 0, 0.7071067812, 0.7071067812]}
estimators:
  mrio_window:
    window_s: 1.5
    robust_loss: huber
  mrio_ekf:
    stage2: {mode: 2d}
map: {enabled: false}
