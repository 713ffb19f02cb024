#include "mrio/estimators/window/sliding_window.h"

#include <ceres/problem.h>
#include <ceres/solver.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {

namespace {
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using CostList = std::vector<std::unique_ptr<ceres::CostFunction>>;
using BlockList = std::vector<std::vector<int>>;

// Block indices of a slot's own factors (the marginalisation puts the next slot's after them).
constexpr int kPose = 0, kSpeedBias = 1, kRate = 2, kBaro = 3;
// Radar r's rotation (shared by every slot) is kind kRadarRotation + r.
constexpr int kRadarRotation = 4;

// The per-solve gauge (gauge: oldest_slot) holds what nothing observes; stiff compared with any
// measurement in the window.
constexpr double kGaugeSigmaPosition = 1e-4;  // [m]
constexpr double kGaugeSigmaYaw = 1e-5;       // [rad]
// The run's anchor (gauge: first_slot) is a prior the marginalisation carries for the whole run;
// softer, so the prior's information spread stays within the eigenvalue floor.
constexpr double kAnchorSigmaPosition = 1e-3;  // [m]

// [s] how often the trail's pass runs: its cost is linear in the slots waiting (1200 at 120 s);
// every solve (0.8 s) it took 12 % of mrio-window's time on the demo loop.
constexpr double kTrailReleaseEvery = 2.0;

ImuNoise noiseOf(const WindowOptions& w) {
  const Stage1Options& o = w.front_end.stage1;
  return {o.accel_noise, o.gyro_noise, w.accel_bias_walk > 0.0 ? w.accel_bias_walk : o.accel_bias_walk,
          w.gyro_bias_walk > 0.0 ? w.gyro_bias_walk : o.gyro_bias_walk};
}

// A prior r = (x - x0) / sigma on one Euclidean block.
std::unique_ptr<LinearPriorFactor> isotropicPrior(std::vector<double> x0, double sigma) {
  const int n = static_cast<int>(x0.size());
  return std::make_unique<LinearPriorFactor>(Eigen::MatrixXd(Eigen::MatrixXd::Identity(n, n) / sigma),
                                             Eigen::VectorXd::Zero(n), std::vector<bool>{false},
                                             std::vector<std::vector<double>>{std::move(x0)});
}

// Start prior on a slot's accelerometer-bias rate: zero, within accel_bias_rate_init_sigma.
std::unique_ptr<LinearPriorFactor> ratePrior(const WindowOptions& o) {
  return isotropicPrior({0.0, 0.0, 0.0}, o.accel_bias_rate_init_sigma);
}

// [m] the barometer offset's prior when the oldest slot carries it without the run's prior (a
// failed marginalisation): weak, only so nothing is left free.
constexpr double kBaroFallbackSigma = 1.0;
// [m] floor of the offset's start prior.
constexpr double kBaroStartSigmaMin = 1e-3;

std::vector<double> ambientOf(const std::vector<MarginalBlock>& blocks) {
  std::vector<double> x;
  for (const MarginalBlock& b : blocks) x.insert(x.end(), b.values, b.values + b.ambient_size);
  return x;
}

// A slot's tangent vectors, heap-free: pose 6, speed-bias 9, the bias rate 3, the barometer offset 1.
constexpr int kMaxSlotTangent = 19;
using SlotTangent = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxSlotTangent, 1>;

// Calls f(values, ambient size, is pose) for the slot's blocks in their fixed order (blocksOf()).
template <class F>
void forEachBlock(SlidingWindow::Slot& s, bool has_rate, F&& f) {
  f(s.pose.data(), kPoseSize, true);
  f(s.speed_bias.data(), kSpeedBiasSize, false);
  if (has_rate) f(s.accel_bias_rate.data(), 3, false);
  if (s.has_baro) f(s.baro_offset.data(), 1, false);
}

// Tangent step of the slot's blocks from x0 (ambient, concatenated as ambientOf gives it).
SlotTangent tangentFrom(SlidingWindow::Slot& s, bool has_rate, const std::vector<double>& x0) {
  SlotTangent d(kMaxSlotTangent);
  int a = 0, t = 0;
  forEachBlock(s, has_rate, [&](const double* x, int size, bool pose) {
    if (pose) {
      PoseManifold().Minus(x, x0.data() + a, d.data() + t);
      t += PoseManifold::kTangent;
    } else {
      for (int i = 0; i < size; ++i) d(t++) = x[i] - x0[static_cast<std::size_t>(a + i)];
    }
    a += size;
  });
  d.conservativeResize(t);
  return d;
}

// Sets the slot's blocks to x0 plus the tangent step d.
void setFrom(SlidingWindow::Slot& s, bool has_rate, const std::vector<double>& x0, const SlotTangent& d) {
  int a = 0, t = 0;
  forEachBlock(s, has_rate, [&](double* x, int size, bool pose) {
    if (pose) {
      PoseManifold().Plus(x0.data() + a, d.data() + t, x);
      t += PoseManifold::kTangent;
    } else {
      for (int i = 0; i < size; ++i) x[i] = x0[static_cast<std::size_t>(a + i)] + d(t++);
    }
    a += size;
  });
}

RowLoss lossOf(const WindowOptions& o) {
  RowLoss l;
  l.kind = rowLossFromString(o.robust_loss);
  l.scale = o.robust_scale;
  return l;
}
}  // namespace

