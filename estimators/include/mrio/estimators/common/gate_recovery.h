#pragma once
// What a filter does with gated measurements. A run of rejections means the filter, not the
// sensor, is off, but only if the rejected measurements agree with each other: scattered ones (a
// turn on the spot that leaves mostly people and ghosts after clutter removal) mean the sensor is.
#include <Eigen/Core>

namespace mrio {

template <int N>
class GateRecovery {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  /// A gated measurement (z, R): true when it must be taken anyway (more than `max_in_row`
  /// rejections in a row, and it agrees with the previous rejected one at `agree_chi2`).
  bool forceRejected(const Vec& z, const Mat& R, int max_in_row, double agree_chi2) {
    const bool agrees = rejected_ > 0 && (z - z_).dot((R + R_).ldlt().solve(z - z_)) <= agree_chi2;
    z_ = z;
    R_ = R;
    ++rejected_;
    return rejected_ > max_in_row && agrees;
  }
  void accepted() { rejected_ = 0; }

 private:
  int rejected_ = 0;  ///< rejections since the last accepted measurement
  Vec z_ = Vec::Zero();
  Mat R_ = Mat::Identity();
};

}  // namespace mrio
