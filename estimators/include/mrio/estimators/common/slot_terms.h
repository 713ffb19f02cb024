#pragma once
// What the MRIO front end applied at one radar slot besides its state update: the terms a back end
// (mrio-window) turns into factors of its own. Written once and carried unchanged from
// MrioEkf::SlotRecord into the window's SlotInput.

namespace mrio {

struct SlotTerms {
  double silent_sigma = 0.0;  ///< > 0: every radar came back empty, v_b = 0 with this sigma [m/s]
  /// > 0: at a standstill, the gyro's per-sample scatter the front end's zero-rate term uses [rad/s]
  double zero_rate_sample_sigma = 0.0;
  /// IMU quiet and the radar not moving: the gyro may calibrate here, even while the robot still
  /// rolls to a stop and takes no zero velocity yet (the state's is_static).
  bool quiet = false;
  /// [s] while quiet: how long the front end's detector had seen the rig still, so a back end whose
  /// first slot falls inside a standstill knows it began before that slot (the recording's start).
  double standstill_age_s = 0.0;
  /// > 0: the barometric height Stage II took at this slot, baro_z [m], with this sigma [m]
  double baro_sigma = 0.0;
  double baro_z = 0.0;
  /// Stage II's barometer offset b_h exists from the slot the reference was taken: its estimate at
  /// this slot, and the reference's own sigma (a back end's start prior).
  bool baro_started = false;
  double baro_offset = 0.0;
  double baro_reference_sigma = 0.0;
  /// > 0: the ground-robot constraint Stage II took here, v_b.y = 0 / v_b.z = 0 with this sigma [m/s]
  double nonholonomic_lateral_sigma = 0.0;
  double nonholonomic_vertical_sigma = 0.0;
};

}  // namespace mrio