SlidingWindow::SlidingWindow(const WindowOptions& options, const Rig& rig)
    : options_(validatedOptions(options, "mrio-window options")),
      rig_(rig),
      noise_(noiseOf(options)),
      loss_(lossOf(options)) {
  doppler_model_.sigma = options_.doppler_sigma;
  if (options_.errors_in_variables) {
    doppler_model_.azimuth_sigma = options_.front_end.ego_velocity.azimuth_sigma;
    doppler_model_.elevation_sigma = options_.front_end.ego_velocity.elevation_sigma;
  }
  doppler_model_.bin_sigma = options_.front_end.ego_velocity.doppler_bin_sigma;
  if (calibratesRadars()) {
    radar_rotation_.assign(rig_.radars.size(), {0.0, 0.0, 0.0});
    radar_rotation_mean_ = radar_rotation_;
  }
}

Eigen::Vector3d SlidingWindow::radarRotation(std::size_t r) const {
  return r < radar_rotation_.size() ? Vec3(Eigen::Map<const Vec3>(radar_rotation_[r].data())) : Vec3::Zero();
}

Eigen::Vector3d SlidingWindow::radarRotationSigma(std::size_t r) const {
  if (r < radar_rotation_sigma_.size()) return radar_rotation_sigma_[r];
  if (!calibratesRadars()) return Vec3::Zero();
  const Mat3 R_br = rig_.radars[r].T_br.R();  // the start prior's, from the radar's axes to the body's
  return (R_br * options_.radar_rotation_sigma.cwiseAbs2().asDiagonal() * R_br.transpose())
      .diagonal()
      .cwiseSqrt();
}

std::vector<MarginalBlock> SlidingWindow::rotationBlocks() const {
  std::vector<MarginalBlock> b;
  for (const std::array<double, 3>& r : radar_rotation_) b.push_back({r.data(), 3, false});
  return b;
}

// [rad] an axis the options hold at its configured rotation: no stiffer than the run's yaw anchor
// (init_yaw_sigma), so the prior's relative eigenvalue floor keeps what the measurements tell.
constexpr double kHeldRotationSigma = 1e-4;

void SlidingWindow::rotationPriors(CostList* costs) const {
  for (std::size_t r = 0; r < radar_rotation_mean_.size(); ++r) {
    // Per axis of the radar's own frame: the body-frame phi is R_br phi_r.
    const Vec3 sigma = options_.radar_rotation_sigma.cwiseMax(kHeldRotationSigma);
    const Eigen::MatrixXd J = sigma.cwiseInverse().asDiagonal() * rig_.radars[r].T_br.R().transpose();
    const std::array<double, 3>& mean = radar_rotation_mean_[r];
    costs->push_back(
        std::make_unique<LinearPriorFactor>(J, Eigen::VectorXd::Zero(3), std::vector<bool>{false},
                                            std::vector<std::vector<double>>{{mean.begin(), mean.end()}}));
  }
}

Eigen::VectorXd SlidingWindow::keptTangent(Slot& next, const std::vector<double>& next_x0) const {
  const SlotTangent t = tangentFrom(next, hasRate(), next_x0);
  const std::size_t rotations = 3 * radar_rotation_.size(), ambient = next_x0.size() - rotations;
  Eigen::VectorXd k(t.size() + static_cast<Eigen::Index>(rotations));
  k.head(t.size()) = t;
  for (std::size_t i = 0; i < rotations; ++i)
    k(t.size() + static_cast<Eigen::Index>(i)) = radar_rotation_[i / 3][i % 3] - next_x0[ambient + i];
  return k;
}

NavState SlidingWindow::newest() const {
  if (slots_.empty()) throw std::logic_error("SlidingWindow::newest on an empty window");
  return stateOf(slots_.back());
}

