#pragma once
// `ekf-rio`: a re-implementation of the published EKF-RIO baseline.
//   Doer & Trommer, "An EKF Based Approach to Radar Inertial Odometry" / "Radar Inertial Odometry
//   with Online Calibration" (ENC 2020): error-state EKF, 3D strapdown at IMU rate; state
//   position, velocity, attitude, accelerometer and gyro biases and each radar's extrinsic
//   (translation, rotation) calibrated online; a stochastic clone of the navigation state at the
//   radar scan time, updated with the 3D radar ego velocity (RANSAC + least squares) behind a
//   chi-square gate, then marginalised; initialised on a static IMU period (roll and pitch from
//   gravity, gyro bias from the mean). A barometric altimeter (the published default
//   altimeter_update): pressure as a negative relative height, h_neg = b_alt - p_z, with a
//   barometer-offset state b_alt started at the mean reading of the initial period, no gate.
//   Kim et al. 2025 (EKF-RIO-TC), optional (estimate_time_offset, off by default as in Doer &
//   Trommer's filter): an IMU-radar time-offset state per radar with its Jacobian, frozen (no
//   process noise, no update) while the IMU says static.
// Every default is the published one (rio commit 9d57b3c, the version its TI demo launch file
// runs); config/ekf_rio_published.yaml lists each with its source. xRioPublishedOptions() holds
// those of x-RIO, the multi-radar filter of the same code base, which a run config uses on more
// than one radar (config/x_rio_published.yaml).
// One exception, documented: by default the initial static period is the standstill detected in
// the data (up to init_duration_s), not a fixed first init_duration_s of the recording.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "mrio/core/options_visitor.h"
#include "mrio/estimators/common/estimator_base.h"
#include "mrio/estimators/common/imu_frontend.h"
#include "mrio/estimators/common/motion_confirmation.h"
#include "mrio/estimators/common/standstill_detector.h"
#include "mrio/estimators/ekf_rio/ekf_rio_model.h"
#include "mrio/estimators/ekf_rio/manhattan_yaw.h"
#include "mrio/estimators/estimator.h"

namespace mrio {

struct EkfRioOptions {
  /// Which published filter's defaults these options hold: "ekf_rio" (EKF-RIO, ENC 2020: the
  /// values below) or "x_rio" (x-RIO, the multi-radar filter of the same code base:
  /// xRioPublishedOptions()). In a run config, "auto" (its default) takes x_rio's on a rig with
  /// more than one radar; the config's keys apply on top of either (estimatorSettingsFor).
  std::string published_defaults = "ekf_rio";
  EkfRioRadarOptions radar;
  /// The detector mrio-ekf uses (init_mode "standstill"), without its creep test: the published
  /// filters judge standstill by their own IMU thresholds only.
  StandstillOptions standstill = [] {
    StandstillOptions s;
    s.accel_shift_max = 0.0;
    return s;
  }();

  // Radar measurement model
  double outlier_percentil_radar = 0.05;  ///< chi-square gate at its (1 - p) quantile; <= 0.001 off
  /// For a radar velocity of at most 0.05 m/s (a zero-velocity update among them) the gate's
  /// percentile is divided by this: 1 in ekf_rio; x_rio's 100 ("adaptive threshold, very low on
  /// ZUPTs") lets nearly every standstill update through. No gate at all when the main one is off.
  double outlier_percentil_radar_slow_divisor = 1.0;
  /// x-RIO's Manhattan-world yaw measurement from close horizontal detections (off in EKF-RIO).
  ManhattanYawOptions yaw_aiding;
  bool use_w = true;             ///< lever arm omega x l_br in the measurement
  double radar_frame_ms = 18.5;  ///< radar frame length: the clone is at stamp + half of it
  /// When the clone is taken: "imu_sample", as the published node, at the first IMU sample less
  /// than one sample interval before stamp + frame / 2 (so up to one interval early); "exact",
  /// propagated to that time.
  std::string clone_timing = "imu_sample";
  bool estimate_extrinsics = true;  ///< online extrinsic calibration (EKF-RIO)
  /// Online temporal calibration: the Kim et al. extension (EKF-RIO-TC use_temp_calib), off in
  /// the Doer & Trommer filter the comparison reproduces.
  bool estimate_time_offset = false;

  // Barometric altimeter (input PressureSample; ekf_rio's topic_baro_altimeter)
  bool altimeter_update = true;  ///< fuse the barometer (h_neg = b_alt - p_z), ungated
  double sigma_altimeter = 5.0;  ///< [m] sigma of h_neg (the reading's own variance is not used)

