#pragma once
// The true IMU biases a simulator writes beside its bag (`mrio sim`: FILE.json; the second simulator,
// tools/scripts/independent_sim.py: FILE.truth.json), and how far an estimator's
// bias.csv is from them: the bias figures `mrio compare` prints for simulated runs.
#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "mrio/core/types.h"

namespace mrio {

struct TrueBiasHistory {
  Timestamp t0 = 0;                      ///< the run's time origin (t_s counts from it)
  std::vector<double> t_s;               ///< [s]
  std::vector<Eigen::Vector3d> accel_i;  ///< [m/s^2] IMU frame
  std::vector<Eigen::Vector3d> gyro_i;   ///< [rad/s] IMU frame
  Eigen::Matrix3d R_bi = Eigen::Matrix3d::Identity();
};

/// Reads the sidecar; nullopt (with the reason in `error`) when it is missing or not one of ours.
std::optional<TrueBiasHistory> readSimSidecar(const std::string& json_path, std::string* error = nullptr);
/// The same from the sidecar's text; `name` stands for the file in the error.
std::optional<TrueBiasHistory> readSimSidecarText(const std::string& text, const std::string& name,
                                                  std::string* error = nullptr);

struct BiasErrors {
  double accel_rms = 0.0;  ///< [m/s^2] RMS of |estimated - true| (body frame)
  double gyro_rms = 0.0;   ///< [rad/s]
  int samples = 0;
};

/// Over the rows of an estimator's bias.csv later than `after_s` into the run, the truth linearly
/// interpolated; nullopt when no row qualifies. Throws std::runtime_error naming the file and line
/// on a malformed row.
std::optional<BiasErrors> biasErrors(const std::string& bias_csv, const TrueBiasHistory& truth,
                                     double after_s);

}  // namespace mrio
