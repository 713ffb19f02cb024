# The paper's six-radar rig on a Pioneer 3-AT-sized rover (Fig. 3): R1-R4 (front, left, rear, right)
# in one horizontal plane at the edges of the ~0.5 x 0.4 m body, R5/R6 facing front and rear tilted
# 45 deg up to see the roof. Usable as a run config (`mrio run --config`) and as the simulator's rig.
# Frames: base_link x forward, y left, z up, 0.12 m above the floor (radars ~0.35 m above it).
# Radar frames follow ti_mmwave_rospkg: x boresight, y left, z up.
# The IMU sits upside down (180 deg about x, as flight controllers often do) with a lever arm, so an
# estimator that ignores T_bi sees gravity pointing down and a wrong lever-arm acceleration.
body_frame: base_link
imu:
  frame_id: imu_link
  T_bi:
    translation: [-0.06, 0.04, 0.21]
    rotation_xyzw: [1.0, 0.0, 0.0, 0.0]
radars:
  - name: front        # R1
    topic: /radar_front/points
    frame_id: radar_front
    T_br:
      translation: [0.25, 0.05, 0.23]
      rotation_xyzw: [0.0, 0.0, 0.0, 1.0]
  - name: left         # R2, yaw +90 deg
    topic: /radar_left/points
    frame_id: radar_left
    T_br:
      translation: [0.02, 0.20, 0.23]
      rotation_xyzw: [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]
  - name: rear         # R3, yaw 180 deg
    topic: /radar_rear/points
    frame_id: radar_rear
    T_br:
      translation: [-0.25, -0.05, 0.23]
      rotation_xyzw: [0.0, 0.0, 1.0, 0.0]
  - name: right        # R4, yaw -90 deg
    topic: /radar_right/points
    frame_id: radar_right
    T_br:
      translation: [-0.02, -0.20, 0.23]
      rotation_xyzw: [0.0, 0.0, -0.7071067811865476, 0.7071067811865476]
  - name: front_up     # R5, pitched 45 deg up: boresight (cos 45, 0, sin 45)
    topic: /radar_front_up/points
    frame_id: radar_front_up
    T_br:
      translation: [0.18, 0.0, 0.36]
      rotation_xyzw: [0.0, -0.3826834323650898, 0.0, 0.9238795325112867]
  - name: rear_up      # R6, yaw 180 deg then 45 deg up: boresight (-cos 45, 0, sin 45)
    topic: /radar_rear_up/points
    frame_id: radar_rear_up
    T_br:
      translation: [-0.18, 0.0, 0.36]
      rotation_xyzw: [0.3826834323650898, 0.0, 0.9238795325112867, 0.0]
