#pragma once
// Barometric height for the filters: pressure readings become heights relative to a reference
// taken when the filter initialises (the odometry origin's height is 0), averaged over each radar
// slot. Optional input: used only when the run names a pressure topic.
#include <cstdint>
#include <deque>
#include <optional>
#include <string>

#include "mrio/core/options_visitor.h"
#include "mrio/core/types.h"

namespace mrio {

/// Height [m] of a pressure reading above the level where the pressure is `reference_pa`, by the
/// isothermal barometric formula of the standard atmosphere (15 C; 1 hPa is ~8.4 m near sea level).
double pressureHeight(double pressure_pa, double reference_pa = 101325.0);

struct BaroOptions {
  bool enabled = true;  ///< fuse the readings of input.pressure_topic when the run has one
  /// [m] one reading's white height noise (MEMS barometers: 0.1-1 m at 50 Hz; the shared bag's
  /// ADIS16448 0.93 m). The slow wander is the filters' offset random walk (stage2.baro_offset_walk).
  double reading_sigma = 1.0;
  /// [m] floor of a slot's averaged sigma: readings a few ms apart are not independent (the rig's
  /// own airflow, vibration), so many of them in one slot are not worth their count.
  double slot_sigma_min = 0.1;
  double reference_s = 2.0;  ///< [s] readings before the initialisation averaged into the reference
  double gate_chi2 = 10.83;  ///< 1 dof, p = 0.001; <= 0 off
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, BaroOptions& o);

/// One slot's barometric height.
struct BaroHeight {
  double z = 0.0;      ///< [m] world height of the body (reference: the odometry origin)
  double sigma = 0.0;  ///< [m]
  int readings = 0;
};

class BaroAltimeter {
 public:
  explicit BaroAltimeter(const BaroOptions& options) : options_(options) {}
  bool enabled() const { return options_.enabled; }
  /// Buffers a reading; false (and dropped) when not finite and positive.
  bool add(const PressureSample& p);
  /// At the filter's initialisation at time t with the body at height z_body: the readings of the
  /// last reference_s up to t set the reference. False when there were none (then the first slot
  /// with readings sets it).
  bool setReference(Timestamp t, double z_body);
  bool referenced() const { return referenced_; }
  /// The reference's mean pressure was outside kPlausiblePa (a driver publishing hPa or kPa where
  /// sensor_msgs/FluidPressure says Pa): no heights are produced.
  bool implausible() const { return implausible_; }
  double referencePressure() const { return reference_pa_; }
  /// [Pa] surface pressures on Earth: the top of Everest is ~33 kPa, the deepest mines ~120 kPa.
  static constexpr double kPlausibleMinPa = 20000.0, kPlausibleMaxPa = 130000.0;
  int referenceReadings() const { return reference_readings_; }
  /// [m] the reference's own error: the readings' white noise averaged (a filter's initial offset sigma)
  double referenceSigma() const;
  /// The readings stamped up to t not taken yet, averaged. None when there are none, when they
  /// set the reference (at z_body) instead, or when the reference was implausible.
  std::optional<BaroHeight> take(Timestamp t, double z_body);
  std::int64_t dropped() const { return dropped_; }

 private:
  BaroOptions options_;
  std::deque<PressureSample> pending_;
  double reference_height_ = 0.0;  ///< pressureHeight() of the origin
  double reference_pa_ = 0.0;      ///< mean pressure of the reference readings
  bool referenced_ = false;
  bool implausible_ = false;
  int reference_readings_ = 0;
  std::int64_t dropped_ = 0;  ///< readings lost to the buffer bound (no slots for a long while)
};

}  // namespace mrio