void SlidingWindow::addSlot(SlotInput input, const std::vector<BodyImu>& imu) {
  Slot s;
  s.id = next_id_++;
  const NavState& g = input.guess;
  Eigen::Map<Eigen::Quaterniond>{s.pose.data()} = g.q_wb.normalized();
  Eigen::Map<Vec3>{s.pose.data() + 4} = g.p_wb;
  Eigen::Map<Vec3>{s.speed_bias.data()} = g.v_w;
  Eigen::Map<Vec3>{s.speed_bias.data() + 3} = g.accel_bias;
  Eigen::Map<Vec3>{s.speed_bias.data() + 6} = g.gyro_bias;
  if (!slots_.empty()) s.accel_bias_rate = slots_.back().accel_bias_rate;
  s.has_baro = input.terms.baro_started;
  if (s.has_baro) {
    const bool continues = !slots_.empty() && slots_.back().has_baro;
    s.baro_offset[0] = continues ? slots_.back().baro_offset[0] : input.terms.baro_offset;
    s.baro_first = !continues;
  }

  if (slots_.empty()) {
    s.first = true;
    // A run that starts standing: the standstill began before the first slot, as the front end saw.
    s.static_since = input.t - (input.terms.quiet ? fromSeconds(input.terms.standstill_age_s) : 0);
  } else {
    Slot& prev = slots_.back();
    s.static_since = prev.in.terms.quiet ? prev.static_since : input.t;
    const Eigen::Map<const Vec3> ba(prev.speed_bias.data() + 3), bg(prev.speed_bias.data() + 6);
    prev.imu_to_next = std::make_unique<ImuPreintegration>(noise_, ba, bg);
    BodyImu last = prev.in.imu;
    for (const BodyImu& sample : imu) {
      if (sample.t <= last.t || sample.t > input.t) continue;
      // Trapezoidal inputs over the step, as the front end propagates.
      prev.imu_to_next->integrate(toSeconds(sample.t - last.t), 0.5 * (sample.accel_b + last.accel_b),
                                  0.5 * (sample.gyro_b + last.gyro_b));
      s.gyro_mean += sample.gyro_b;
      ++s.gyro_count;
      last = sample;
    }
    if (s.gyro_count > 0) s.gyro_mean /= s.gyro_count;
    if (prev.imu_to_next->dt() <= 0.0) {
      // No IMU between the two slots: nothing ties them, so the new one is not added.
      prev.imu_to_next.reset();
      stats_.count("window/slots_without_imu");
      return;
    }
  }

  // Gate the points against the initial guess: pedestrians and ghosts far off the ego-motion.
  const Mat3 R = g.q_wb.toRotationMatrix();
  const Vec3 v_b = R.transpose() * g.v_w;
  for (WindowScan& scan : input.scans) {
    const Vec3& p_br = rig_.radars[static_cast<std::size_t>(scan.radar_id)].T_br.p;
    const Vec3 v_scan = v_b + scan.velocity_offset_b + (scan.omega_m_b - g.gyro_bias).cross(p_br);
    // Against the radar's current calibration (directions turn by Exp(phi): h . v = h0 . Exp(-phi) v).
    const Vec3 v_scan_configured =
        expSO3(radarRotation(static_cast<std::size_t>(scan.radar_id))).transpose() * v_scan;
    std::vector<DopplerScanFactor::Point> kept;
    for (const DopplerScanFactor::Point& pt : scan.points)
      if (std::abs(pt.doppler + pt.h_b.dot(v_scan_configured)) <= options_.doppler_gate) kept.push_back(pt);
    stats_.count("window/points_gated", static_cast<std::int64_t>(scan.points.size() - kept.size()));
    stats_.count("window/points", static_cast<std::int64_t>(kept.size()));
    scan.points = std::move(kept);
  }
  s.in = std::move(input);
  slots_.push_back(std::move(s));
  ++new_since_solve_;
  stats_.count("window/slots");
}

bool SlidingWindow::calibratesGyro(std::size_t k) const {
  // As the front end's rate slots: gathered while quiet, past the settling time, once the quiet has
  // outlasted them by the lookahead and a zero velocity has been taken.
  const Slot& s = slots_[k];
  if (!s.in.terms.quiet || s.gyro_count == 0) return false;
  if (toSeconds(s.in.t - s.static_since) < options_.front_end.standstill_rate_settle_s - 1e-6) return false;
  for (std::size_t j = k + 1; j < slots_.size(); ++j) {
    if (!slots_[j].in.terms.quiet) return false;
    if (slots_[j].in.is_static &&
        toSeconds(slots_[j].in.t - s.in.t) >= options_.front_end.standstill_rate_lookahead_s - 1e-6)
      return true;
  }
  return false;  // not known yet: a later solve (or the marginalisation) takes it
}

