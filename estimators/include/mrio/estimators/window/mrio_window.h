#pragma once
// `mrio-window` = the MRIO EKF front end + the Ceres sliding-window back end. The front end runs
// on every measurement and gives the real-time output; every radar slot becomes a window slot
// initialised from the front end, and each slot leaves the window smoothed (output `smoothed`).
// Outputs: real-time ones in time order, smoothed ones in time order, interleaved.
// `mrio-batch` is the same with WindowOptions::batch: after the recording, every slot in one problem,
// initialised from the fixed-lag smoother; its smoothed outputs all come at the end.
#include <optional>
#include <vector>

#include "mrio/estimators/common/estimator_base.h"
#include "mrio/estimators/common/imu_frontend.h"
#include "mrio/estimators/mrio_ekf/mrio_ekf.h"
#include "mrio/estimators/window/sliding_window.h"
#include "mrio/estimators/window/window_options.h"

namespace mrio {

class MrioWindow : public EstimatorBase {
 public:
  MrioWindow(const WindowOptions& options, const Rig& rig);  ///< throws on invalid options
  std::string name() const override { return batch_ ? "mrio-batch" : "mrio-window"; }
  bool emitsSmoothed() const override { return true; }
  void addImu(const ImuSample& imu) override;
  void addRadarScan(const RadarScan& scan) override;
  void addPressure(const PressureSample& pressure) override { front_.addPressure(pressure); }
  void finish() override;
  const RunStats& stats() const override;
  std::vector<std::string> notes() const override;

  const SlidingWindow& window() const { return window_; }
  const MrioEkf& frontEnd() const { return front_; }

 private:
  /// Passes the front end's new outputs through as real-time and turns its slots into window slots.
  void collectFrontEnd();
  void emitSmoothed(std::vector<SmoothedSlot>&& slots);
  NavState initialGuess(const NavState& front_end_state) const;

  Rig rig_;
  MrioEkf front_;
  ImuFrontend imu_frontend_;
  std::optional<BodyImu> last_imu_;
  std::vector<BodyImu> imu_since_slot_;          ///< body IMU samples since the newest window slot
  std::optional<NavState> last_front_end_slot_;  ///< the front end's state at the newest window slot
  WindowOptions window_options_;                 ///< as given (the fixed-lag smoother's caps, for its note)
  SlidingWindow window_;
  /// batch: every slot as it entered the window, and the fixed-lag smoother's states (guesses).
  struct BatchSlot {
    SlotInput input;
    std::vector<BodyImu> imu;
  };
  bool batch_ = false;
  WindowOptions batch_options_;
  std::vector<BatchSlot> batch_slots_;
  std::vector<NavState> fixed_lag_states_;
  std::optional<double> batch_solve_s_;
  void solveBatch();
  std::vector<double> known_bin_;  ///< Doppler bin seen per radar (0: none yet)
  std::vector<char> zero_seen_;    ///< a zero-Doppler point seen per radar (zero_bin: auto)
  RunStats filter_stats_;          ///< point rejects, already counted by the front end
  mutable RunStats merged_stats_;
};

}  // namespace mrio
