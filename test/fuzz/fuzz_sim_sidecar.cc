// Fuzz target: arbitrary text as a simulator's truth sidecar (`mrio sim`'s FILE.json or the second
// simulator's FILE.truth.json), which `mrio compare` reads beside every bag. It must yield a bias
// history or nullopt with a reason, never crash or throw.
#include <cstdint>
#include <string>

#include "mrio/pipeline/bias_truth.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  std::string error;
  const std::optional<mrio::TrueBiasHistory> truth =
      mrio::readSimSidecarText(std::string(reinterpret_cast<const char*>(bytes), size), "fuzz.json", &error);
  if (!truth && error.empty()) __builtin_trap();  // a refusal always says why
  if (truth && (truth->t_s.size() < 2 || truth->accel_i.size() != truth->t_s.size() ||
                truth->gyro_i.size() != truth->t_s.size()))
    __builtin_trap();
  return 0;
}