void SlidingWindow::unaryFactors(std::size_t k, CostList* costs, BlockList* blocks) const {
  const Slot& s = slots_[k];
  const auto add = [&](std::unique_ptr<ceres::CostFunction> c, std::vector<int> b) {
    costs->push_back(std::move(c));
    blocks->push_back(std::move(b));
  };
  const bool calibrated = calibratesRadars();
  if (options_.doppler_factor == "per_point") {
    for (const WindowScan& scan : s.in.scans) {
      if (scan.points.empty()) continue;
      const Vec3& p_br = rig_.radars[static_cast<std::size_t>(scan.radar_id)].T_br.p;
      std::vector<int> kinds = {kPose, kSpeedBias};
      if (calibrated) kinds.push_back(kRadarRotation + scan.radar_id);
      add(std::make_unique<DopplerScanFactor>(scan.points, p_br, scan.omega_m_b, scan.velocity_offset_b,
                                              options_.doppler_sigma, loss_, calibrated),
          kinds);
    }
  } else {
    std::vector<SlotDopplerFactor::Scan> scans;
    std::vector<int> kinds = {kPose, kSpeedBias};
    for (const WindowScan& scan : s.in.scans) {
      if (scan.points.empty()) continue;
      SlotDopplerFactor::Scan sc{&scan.points, rig_.radars[static_cast<std::size_t>(scan.radar_id)].T_br.p,
                                 scan.omega_m_b, scan.velocity_offset_b};
      if (calibrated) {
        // One rotation block per radar of the slot, in the order they first appear.
        const int kind = kRadarRotation + scan.radar_id;
        auto at = std::find(kinds.begin() + 2, kinds.end(), kind);
        if (at == kinds.end()) at = kinds.insert(kinds.end(), kind);
        sc.rotation_block = static_cast<int>(at - kinds.begin()) - 2;
        sc.rotation = radarRotation(static_cast<std::size_t>(scan.radar_id));
      }
      scans.push_back(sc);
    }
    if (!scans.empty())
      add(std::make_unique<SlotDopplerFactor>(scans, s.pose.data(), s.speed_bias.data(), doppler_model_,
                                              loss_),
          kinds);
  }
  if (s.in.ahrs_q_wb && options_.ahrs_tilt_sigma > 0.0)
    add(std::make_unique<GravityDirectionFactor>(s.in.ahrs_q_wb->conjugate() * Vec3::UnitZ(),
                                                 options_.ahrs_tilt_sigma),
        {kPose});
  const SlotTerms& terms = s.in.terms;  // what the front end applied here
  if (s.has_baro && terms.baro_sigma > 0.0)
    add(std::make_unique<HeightFactor>(terms.baro_z, terms.baro_sigma), {kPose, kBaro});
  if (s.baro_first)
    add(isotropicPrior({terms.baro_offset}, std::max(terms.baro_reference_sigma, kBaroStartSigmaMin)),
        {kBaro});
  if (terms.silent_sigma > 0.0 && !s.in.is_static)
    add(std::make_unique<BodyVelocityFactor>(Vec3::Zero(), Mat3::Identity() / terms.silent_sigma),
        {kPose, kSpeedBias});
  if (s.in.is_static)
    add(std::make_unique<BodyVelocityFactor>(Vec3::Zero(), Mat3::Identity() / options_.zero_velocity_sigma),
        {kPose, kSpeedBias});
  if (!s.in.is_static &&
      (terms.nonholonomic_lateral_sigma > 0.0 || terms.nonholonomic_vertical_sigma > 0.0)) {
    // The ground-robot constraint where the front end took it: rows for v_b.y and v_b.z only.
    Mat3 L = Mat3::Zero();
    if (terms.nonholonomic_lateral_sigma > 0.0) L(1, 1) = 1.0 / terms.nonholonomic_lateral_sigma;
    if (terms.nonholonomic_vertical_sigma > 0.0) L(2, 2) = 1.0 / terms.nonholonomic_vertical_sigma;
    add(std::make_unique<BodyVelocityFactor>(Vec3::Zero(), L), {kPose, kSpeedBias});
  }
  if (calibratesGyro(k)) {
    Eigen::Matrix<double, 6, 1> b0 = Eigen::Matrix<double, 6, 1>::Zero();
    b0.tail<3>() = s.gyro_mean;
    Eigen::Matrix<double, 6, 6> L = Eigen::Matrix<double, 6, 6>::Zero();
    const double sigma =
        terms.zero_rate_sample_sigma > 0.0 ? terms.zero_rate_sample_sigma : options_.zero_rate_sigma;
    L.bottomRightCorner<3, 3>() = Mat3::Identity() * std::sqrt(s.gyro_count) / sigma;
    add(std::make_unique<BiasFactor>(b0, L), {kSpeedBias});
  }
  if (s.first) {
    // Start of the run: the front end's initialisation (levelled, standstill or radar velocity).
    const Stage1Options& o = options_.front_end.stage1;
    const NavState& g = s.in.guess;
    add(std::make_unique<GravityDirectionFactor>(g.q_wb.conjugate() * Vec3::UnitZ(), o.init_tilt_sigma),
        {kPose});
    add(std::make_unique<BodyVelocityFactor>(g.q_wb.conjugate() * g.v_w,
                                             Mat3::Identity() / o.init_velocity_sigma),
        {kPose, kSpeedBias});
    Eigen::Matrix<double, 6, 1> b0;
    b0 << g.accel_bias, g.gyro_bias;
    Eigen::Matrix<double, 6, 1> inv_sigma;
    inv_sigma << Vec3::Constant(1.0 / o.init_accel_bias_sigma), Vec3::Constant(1.0 / o.init_gyro_bias_sigma);
    add(std::make_unique<BiasFactor>(b0, inv_sigma.asDiagonal()), {kSpeedBias});
    if (options_.gauge == "first_slot")
      add(std::make_unique<GaugeFactor>(s.pose.data(), kAnchorSigmaPosition, o.init_yaw_sigma), {kPose});
    if (hasRate()) add(ratePrior(options_), {kRate});
  }
}

