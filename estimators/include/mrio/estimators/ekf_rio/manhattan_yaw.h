#pragma once
// x-RIO's yaw aiding (Doer & Trommer 2021, x_rio yaw_aiding_manhattan_world.cpp): in a building
// whose walls meet at right angles, close horizontal radar detections lie along its axes. After
// yaw_aiding_N_init scans of such detections, a histogram of their world azimuths modulo 90 deg
// gives the axes' angle gamma; from then on, per radar scan, the detection whose azimuth is closest
// to an axis is taken to lie on it, which measures the yaw: yaw_m = gamma - azimuth in the levelled
// body frame (mod 90 deg, the branch nearest the filter's yaw).
#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "mrio/core/options_visitor.h"

namespace mrio {

/// Defaults are x_rio_demo_params.yaml's (yaw_aiding_*; enabled there as radar_yaw_update: True).
struct ManhattanYawOptions {
  bool enabled = false;                 ///< radar_yaw_update (EKF-RIO has none)
  double min_snr = 5.0;                 ///< [dB] yaw_aiding_min_snr_detection
  double min_dist = 0.25;               ///< [m] yaw_aiding_min_dist
  double max_dist = 3.0;                ///< [m] yaw_aiding_max_dist
  double elevation_thresh_deg = 10.0;   ///< yaw_aiding_ele_thresh_deg: world elevation within it
  double min_v_xy = 0.25;               ///< [m/s] yaw_aiding_min_v_xy: horizontal speed needed
  int n_init = 300;                     ///< yaw_aiding_N_init: scans before gamma is sought
  int min_n_peak = 60;                  ///< yaw_aiding_min_N_peak: histogram peak needed
  int n_gaussian = 21;                  ///< yaw_aiding_N_gaussian: kernel taps [deg]
  double gaussian_sigma = 3.0;          ///< [deg] yaw_aiding_gaussian_sigma
  double init_inlier_thresh_deg = 2.0;  ///< yaw_aiding_init_inlier_thresh_deg: refines gamma
  double yaw_inlier_thresh_deg = 50.0;  ///< yaw_aiding_yaw_inlier_thresh_deg (>= 45: any detection)
  double outlier_percentil = 0.5;       ///< outlier_percentil_radar_yaw: chi-square(1) gate
  double sigma_yaw_deg = 3.0;           ///< sigma_radar_yaw_deg
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, ManhattanYawOptions& o);

class ManhattanYawAid {
 public:
  struct Detection {
    Eigen::Vector3d p_r;  ///< radar frame
    double snr = 0.0;
  };
  explicit ManhattanYawAid(const ManhattanYawOptions& options);  ///< throws if invalid

  /// One scan's ego-velocity inliers with the clone's attitude and velocity and the radar's current
  /// extrinsic rotation: the yaw measurement [rad], once gamma is known and a detection qualifies.
  std::optional<double> measure(int radar_id, const std::vector<Detection>& inliers,
                                const Eigen::Matrix3d& R_wb, const Eigen::Vector3d& v_w,
                                const std::vector<Eigen::Matrix3d>& R_br_by_radar);

  bool initialized() const { return initialized_; }
  double manhattanAngle() const { return gamma_; }  ///< [rad], in [-pi/4, pi/4)
  int initScans() const { return n_init_scans_; }

 private:
  struct Candidate {
    int radar_id;
    Eigen::Vector3d p_r;
    Eigen::Matrix3d R_wb;
  };
  /// The detections that qualify (world directions of their rotation-only body vectors; their
  /// radar-frame positions into kept_p_r if given), or none when the robot is too slow.
  std::optional<std::vector<Eigen::Vector3d>> filtered(const std::vector<Detection>& inliers,
                                                       const Eigen::Matrix3d& R_wb,
                                                       const Eigen::Vector3d& v_w,
                                                       const Eigen::Matrix3d& R_br,
                                                       std::vector<Eigen::Vector3d>* kept_p_r) const;
  void tryInitialize(const std::vector<Eigen::Matrix3d>& R_br_by_radar);

  static constexpr std::size_t kMaxCandidates = 20000;
  ManhattanYawOptions options_;
  bool initialized_ = false;
  double gamma_ = 0.0;
  int n_init_scans_ = 0;
  std::vector<Candidate> candidates_;
  Eigen::VectorXd kernel_;
};

}  // namespace mrio