  // Initialisation
  std::string init_mode = "standstill";  ///< "standstill" (detected) or "fixed" (first init_duration_s)
  double init_duration_s = 10.0;         ///< T_init
  bool calib_gyro = true;                ///< gyro bias = mean gyro of the static period (+ b_0_w)
  double g_n = 9.81;                     ///< [m/s^2] gravity
  Eigen::Vector3d b_0_a = Eigen::Vector3d::Zero();      ///< [m/s^2] initial accelerometer bias
  Eigen::Vector3d b_0_w_deg = Eigen::Vector3d::Zero();  ///< [deg/s] initial gyro bias (offset)
  double t_d_0 = 0.0;                                   ///< [s] initial time offset (all radars)
  /// [m] added to the barometer offset the initial readings set (their mean negative height over
  /// the initial period; without one, the first reading after it). Published: read, never applied.
  double b_0_alt = 0.0;

  // Initial uncertainty (1 sigma)
  double sigma_p = 0.0;
  double sigma_v = 0.0;
  double sigma_roll_pitch_deg = 0.0;
  double sigma_yaw_deg = 0.0;
  double sigma_b_a = 0.02;
  double sigma_b_w_deg = 0.000003;
  Eigen::Vector3d sigma_l_b_r = Eigen::Vector3d::Constant(0.01);
  Eigen::Vector3d sigma_eul_b_r_deg = Eigen::Vector3d::Constant(0.25);
  double sigma_t_d = 0.05;
  double sigma_b_alt = 0.1;  ///< [m] barometer offset

  // Noise PSDs (the published filters apply bias and time-offset noise as psd^2 / dt per step)
  double noise_psd_a = 0.03;
  double noise_psd_w_deg = 0.2;
  double noise_psd_b_a = 0.00001;
  double noise_psd_b_w_deg = 0.00001;
  double noise_psd_t_d = 0.000005;
  double noise_psd_b_alt = 0.000001;  ///< [m] barometer offset random walk (psd^2 / dt per IMU sample)

  // Time offset frozen while static: EKF-RIO-TC's per-sample test (propagate(): |a_hat - g| < 0.15,
  // |w_hat| < 0.015), or the standstill detector (robust to IMU noise the per-sample test is not).
  double static_accel_thresh = 0.15;  ///< [m/s^2] |kinematic acceleration| below: static
  double static_gyro_thresh = 0.015;  ///< [rad/s]

  double max_imu_gap_s = 0.1;  ///< longer IMU gaps are counted (and bridged with one step)
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, EkfRioOptions& o);

/// x-RIO's published defaults (Doer & Trommer, "x-RIO: Radar Inertial Odometry with Multiple Radar
/// Sensors and Yaw Aiding", Gyroscopy and Navigation 2021; christopherdoer/rio x_rio), the same
/// filter with its own parameters, three front-end differences (filter_z_level, the full
/// ego-velocity covariance, the slow-velocity gate) and its Manhattan-world yaw aid (yaw_aiding).
/// config/x_rio_published.yaml lists each value with its source.
EkfRioOptions xRioPublishedOptions();
/// "ekf_rio" or "x_rio": the published defaults `choice` (auto, ekf_rio, x_rio) stands for on a
/// rig of `n_radars`.
std::string resolvePublishedDefaults(const std::string& choice, std::size_t n_radars);

class EkfRio : public EstimatorBase {
 public:
  EkfRio(const EkfRioOptions& options, const Rig& rig);  ///< throws on invalid options
  std::string name() const override { return "ekf-rio"; }
  void addImu(const ImuSample& imu) override;
  void addRadarScan(const RadarScan& scan) override;
  /// Applied once the filter time reaches the reading's stamp (the published filter's rule);
  /// readings before initialisation set the barometer offset.
  void addPressure(const PressureSample& pressure) override;
  void finish() override;

  bool initialized() const { return initialized_; }
  NavState currentState() const;
  /// Current estimates of radar i's extrinsic and time offset [s].
  Pose3 radarExtrinsic(int i) const { return radars_.at(static_cast<std::size_t>(i)).T_br; }
  double radarTimeOffset(int i) const { return radars_.at(static_cast<std::size_t>(i)).t_d; }
  /// Barometer offset b_alt [m]: its negative height at the odometry origin.
  double baroOffset() const { return b_alt_; }
  const Eigen::MatrixXd& covariance() const { return P_; }
  /// Error-state indices (base state: navigation, b_alt, then each radar's; clones follow while
  /// a radar update is pending).
  static constexpr int kP = 0, kV = 3, kTheta = 6, kBa = 9, kBg = 12, kBalt = 15, kNav = 16, kPerRadar = 7,
                       kClone = 12;
  int radarIndex(int i) const { return kNav + kPerRadar * i; }