void SlidingWindow::reintegrateIfNeeded(Slot& s) {
  if (!s.imu_to_next) return;
  const Eigen::Map<const Vec3> ba(s.speed_bias.data() + 3), bg(s.speed_bias.data() + 6);
  if ((ba - s.imu_to_next->accelBias()).norm() > options_.reintegrate_accel_bias ||
      (bg - s.imu_to_next->gyroBias()).norm() > options_.reintegrate_gyro_bias) {
    s.imu_to_next->reintegrate(ba, bg);
    stats_.count("window/reintegrations");
  }
}

void SlidingWindow::betweenFactors(std::size_t k, CostList* costs,
                                   std::vector<std::vector<BlockRef>>* blocks) const {
  const Slot& s = slots_[k];
  const Slot& n = slots_[k + 1];
  costs->push_back(std::make_unique<ImuFactor>(*s.imu_to_next, !hasRate()));
  blocks->push_back({{0, kPose}, {0, kSpeedBias}, {1, kPose}, {1, kSpeedBias}});
  if (hasRate()) {
    costs->push_back(std::make_unique<AccelBiasRateFactor>(s.imu_to_next->dt(), noise_.accel_bias_walk,
                                                           options_.accel_bias_rate_walk));
    blocks->push_back({{0, kSpeedBias}, {0, kRate}, {1, kSpeedBias}, {1, kRate}});
  }
  const double walk = options_.front_end.stage2.baro_offset_walk;
  if (s.has_baro && n.has_baro && walk > 0.0) {
    costs->push_back(std::make_unique<ScalarWalkFactor>(s.imu_to_next->dt(), walk));
    blocks->push_back({{0, kBaro}, {1, kBaro}});
  }
}

std::vector<MarginalBlock> SlidingWindow::blocksOf(Slot& s) const {
  std::vector<MarginalBlock> b;
  forEachBlock(s, hasRate(), [&](const double* x, int size, bool pose) { b.push_back({x, size, pose}); });
  return b;
}

std::array<int, 4> SlidingWindow::kindPositions(const Slot& s, int offset) const {
  std::array<int, 4> pos = {offset, offset + 1, -1, -1};
  int next = offset + 2;
  if (hasRate()) pos[kRate] = next++;
  if (s.has_baro) pos[kBaro] = next;
  return pos;
}

