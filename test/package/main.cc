// Builds against the installed headers and libraries and runs an estimator for a few samples.
#include <cstdio>

#include "mrio/drivers/bag_reader.h"
#include "mrio/estimators/factory/factory.h"

int main() {
  mrio::Rig rig;
  rig.radars.emplace_back();
  auto estimator = mrio::createEstimator("mrio-ekf", mrio::EstimatorSettings{}, rig);
  for (int i = 0; i < 400; ++i) {
    mrio::ImuSample s;
    s.t = i * 5'000'000LL;
    s.accel_i = {0.0, 0.0, 9.80665};
    estimator->addImu(s);
  }
  std::printf("consumer: %s ran, %zu estimators available\n", estimator->name().c_str(),
              mrio::availableEstimators().size());
  return estimator->stats().counter("imu/samples") == 400 ? 0 : 1;
}