 private:
  struct RadarState {
    Pose3 T_br;
    double t_d = 0.0;
  };
  struct PendingScan {
    RadarScan scan;
    Timestamp t_clone = 0;   ///< stamp + frame / 2 + t_d at arrival
    Timestamp t_update = 0;  ///< end of the radar frame: the update waits for its gyro samples
    bool cloned = false;
    int clone_index = -1;  ///< first error-state index of its clone
    RioCloneState clone;
    Eigen::Vector3d accel_b = Eigen::Vector3d::Zero();  ///< bias-corrected specific force at the clone
    Eigen::Vector3d gyro_sum = Eigen::Vector3d::Zero();
    int gyro_count = 0;
    bool static_at_clone = false;
    double clone_lag_s = 0.0;  ///< scan time - clone time (< 0 when the scan came after its time)
  };

  void initialize(Timestamp t, const Eigen::Vector3d& mean_accel, const Eigen::Vector3d& mean_gyro,
                  int samples, double duration_s, const std::string& how);
  void tryInitialize(const BodyImu& imu);
  void propagate(const BodyImu& imu, Timestamp t_to);
  void propagateCovariance(const Eigen::Vector3d& f, const Eigen::Vector3d& w, double dt, double dt_sample);
  bool isStaticImu(const Eigen::Vector3d& f, const Eigen::Vector3d& w) const;
  /// One radar scan's vote for the standstill detector.
  /// The radar's standstill vote; "moving" only once that radar's next solve confirms it.
  StandstillDetector::RadarVerdict radarVerdict(const RioRadarVelocity& est, int radar_id, Timestamp t);
  void takeClone(PendingScan& s, const Eigen::Vector3d& f, const Eigen::Vector3d& w);
  void processScan(PendingScan& s);
  /// x-RIO's yaw update on the scan's clone (after its velocity update), when the aid measures one.
  void updateYaw(PendingScan& s, const RioRadarVelocity& est, const RioCloneState& clone_before);
  void removeClone(int index);
  void correct(const Eigen::VectorXd& dx);
  /// EKF update with a Dim-dimensional residual; gated at gate_chi2 when > 0. False when gated.
  template <int Dim>
  bool update(const Eigen::Matrix<double, Dim, 1>& r, const Eigen::MatrixXd& H,
              const Eigen::Matrix<double, Dim, Dim>& R, double gate_chi2);
  void setBaroReference(Timestamp t_init);
  void applyPressure();  ///< the pending readings the filter time has reached
  void updateBaro(const PressureSample& p);

  EkfRioOptions options_;
  Rig rig_;
  ImuFrontend imu_frontend_;
  StandstillDetector standstill_;
  std::vector<RioRadarFrontend> frontends_;
  std::vector<MotionConfirmation> moving_confirmations_;  ///< per radar
  std::vector<RadarState> radars_;

  bool initialized_ = false;
  std::optional<BodyImu> last_imu_;
  Timestamp t_filter_ = 0;
  Timestamp t_first_imu_ = 0;
  // Static-period accumulation before initialisation.
  Eigen::Vector3d init_sum_a_ = Eigen::Vector3d::Zero(), init_sum_g_ = Eigen::Vector3d::Zero();
  int init_n_ = 0;
  Timestamp init_since_ = 0;
  /// The last standstill window's samples: the detector judges a window after the fact, so when
  /// it says "moving" these may already be moving; they are taken out of the averages and replayed.
  std::deque<BodyImu> init_recent_;

  // Nominal state.
  Eigen::Quaterniond q_wb_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_w_ = Eigen::Vector3d::Zero(), v_w_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_a_ = Eigen::Vector3d::Zero(), b_g_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d g_w_ = Eigen::Vector3d::Zero();
  double b_alt_ = 0.0;
  bool is_static_ = false;
  Eigen::MatrixXd P_;
  int base_dim_ = kNav;
  double gate_chi2_ = 0.0;       ///< 0: no gate
  double gate_chi2_slow_ = 0.0;  ///< for radar velocities of at most 0.05 m/s

  std::vector<PendingScan> pending_;  ///< scans awaiting their clone or update, by clone time
  PendingScan* in_update_ = nullptr;  ///< the scan being processed (out of pending_, its clone in P)
  std::optional<ManhattanYawAid> yaw_aid_;
  double yaw_gate_chi2_ = 0.0;  ///< 0: no gate

  // Barometer.
  std::deque<PressureSample> baro_init_;     ///< readings before initialisation (the recent ones)
  std::deque<PressureSample> baro_pending_;  ///< readings stamped after the filter time
  bool baro_referenced_ = false;             ///< b_alt set from the readings
  static constexpr std::size_t kMaxPendingPressure = 512;
};

}  // namespace mrio