void SlidingWindow::solve() {
  if (slots_.empty()) return;
  const auto t0 = std::chrono::steady_clock::now();
  ScopedTimer timer(stats_, "window_solve");
  for (Slot& s : slots_) reintegrateIfNeeded(s);

  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (Slot& s : slots_) {
    problem.AddParameterBlock(s.pose.data(), kPoseSize, &pose_manifold_);
    problem.AddParameterBlock(s.speed_bias.data(), kSpeedBiasSize);
    if (hasRate()) problem.AddParameterBlock(s.accel_bias_rate.data(), 3);
    if (s.has_baro) problem.AddParameterBlock(s.baro_offset.data(), 1);
  }
  for (std::array<double, 3>& r : radar_rotation_) problem.AddParameterBlock(r.data(), 3);
  const auto blockOf = [&](double* const* own, int kind) {
    return kind >= kRadarRotation ? radar_rotation_[static_cast<std::size_t>(kind - kRadarRotation)].data()
                                  : own[kind];
  };
  CostList costs;
  const auto addResidual = [&](std::unique_ptr<ceres::CostFunction> c, std::vector<double*> params) {
    problem.AddResidualBlock(c.get(), nullptr, params);
    costs.push_back(std::move(c));
  };
  Slot& oldest = slots_.front();
  if (prior_) {
    std::vector<double*> kept;
    for (const MarginalBlock& b : blocksOf(oldest)) kept.push_back(const_cast<double*>(b.values));
    for (std::array<double, 3>& r : radar_rotation_) kept.push_back(r.data());
    addResidual(prior_->makeFactor(), kept);
  } else {
    CostList start;
    rotationPriors(&start);
    for (std::size_t r = 0; r < start.size(); ++r)
      addResidual(std::move(start[r]), {radar_rotation_[r].data()});
  }
  // Without the anchor's prior (a failed marginalisation dropped it) the oldest slot holds the gauge,
  // and its bias rate gets the start prior again.
  if (options_.gauge == "oldest_slot" || (!prior_ && !oldest.first))
    addResidual(std::make_unique<GaugeFactor>(oldest.pose.data(), kGaugeSigmaPosition, kGaugeSigmaYaw),
                {oldest.pose.data()});
  if (hasRate() && !prior_ && !oldest.first)
    addResidual(ratePrior(options_), {oldest.accel_bias_rate.data()});
  if (oldest.has_baro && !prior_ && !oldest.baro_first)
    addResidual(isotropicPrior({oldest.baro_offset[0]}, kBaroFallbackSigma), {oldest.baro_offset.data()});
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    Slot& s = slots_[k];
    double* own[] = {s.pose.data(), s.speed_bias.data(), s.accel_bias_rate.data(), s.baro_offset.data()};
    CostList unary;
    BlockList blocks;
    unaryFactors(k, &unary, &blocks);
    for (std::size_t f = 0; f < unary.size(); ++f) {
      std::vector<double*> params;
      for (int b : blocks[f]) params.push_back(blockOf(own, b));
      addResidual(std::move(unary[f]), params);
    }
    if (s.imu_to_next && k + 1 < slots_.size()) {
      Slot& n = slots_[k + 1];
      double* next[] = {n.pose.data(), n.speed_bias.data(), n.accel_bias_rate.data(), n.baro_offset.data()};
      CostList between;
      std::vector<std::vector<BlockRef>> refs;
      betweenFactors(k, &between, &refs);
      for (std::size_t f = 0; f < between.size(); ++f) {
        std::vector<double*> params;
        for (const BlockRef& b : refs[f]) params.push_back(b.slot == 0 ? own[b.kind] : next[b.kind]);
        addResidual(std::move(between[f]), params);
      }
    }
  }

  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  const bool sparse = options_.linear_solver == "sparse_normal_cholesky" ||
                      (options_.linear_solver == "auto" && size() > options_.sparse_above_slots);
  so.linear_solver_type = sparse ? ceres::SPARSE_NORMAL_CHOLESKY : ceres::DENSE_NORMAL_CHOLESKY;
  const bool eigen =
      options_.sparse_library == "eigen_sparse" || (options_.sparse_library == "auto" && calibratesRadars());
  if (eigen && ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE))
    so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  so.max_num_iterations = options_.max_iterations;
  so.initial_trust_region_radius = options_.initial_trust_region_radius;
  so.max_solver_time_in_seconds = options_.max_solve_time_s;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  stats_.count("window/solves");
  stats_.count("window/iterations", static_cast<std::int64_t>(summary.iterations.size()));
  if (summary.termination_type == ceres::NO_CONVERGENCE) stats_.count("window/solves_capped");
  if (summary.termination_type == ceres::FAILURE) stats_.count("window/solves_failed");
  for (Slot& s : slots_) Eigen::Map<Eigen::Quaterniond>(s.pose.data()).normalize();
  new_since_solve_ = 0;
  solve_times_.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

