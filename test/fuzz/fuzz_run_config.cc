// Fuzz target: arbitrary text as a run configuration (YAML), loaded strictly as `mrio run -c` does.
// Loading must succeed or throw ConfigError (naming the file and key), never crash. A config that
// loads has passed every options check, so the estimator it names must also be created and run on a
// short static start without crashing: validation up front is the only guard the estimators rely on.
#include <Eigen/Geometry>
#include <cstdint>
#include <string>

#include "mrio/config/yaml_reader.h"
#include "mrio/estimators/factory/factory.h"
#include "mrio/pipeline/run_config.h"

namespace {

// The config's radars where it places them, else one radar at the body origin looking forward.
mrio::Rig rigOf(const mrio::RunConfig& config) {
  mrio::Rig rig;
  rig.T_bi = config.T_bi.value_or(mrio::Pose3{});
  for (const mrio::RadarSetup& r : config.radars) {
    mrio::RadarExtrinsic ex;
    ex.name = r.name;
    ex.T_br = r.T_br.value_or(mrio::Pose3{});
    ex.filter = r.filter.value_or(config.radar_filter);
    rig.radars.push_back(ex);
  }
  if (rig.radars.empty()) {
    mrio::RadarExtrinsic ex;
    ex.name = "front";
    ex.filter = config.radar_filter;
    rig.radars.push_back(ex);
  }
  return rig;
}

// 2 s at rest: gravity on the IMU, static walls seen by every radar (zero Doppler).
void runStaticStart(mrio::Estimator& estimator, const mrio::Rig& rig) {
  const Eigen::Vector3d g_b(0.0, 0.0, 9.81);
  const Eigen::Vector3d accel_i = rig.T_bi.q.conjugate() * g_b;
  constexpr mrio::Timestamp kImuStep = 5'000'000, kRadarStep = 100'000'000;  // 200 Hz, 10 Hz
  const mrio::Timestamp t0 = 1'000'000'000'000'000'000;
  for (mrio::Timestamp t = t0; t <= t0 + 2'000'000'000; t += kImuStep) {
    mrio::ImuSample imu;
    imu.t = t;
    imu.accel_i = accel_i;
    estimator.addImu(imu);
    if ((t - t0) % kRadarStep != 0) continue;
    for (std::size_t r = 0; r < rig.radars.size(); ++r) {
      mrio::RadarScan scan;
      scan.t = t;
      scan.radar_id = static_cast<int>(r);
      for (int k = 0; k < 8; ++k) {
        mrio::RadarPoint p;
        p.p_r = Eigen::Vector3d(3.0 + 0.4 * k, 1.5 * ((k % 3) - 1), 0.5 * ((k % 2) ? 1 : -1));
        p.intensity = 20.0;
        scan.points.push_back(p);
      }
      estimator.addRadarScan(scan);
    }
    (void)estimator.takeOutputs();
  }
  estimator.finish();
  (void)estimator.takeOutputs();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  mrio::RunConfig config;
  try {
    config =
        mrio::loadRunConfigFromString(std::string(reinterpret_cast<const char*>(bytes), size), "fuzz.yaml");
  } catch (const mrio::ConfigError&) {
    return 0;
  }
  const mrio::Rig rig = rigOf(config);
  std::unique_ptr<mrio::Estimator> estimator =
      mrio::createEstimator(config.estimator, mrio::estimatorSettingsFor(config, rig), rig);
  runStaticStart(*estimator, rig);
  return 0;
}