void SlidingWindow::marginalizeOldest() {
  if (slots_.size() < 2) throw std::logic_error("SlidingWindow::marginalizeOldest needs two slots");
  ScopedTimer timer(stats_, "window_marginalization");
  Slot& s = slots_[0];
  Slot& n = slots_[1];
  // The oldest slot's blocks first (they are removed), then the next slot's (they keep the prior).
  std::vector<MarginalBlock> blocks = blocksOf(s);
  const int removed = static_cast<int>(blocks.size());
  for (const MarginalBlock& b : blocksOf(n)) blocks.push_back(b);
  const int rotations = static_cast<int>(blocks.size());  // the radar rotations follow, kept
  for (const MarginalBlock& b : rotationBlocks()) blocks.push_back(b);
  const std::array<int, 4> own = kindPositions(s, 0), next = kindPositions(n, removed);
  const auto remap = [&](const std::vector<int>& kinds) {
    std::vector<int> out;
    for (int k : kinds)
      out.push_back(k >= kRadarRotation ? rotations + k - kRadarRotation : own[static_cast<std::size_t>(k)]);
    return out;
  };
  CostList costs;
  BlockList cost_blocks, unary_kinds;
  unaryFactors(0, &costs, &unary_kinds);
  for (const std::vector<int>& kinds : unary_kinds) cost_blocks.push_back(remap(kinds));
  if (prior_) {
    costs.push_back(prior_->makeFactor());
    std::vector<int> all(static_cast<std::size_t>(removed));
    for (int i = 0; i < removed; ++i) all[static_cast<std::size_t>(i)] = i;
    for (int i = rotations; i < static_cast<int>(blocks.size()); ++i) all.push_back(i);
    cost_blocks.push_back(all);
  } else {
    const std::size_t first = costs.size();
    rotationPriors(&costs);
    for (std::size_t r = first; r < costs.size(); ++r)
      cost_blocks.push_back({rotations + static_cast<int>(r - first)});
  }
  if (s.imu_to_next) {
    std::vector<std::vector<BlockRef>> refs;
    betweenFactors(0, &costs, &refs);
    for (const std::vector<BlockRef>& r : refs) {
      std::vector<int> idx;
      for (const BlockRef& b : r) idx.push_back((b.slot == 0 ? own : next)[static_cast<std::size_t>(b.kind)]);
      cost_blocks.push_back(idx);
    }
  }
  std::vector<MarginalTerm> terms;
  for (std::size_t k = 0; k < costs.size(); ++k) terms.push_back({costs[k].get(), cost_blocks[k]});
  PositionAnchor anchor;
  anchor.block = removed;  // the kept slot's pose (blocksOf() order)
  anchor.max_sigma = options_.reanchor_position_sigma;
  anchor.sigma = kAnchorSigmaPosition;
  anchor.plan_only = n.has_baro;
  MarginalizationResult result = marginalize(blocks, removed, terms, options_.marginalization_eps,
                                             options_.gauge == "first_slot" ? &anchor : nullptr);
  TrailSlot trail;
  trail.x0 = ambientOf(blocksOf(s));
  std::vector<MarginalBlock> kept = blocksOf(n);
  for (const MarginalBlock& b : rotationBlocks()) kept.push_back(b);
  trail.next_x0 = ambientOf(kept);
  if (!result.J.allFinite() || !result.r0.allFinite() || !result.removed_gain.allFinite() ||
      !result.removed_step.allFinite()) {
    // Never carry a broken prior into every later solve: lose this slot's information instead.
    stats_.count("window/marginalization_failed");
    prior_.reset();
    radar_rotation_mean_ = radar_rotation_;  // the rotations' start prior now holds them where they are
  } else {
    trail.accel_bias_var = result.marginalized_cov.diagonal().segment<3>(6 + 3);
    trail.gain = std::move(result.removed_gain);
    trail.step = std::move(result.removed_step);
    prior_ = std::move(result);
    stats_.count("window/marginalized");
    if (prior_->reanchored) {
      stats_.count("window/reanchored");
      reanchor_times_.push_back(n.in.t);
    }
  }
  trail.slot = std::move(s);
  trail.slot.in.scans.clear();  // what the trail keeps is the state, not the measurements
  trail.slot.in.scans.shrink_to_fit();
  trail.slot.imu_to_next.reset();
  trail_.push_back(std::move(trail));
  slots_.pop_front();
}

std::vector<SmoothedSlot> SlidingWindow::update() {
  if (new_since_solve_ < options_.solve_every_slots) return {};
  // The trail's pass takes a step per waiting slot, so it runs (and hands out) only once the oldest
  // has waited kTrailReleaseEvery past output_lag_s; slots marginalised into an empty trail are as
  // solved and may go at once.
  const bool fresh = trail_.empty();
  const bool pass = !fresh && waited(trail_.front()) > options_.output_lag_s + kTrailReleaseEvery;
  solveContinuous(pass);
  while (slots_.size() >= 2 && toSeconds(slots_.back().in.t - slots_.front().in.t) > options_.window_s)
    marginalizeOldest();
  if (!pass && !fresh) return {};
  return releaseTrail(false);
}

double SlidingWindow::waited(const TrailSlot& e) const {
  return slots_.empty() ? 0.0 : toSeconds(slots_.front().in.t - e.slot.in.t);
}

std::vector<SmoothedSlot> SlidingWindow::flush() {
  if (slots_.empty()) return releaseTrail(true);
  solveContinuous(true);
  if (prior_ && calibratesRadars()) {
    // The rotations are the prior's last 3 x radars tangent entries; position and yaw, which its
    // nullspace may hold, do not touch them, so the pseudo-inverse's diagonal is their variance.
    const Eigen::MatrixXd cov = pseudoInverse(prior_->information(), options_.marginalization_eps);
    const Eigen::Index first = cov.rows() - static_cast<Eigen::Index>(3 * radar_rotation_.size());
    radar_rotation_sigma_.clear();
    for (std::size_t r = 0; r < radar_rotation_.size(); ++r)
      radar_rotation_sigma_.push_back(
          cov.diagonal().segment<3>(first + static_cast<Eigen::Index>(3 * r)).cwiseSqrt());
  }
  std::vector<SmoothedSlot> out = releaseTrail(true);
  for (const Slot& s : slots_) out.push_back({outputOf(s, nullptr)});
  slots_.clear();
  prior_.reset();
  return out;
}

std::vector<SmoothedSlot> SlidingWindow::releaseTrail(bool all) {
  std::vector<SmoothedSlot> out;
  while (!trail_.empty() && (all || slots_.empty() || waited(trail_.front()) > options_.output_lag_s)) {
    const TrailSlot& e = trail_.front();
    out.push_back({outputOf(e.slot, e.accel_bias_var ? &*e.accel_bias_var : nullptr)});
    handed_out_ = true;
    trail_.pop_front();
  }
  return out;
}

void SlidingWindow::backSubstitute() {
  if (slots_.empty() || trail_.empty()) return;
  ScopedTimer timer(stats_, "window_back_substitution");
  Slot* next = &slots_.front();
  for (auto e = trail_.rbegin(); e != trail_.rend(); ++e) {
    if (e->gain.size() > 0) {
      SlotTangent d = e->step;
      d.noalias() += e->gain * keptTangent(*next, e->next_x0);
      setFrom(e->slot, hasRate(), e->x0, d);
    }
    next = &e->slot;
  }
}

void SlidingWindow::solveContinuous(bool pass) {
  if (!handed_out_ || !(options_.output_blend_s > 0.0) || slots_.empty()) {
    solve();
    if (pass) backSubstitute();
    return;
  }
  // Without a pass a slot of the trail stays put: its correction is taken at the next pass.
  const Slot& first = firstUnreleased();
  const Vec3 before = posePos(first.pose.data());
  solve();
  if (pass) backSubstitute();
  const Timestamp t = first.in.t;
  output_offset_ = outputOffsetAt(t);
  Vec3 correction = posePos(first.pose.data()) - before;
  // A barometer's height is absolute: its corrections go straight into the output.
  if (first.has_baro) correction.z() = 0.0;
  output_offset_ -= correction;
  output_offset_t_ = t;
}

Eigen::Vector3d SlidingWindow::outputOffsetAt(Timestamp t) const {
  if (!(options_.output_blend_s > 0.0)) return Vec3::Zero();
  return output_offset_ * std::exp(-toSeconds(t - output_offset_t_) / options_.output_blend_s);
}

EstimatorOutput SlidingWindow::outputOf(const Slot& s, const Vec3* accel_bias_var) const {
  EstimatorOutput o = s.in.realtime;
  o.state = stateOf(s);
  o.state.p_wb += outputOffsetAt(s.in.t);  // zero until a solve after the first hand-out
  if (accel_bias_var) o.state.accel_bias_var = *accel_bias_var;
  o.smoothed = true;
  return o;
}

NavState SlidingWindow::stateOf(const Slot& s) const {
  NavState st = s.in.realtime.state;  // radar velocity, standstill flag and bias variance
  st.t = s.in.t;
  st.q_wb = poseQuat(s.pose.data());
  st.p_wb = posePos(s.pose.data());
  st.v_w = Eigen::Map<const Vec3>(s.speed_bias.data());
  st.accel_bias = Eigen::Map<const Vec3>(s.speed_bias.data() + 3);
  st.gyro_bias = Eigen::Map<const Vec3>(s.speed_bias.data() + 6);
  const Mat3 R = st.q_wb.toRotationMatrix();
  st.v_b = R.transpose() * st.v_w;
  st.omega_b = s.in.imu.gyro_b - st.gyro_bias;
  st.accel_corrected_b = s.in.imu.accel_b - st.accel_bias + R.transpose() * gravityWorld();
  return st;
}

}  // namespace mrio
